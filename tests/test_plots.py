"""Figures that say what they show: a run's plots (solver/output/plots.py) and the paper figures
(solver/output/figures.py), checked on the matplotlib Figure objects the functions build."""

import pathlib

import numpy as np
import pytest

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.output import figures, plots

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENE = {"surface": {"kind": "perturbed-sphere", "h": 0.0468, "r0": 0.4},
         "model": {"Re": 1.0, "Be": 2.0, "surface": "evolving", "flow": "navier-stokes",
                   "bending": True, "H0": 0.0, "volume": "free"},
         "numerics": {"preset": "converged", "mesh_motion": "normal"},
         "time": {"tau": 0.0049, "t_end": 10.0, "adaptive": False},
         "checks": {"enabled": True, "min_quality": 0.1, "max_normal_drift_deg": 20.0}}


def measures(n=201, t_end=10.0, decay=1.0):
    """Synthetic measures: E_N five decades below E_T by the end, sigma_S over eight."""
    t = np.linspace(0, t_end, n)
    data = {"step": np.arange(n), "t": t, "E_T": 4.0 * np.exp(-0.05 * t),
            "E_N": 0.05 * np.exp(-decay * t) * (t > 0), "sigma_S": 30 * np.exp(-2 * decay * t),
            "div_error": 1e-2 * (1 + 0.1 * np.sin(t)),
            "div_error_vertex": 3e-2 * (1 + 0.1 * np.sin(t)), "area": 12.5 * (1 + 1e-7 * t),
            "volume": 4.1 * (1 - 1e-3 * t), "normal_drift_deg": 2 + 0.1 * t,
            "min_quality": 0.6 - 0.01 * t, "E_helfrich": 12.6 + np.exp(-t)}
    for axis, value in zip("xyz", (2.1, 1.8, 2.1)):
        data[f"extent_{axis}"] = value + 0.01 * np.sin(t)
        data[f"L_{axis}"] = (8.3 if axis == "y" else 1e-4) * np.exp(-0.0025 * t)
    return data


def visible_axes(figure):
    return [axis for axis in figure.axes if axis.get_visible()]


def is_colourbar(axis) -> bool:
    return hasattr(axis, "_colorbar")


def assert_says_what_it_shows(figure, *title_words):
    """A title naming the scene, every axis labelled, a log axis wherever the data on it
    span more than two decades, a legend wherever an axis holds several lines."""
    title = figure._suptitle.get_text() if figure._suptitle else ""
    assert title.strip(), "figure without a title"
    flat_title = " ".join(title.split())
    for word in title_words:
        assert word in flat_title, (word, title)
    for axis in visible_axes(figure):
        if is_colourbar(axis):
            assert axis.get_ylabel() or axis.get_xlabel(), "colour bar without a label"
            continue
        assert axis.get_xlabel().strip(), f"axis {axis.get_title()!r} without an x label"
        assert axis.get_ylabel().strip(), f"axis {axis.get_title()!r} without a y label"
        if hasattr(axis, "get_zlabel"):
            assert axis.get_zlabel().strip()
        lines = [line for line in axis.get_lines() if not line.get_label().startswith("_")]
        if len(lines) > 1:
            assert axis.get_legend() is not None, f"axis {axis.get_title()!r}: no legend"
            labels = [text.get_text() for text in axis.get_legend().get_texts()]
            assert all(labels) and len(set(labels)) == len(labels), labels
        data_lines = [line for line in lines if not line.get_label().startswith("[checks]")]
        if data_lines:
            y = np.concatenate([np.asarray(line.get_ydata(), float) for line in data_lines])
            if plots.spans_decades(y):
                assert axis.get_yscale() == "log", f"axis {axis.get_title()!r}: spans decades"


def test_log_axis_rule():
    assert plots.spans_decades([1.0, 1e-3])
    assert not plots.spans_decades([1.0, 0.02])
    assert not plots.spans_decades([-1.0, 1e-5])  # signed: linear
    assert plots.spans_decades([0.0, 1.0, 1e-4])  # zeros left out
    assert not plots.spans_decades([0.0, 0.0])
    assert not plots.spans_decades([np.nan, 1.0])


def test_scene_title_names_the_key_parameters():
    title = plots.scene_title("perturbed_sphere.toml", SCENE)
    assert title == ("perturbed_sphere.toml: Re = 1, Be = 2, h = 0.0468, tau = 0.0049, "
                     "preset converged")
    no_bending = {**SCENE, "model": {**SCENE["model"], "bending": False, "flow": "stokes"},
                  "numerics": {"preset": "paper", "mesh_motion": "ale"}}
    title = plots.scene_title("s.toml", no_bending)
    assert "no bending" in title and "flow stokes" in title and "ALE" in title
    assert "preset paper" in title


def test_a_runs_figures_say_what_they_show():
    figures_by_name = plots.measure_figures(measures(), "perturbed_sphere.toml: Re = 1",
                                            SCENE["checks"])
    assert set(figures_by_name) == set(plots.MEASURE_PNGS)
    for figure in figures_by_name.values():
        assert_says_what_it_shows(figure, "perturbed_sphere.toml", "Re = 1")
    energies = figures_by_name["energies.png"]
    kinetic = energies.axes[0]
    assert kinetic.get_yscale() == "log"  # E_N falls five decades below E_T
    assert {text.get_text() for text in kinetic.get_legend().get_texts()} == {
        "$E_T$", "$E_N$", "$E_T + E_N$"}
    assert energies.axes[1].get_xscale() == "log"  # E_T against E_N
    shape = figures_by_name["shape.png"]
    assert shape.axes[0].get_yscale() == "log"  # sigma_S
    assert "e = " in shape.axes[2].get_ylabel() and "div" in shape.axes[2].get_ylabel()
    # The headline e and the lumped projection's, for comparison.
    assert [text.get_text() for text in shape.axes[2].get_legend().get_texts()] == [
        r"$e$ ($\mathrm{div}_S\, v$ of 1-ring fits)", r"$e$, lumped projection"]
    checks = figures_by_name["extents_momentum_drift.png"]
    legends = [" ".join(t.get_text() for t in axis.get_legend().get_texts())
               for axis in checks.axes[2:]]
    assert "max_normal_drift_deg = 20" in legends[0] and "min_quality = 0.1" in legends[1]


def test_values_of_one_decade_stay_on_a_linear_axis():
    data = measures(decay=0.05)  # E_N within 1.5 decades of E_T, sigma_S within one
    data["E_N"] = 1.0 + 0.0 * data["t"]
    figure = plots.measure_figures(data, "s.toml")["energies.png"]
    assert figure.axes[0].get_yscale() == "linear"
    assert_says_what_it_shows(figure, "s.toml")


def test_plot_measures_writes_the_pngs_with_the_scene_in_the_title(tmp_path):
    from fluidsurf.solver.scene.scene import load_scene

    scene = load_scene(str(ROOT / "demos" / "killing.toml"))
    rows = [{key: float(values[i]) for key, values in measures(n=30).items()}
            for i in range(30)]
    written = plots.plot_measures(rows, tmp_path, scene=scene)
    assert [path.name for path in written] == list(plots.MEASURE_PNGS)
    for path in written:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000
    figure = plots.measure_figures(plots.as_columns(rows),
                                   plots.scene_title("killing.toml", scene.as_dict()))
    assert_says_what_it_shows(next(iter(figure.values())), "killing.toml", "Re = 1", "h = 0.0468")


def test_one_row_is_plotted_too(tmp_path):
    data = {key: values[:1] for key, values in measures().items()}
    assert len(plots.plot_measures(data, tmp_path)) == 3


def test_overlay_labels_name_each_run_and_what_differs():
    low, high = dict(SCENE), {**SCENE, "model": {**SCENE["model"], "Re": 10.0}}
    assert plots.run_labels(["re1", "re10"], [low, high]) == ["re1 (Re = 1)", "re10 (Re = 10)"]
    both = {**high, "surface": {**SCENE["surface"], "h": 0.1}}
    assert plots.run_labels(["a", "b"], [low, both]) == ["a (h = 0.0468, Re = 1)",
                                                         "b (h = 0.1, Re = 10)"]
    # output and checks differences are no parameters of the model
    other_output = {**SCENE, "output": {"every": 5}}
    assert plots.run_labels(["a", "b"], [SCENE, other_output]) == ["a", "b"]
    title = plots.common_title(["perturbed_sphere.toml"] * 2, [low, high])
    assert "Re" not in title and "Be = 2" in title and "perturbed_sphere.toml" in title
    figure = plots.overlay_figure([("re1 (Re = 1)", measures()),
                                   ("re10 (Re = 10)", measures(decay=3.0))],
                                  plots.DEFAULT_OVERLAY_COLUMNS, title)
    assert_says_what_it_shows(figure, "perturbed_sphere.toml", "Be = 2")
    assert len(visible_axes(figure)) == len(plots.DEFAULT_OVERLAY_COLUMNS)
    for axis in visible_axes(figure):
        assert [t.get_text() for t in axis.get_legend().get_texts()] == [
            "re1 (Re = 1)", "re10 (Re = 10)"]


def test_unknown_columns_are_refused_naming_the_run():
    with pytest.raises(InputError, match="runs/a has no column E_X"):
        plots.overlay_figure([("runs/a", measures())], ["E_N", "E_X"], "t")


# -- the paper figures -----------------------------------------------------------------


def octahedron():
    x = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    cells = np.array([[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5],
                      [3, 1, 5], [0, 3, 5]])
    return x, cells


def test_fig1_figure():
    x, cells = octahedron()
    snapshots = [(t, x * (1 + 0.1 * t), cells, np.linspace(-1, 1, 6) * t) for t in (0, 0.3, 1)]
    figure = figures.fig1_figure(measures(), "Fig. 1 -- perturbed_sphere.toml: Re = 1",
                                 snapshots, SCENE["checks"])
    assert_says_what_it_shows(figure, "Fig. 1", "perturbed_sphere.toml")
    titles = [axis.get_title() for axis in figure.axes]
    assert {"t = 0", "t = 0.3", "t = 1"} <= set(titles)
    assert "error measure e(t)" in titles and "mesh check: triangle quality" in titles
    colourbars = [axis for axis in figure.axes if is_colourbar(axis)]
    assert len(colourbars) == 1 and "normal velocity V" in colourbars[0].get_ylabel()
    # without snapshots: the energies and the checks only
    assert len(figures.fig1_figure(measures(), "Fig. 1 -- s.toml").axes) == 6


def test_sweep_figure_has_legends_in_every_panel():
    sweeps = {"Re": [(value, measures(decay=value)) for value in (0.5, 2.0)],
              "Be": [(value, measures(decay=value)) for value in (0.25, 1.0)]}
    figure = figures.sweep_figure(sweeps, "Fig. 2, perturbed -- perturbed_sphere.toml: h = 0.2",
                                  {"Re": "Re sweep (Be = 2)", "Be": "Be sweep (Re = 1)"},
                                  no_flow=measures(decay=0.3), checks=SCENE["checks"])
    assert_says_what_it_shows(figure, "Fig. 2", "perturbed_sphere.toml")
    spectra = [axis for axis in figure.axes if axis.get_title() == "power spectrum"]
    assert len(spectra) == 2
    for axis in spectra:
        assert axis.get_legend() is not None and axis.get_xscale() == "log"
        assert "frequency" in axis.get_xlabel()
    sigma = figure.axes[0]
    assert sigma.get_yscale() == "log"
    assert "no flow" in [t.get_text() for t in sigma.get_legend().get_texts()]
    assert "Re sweep (Be = 2)" in sigma.get_title()


def test_fig3_figure_colours_the_slices_by_time():
    circle = np.linspace(0, 2 * np.pi, 40)
    contours = []
    for t in np.linspace(0, 10, 5):
        points = np.stack([(1 + 0.01 * t) * np.cos(circle), (1 - 0.01 * t) * np.sin(circle),
                           0 * circle], axis=1)
        contours.append((t, np.stack([points[:-1], points[1:]], axis=1)))
    figure = figures.fig3_figure(contours, measures(), "Fig. 3 -- killing.toml: Re = 1",
                                 SCENE["checks"])
    assert_says_what_it_shows(figure, "Fig. 3", "killing.toml")
    colourbars = [axis for axis in figure.axes if is_colourbar(axis)]
    assert len(colourbars) == 1 and colourbars[0].get_ylabel() == "t"
    slice_axis = figure.axes[0]
    colours = {tuple(collection.get_colors()[0]) for collection in slice_axis.collections}
    assert len(colours) == 5  # one colour per time


def test_work_precision_figure_is_log_log_with_a_legend():
    points = {("converged", "fieldsplit"): [(0.3, {"e": 1.4e-2}), (2.7, {"e": 5.8e-3})],
              ("converged", "direct"): [(1.1, {"e": 1.4e-2}), (10.3, {"e": 5.8e-3})]}
    figure = figures.work_precision_figure(points, ["e"], {"e": "e at t_end"},
                                           "work-precision, killing -- killing.toml: Re = 1")
    assert_says_what_it_shows(figure, "killing.toml")
    axis = figure.axes[0]
    assert axis.get_xscale() == axis.get_yscale() == "log"
    assert len(axis.get_legend().get_texts()) == 2


def test_the_gallery_is_small_and_each_figure_has_its_command():
    readme = (ROOT / "README.md").read_text()
    gallery = readme[readme.index("### Gallery"):readme.index("## Results")]
    pictures = sorted((ROOT / "docs" / "gallery").glob("*.png"))
    assert 3 <= len(pictures) <= 5
    for picture in pictures:
        assert picture.stat().st_size < 200_000, picture
        assert f"](docs/gallery/{picture.name})" in gallery, picture.name
        script = {"fig1": "fig1_perturbed_sphere.py", "fig2": "fig2_fig4_sweeps.py",
                  "fig3": "fig3_killing.py", "fig4": "fig2_fig4_sweeps.py"}[picture.name[:4]]
        assert f"demos/{script}" in gallery
