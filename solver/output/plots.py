"""Figures of a run's measures: the PNGs a run writes, and `fluidsurf plot`.

Every figure is a matplotlib `Figure` built by a function (no pyplot, no display), so
that what it shows can be checked on the object; `save_figure` writes it:

    measure_figures(data, title, checks)  {file name: Figure} for one run: energies.png,
                                          shape.png, extents_momentum_drift.png
    columns_figure(data, columns, title)  one panel per measures column of one run
    overlay_figure(runs, columns, title)  several runs, one line each, a panel per column
    plot_measures(rows, directory, scene) the three PNGs of a run (called at its end)

Every figure has a title naming the scene and its key parameters (`scene_title`), every
axis a label with the quantity's definition (`COLUMN_LABELS`), a log axis wherever the
non-negative values on it span more than two decades (`LOG_DECADES`), and a legend
wherever an axis holds several lines. The model is non-dimensional (lengths in units of
the initial radius, time in units of the viscous time), so the axes carry definitions
rather than physical units.
"""

from __future__ import annotations

import pathlib
from typing import Iterable, Mapping, Sequence

import numpy as np

#: A quantity is drawn on a log axis when its positive values span more than this many
#: decades and none is negative.
LOG_DECADES = 2.0

TIME_LABEL = "t (non-dimensional time)"

#: measures.csv column -> axis label (symbol and definition).
COLUMN_LABELS = {
    "t": TIME_LABEL,
    "step": "time step number",
    "E_T": r"$E_T = \frac{1}{2}\int |v|^2\,dA$",
    "E_N": r"$E_N = \frac{1}{2}\int V^2\,dA$",
    "sigma_S": r"$\sigma_S = \int (H - H_S)^2\,dA$",
    "div_error": r"$e = \Vert\mathrm{div}_S\, v - V H\Vert_{L^2}$",
    "div_error_vertex": r"$e$ with $\mathrm{div}_S\, v$ of the lumped projection",
    "div_error_cellwise": r"$e$ with the cellwise $\mathrm{div}_S\, v$",
    "div_error_extended": r"$e$, extended",
    "area": "area A",
    "volume": "enclosed volume",
    "extent_x": "extent in x (max x - min x)",
    "extent_y": "extent in y (max y - min y)",
    "extent_z": "extent in z (max z - min z)",
    "L_x": r"$L_x$, $L = \int X \times (v + V\nu)\,dA$",
    "L_y": r"$L_y$, $L = \int X \times (v + V\nu)\,dA$",
    "L_z": r"$L_z$, $L = \int X \times (v + V\nu)\,dA$",
    "normal_drift_deg": "normal drift (deg): largest angle, scheme's normal vs mesh's",
    "min_quality": r"min triangle quality $4\sqrt{3}|T| / \sum l^2$",
    "ksp_its": "GMRES iterations of the step",
    "wall_s": "wall time since the start (s)",
    "tau": r"time step $\tau$",
    "factorizations": "LU factorisations so far",
    "E_helfrich": r"$E_H = \frac{1}{2\,Be}\int (H - H_0)^2\,dA$",
    "E_area_penalty": r"area penalty $\frac{\omega_a}{2 A_0^2}(A - A_0)^2$",
    "volume_multiplier": r"volume multiplier $\lambda$",
}

#: The panels `fluidsurf plot` overlays when no --columns are given.
DEFAULT_OVERLAY_COLUMNS = ("E_T", "E_N", "sigma_S", "div_error", "min_quality",
                           "normal_drift_deg")

#: The files plot_measures writes (listed in solver/output/run_output.py's OUTPUT_FILES).
MEASURE_PNGS = ("energies.png", "shape.png", "extents_momentum_drift.png")


def column_label(column: str) -> str:
    """The axis label of a measures column: its symbol and definition."""
    return COLUMN_LABELS.get(column, column)


# -- titles ---------------------------------------------------------------------------


def _number(value) -> str:
    return f"{value:g}" if isinstance(value, (int, float)) and not isinstance(value, bool) \
        else str(value)


def scene_parameters(scene: Mapping) -> list[str]:
    """The key parameters of a resolved scene (scene.toml as a dict), as "name = value":
    Re, Be, h, tau, preset, then what departs from the full model."""
    model, surface = scene.get("model", {}), scene.get("surface", {})
    time, numerics = scene.get("time", {}), scene.get("numerics", {})
    parts = []
    if "Re" in model:
        parts.append(f"Re = {_number(model['Re'])}")
    if "Be" in model:
        parts.append(f"Be = {_number(model['Be'])}" if model.get("bending", True)
                     else "no bending")
    if "h" in surface:
        parts.append(f"h = {_number(surface['h'])}")
    if "tau" in time:
        parts.append(f"tau = {_number(time['tau'])}" + (" (adaptive)" if time.get("adaptive")
                                                        else ""))
    if "preset" in numerics:
        parts.append(f"preset {numerics['preset']}")
    if model.get("surface") == "fixed":
        parts.append("fixed surface")
    if model.get("flow") not in (None, "navier-stokes"):
        parts.append(f"flow {model['flow']}")
    if model.get("H0"):
        parts.append(f"H0 = {_number(model['H0'])}")
    if model.get("volume") not in (None, "free"):
        parts.append(f"volume {model['volume']}")
    if numerics.get("mesh_motion") == "ale":
        parts.append("ALE")
    return parts


def scene_title(name: str, scene: Mapping | None) -> str:
    """"NAME: Re = 1, Be = 2, h = 0.0468, tau = 0.0049, preset converged"."""
    parameters = scene_parameters(scene) if scene else []
    return f"{name}: " + ", ".join(parameters) if parameters else name


# -- axes -----------------------------------------------------------------------------


def spans_decades(values, decades: float = LOG_DECADES) -> bool:
    """True if the finite values are non-negative and the positive ones span more than
    `decades` decades (the rule for a log axis)."""
    values = np.asarray(values, dtype=float).ravel()
    values = values[np.isfinite(values)]
    if len(values) == 0 or np.any(values < 0):
        return False
    positive = values[values > 0]
    return len(positive) > 1 and positive.max() > 10.0 ** decades * positive.min()


def _positive(values: np.ndarray) -> np.ndarray:
    values = np.asarray(values, dtype=float)
    return np.where(values > 0, values, np.nan)


def draw_lines(axis, series: Sequence[tuple], xlabel: str, ylabel: str,
               title: str | None = None, log_x: bool | None = False,
               log_y: bool | None = None) -> bool:
    """Draw (label, x, y[, style]) lines on axis: a log y axis where the values span
    decades (log_y None; non-positive values left out on a log axis), labels, a legend
    for several lines. log_x None: a log x axis by the same rule. Returns whether the y
    axis is log."""
    series = [tuple(item) + ({},) * (4 - len(item)) for item in series if item is not None]
    if log_y is None:
        log_y = spans_decades(np.concatenate([np.asarray(y, float).ravel()
                                              for _, _, y, _ in series]) if series else [])
    if log_x is None:
        log_x = spans_decades(np.concatenate([np.asarray(x, float).ravel()
                                              for _, x, _, _ in series]) if series else [])
    for label, x, y, style in series:
        x = _positive(x) if log_x else np.asarray(x, dtype=float)
        y = _positive(y) if log_y else np.asarray(y, dtype=float)
        axis.plot(x, y, label=label, **(style or {}))
    if log_y:
        axis.set_yscale("log")
    if log_x:
        axis.set_xscale("log")
    axis.set_xlabel(xlabel)
    axis.set_ylabel(ylabel)
    if title:
        axis.set_title(title, fontsize="medium")
    if len(axis.get_lines()) > 1:
        axis.legend(fontsize="small")
    axis.grid(True, alpha=0.3, which="major")
    return log_y


def threshold_line(axis, value: float, text: str) -> None:
    """A dashed horizontal line at a [checks] threshold, in the legend."""
    axis.axhline(value, color="tab:red", linestyle="--", linewidth=1, label=text)
    axis.legend(fontsize="small")


def grid_shape(panels: int) -> tuple[int, int]:
    """(columns, rows) of a grid of panels: up to three a row, four as 2 x 2."""
    columns = 2 if panels == 4 else min(panels, 3)
    return columns, -(-panels // columns)


def new_figure(columns: int, rows: int = 1, width: float = 4.6, height: float = 3.8):
    """An empty Figure with rows x columns axes (constrained layout), and the axes."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(width * columns, height * rows + 0.6), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False)
    return figure, axes


def set_title(figure, title: str) -> None:
    """The figure's title (suptitle), wrapped to the figure's width."""
    import textwrap

    width = max(40, int(figure.get_figwidth() * 10))
    lines = [textwrap.fill(line, width, break_long_words=False, break_on_hyphens=False)
             for line in title.splitlines()]
    figure.suptitle("\n".join(lines))


def save_figure(figure, path, dpi: int = 110) -> pathlib.Path:
    """Write figure to path (format from the suffix); returns the path."""
    path = pathlib.Path(path)
    figure.savefig(path, dpi=dpi)
    return path


# -- a run's figures ------------------------------------------------------------------


def as_columns(rows) -> dict[str, np.ndarray]:
    """Measure rows (list of dicts) or {column: values} -> {column: float array}."""
    if isinstance(rows, Mapping):
        return {key: np.asarray(values, dtype=float) for key, values in rows.items()}
    rows = list(rows)
    if not rows:
        return {}
    keys = list(dict.fromkeys(key for row in rows for key in row))
    return {key: np.array([np.nan if row.get(key) is None else row[key] for row in rows],
                          dtype=float) for key in keys}


def _relative(values: np.ndarray) -> np.ndarray:
    return values / values[0] - 1 if len(values) and values[0] else values * np.nan


def measure_figures(data: Mapping, title: str, checks: Mapping | None = None) -> dict:
    """The figures of one run's measures ({column: array}), {file name: Figure}:

    energies.png  E_T, E_N, E_T + E_N against t; E_T against E_N; E_helfrich
    shape.png     sigma_S; A/A0 - 1 and Vol/Vol0 - 1; e = ||div_S v - V H|| (the paper's
                  error measure; dashed, div_error_vertex where the run has it)
    extents_momentum_drift.png  extents; angular momentum; the mesh checks (normal drift,
                  minimum triangle quality) with the scene's [checks] thresholds

    checks: the scene's [checks] table (thresholds drawn where given and enabled).
    """
    data = as_columns(data)
    t = data["t"]
    figures = {}

    def line(column, label=None, transform=None, style=None):
        values = data.get(column)
        if values is None:
            return None
        return (label or column, t, transform(values) if transform else values, style or {})

    figure, axes = new_figure(3)
    draw_lines(axes[0, 0], [line("E_T", r"$E_T$"), line("E_N", r"$E_N$"),
                            ("$E_T + E_N$", t, data["E_T"] + data["E_N"],
                             {"color": "k", "linestyle": "--"})],
               TIME_LABEL, r"kinetic energy $E_T$, $E_N$ ($\frac{1}{2}\int |v|^2$, "
               r"$\frac{1}{2}\int V^2$)", "tangential and normal kinetic energy")
    draw_lines(axes[0, 1], [("trajectory", data["E_N"], data["E_T"])], column_label("E_N"),
               column_label("E_T"), "phase plane (t increasing along the line)", log_x=None)
    if "E_helfrich" in data:
        draw_lines(axes[0, 2], [line("E_helfrich", r"$E_H$")], TIME_LABEL,
                   column_label("E_helfrich"), "Helfrich (bending) energy")
    else:
        axes[0, 2].set_visible(False)
    set_title(figure, f"{title}\nenergies")
    figures["energies.png"] = figure

    figure, axes = new_figure(3)
    draw_lines(axes[0, 0], [line("sigma_S", r"$\sigma_S$")], TIME_LABEL, column_label("sigma_S"),
               r"distance from the sphere of equal area ($H_S$)")
    draw_lines(axes[0, 1], [line("area", "area / A0 - 1", _relative),
                            line("volume", "volume / V0 - 1", _relative)], TIME_LABEL,
               "relative change since t = 0", "area and enclosed volume")
    draw_lines(axes[0, 2], [line("div_error", r"$e$ ($\mathrm{div}_S\, v$ of 1-ring fits)"),
                            line("div_error_vertex", r"$e$, lumped projection",
                                 style={"linestyle": "--"})],
               TIME_LABEL, column_label("div_error"),
               r"inextensibility error $e$ (0 for the exact solution)")
    set_title(figure, f"{title}\nshape and constraints")
    figures["shape.png"] = figure

    figure, axes = new_figure(4)
    draw_lines(axes[0, 0], [line(f"extent_{axis}", f"extent {axis}") for axis in "xyz"],
               TIME_LABEL, "extent (max - min of the coordinate)", "bounding box")
    draw_lines(axes[0, 1], [line(f"L_{axis}", f"$L_{axis}$") for axis in "xyz"],
               TIME_LABEL, r"angular momentum $L = \int X \times (v + V\nu)\,dA$",
               "angular momentum")
    draw_lines(axes[0, 2], [line("normal_drift_deg", "drift")], TIME_LABEL,
               column_label("normal_drift_deg").replace(": ", ":\n"), "mesh check: normal drift")
    draw_lines(axes[0, 3], [line("min_quality", "min quality")], TIME_LABEL,
               column_label("min_quality"), "mesh check: triangle quality")
    if checks and checks.get("enabled", True):
        if checks.get("max_normal_drift_deg"):
            threshold_line(axes[0, 2], checks["max_normal_drift_deg"],
                           f"[checks] max_normal_drift_deg = {checks['max_normal_drift_deg']:g}")
        if checks.get("min_quality"):
            threshold_line(axes[0, 3], checks["min_quality"],
                           f"[checks] min_quality = {checks['min_quality']:g}")
    set_title(figure, f"{title}\nextents, angular momentum and the mesh checks")
    figures["extents_momentum_drift.png"] = figure
    return figures


def columns_figure(data: Mapping, columns: Iterable[str], title: str):
    """One panel per column of one run's measures, against t."""
    data = as_columns(data)
    columns = list(columns)
    check_columns(columns, [data], ["this run"])
    figure, axes = new_figure(*grid_shape(len(columns)))
    flat = axes.ravel()
    for axis, column in zip(flat, columns):
        draw_lines(axis, [(column, data["t"], data[column])], TIME_LABEL, column_label(column),
                   column)
    for axis in flat[len(columns):]:
        axis.set_visible(False)
    set_title(figure, title)
    return figure


def check_columns(columns: Sequence[str], datasets: Sequence[Mapping], names: Sequence[str]):
    """Raise InputError naming a column that some run does not have."""
    from fluidsurf.solver.errors import InputError

    if not columns:
        raise InputError("--columns: no column given")
    for data, name in zip(datasets, names):
        missing = [column for column in columns if column not in data]
        if missing:
            raise InputError(f"--columns: {name} has no column {', '.join(missing)}; its "
                             f"columns: {', '.join(data)}")


def overlay_figure(runs: Sequence[tuple[str, Mapping]], columns: Iterable[str], title: str):
    """Several runs' measures, one line per run (labelled), one panel per column."""
    runs = [(label, as_columns(data)) for label, data in runs]
    columns = list(columns)
    check_columns(columns, [data for _, data in runs], [label for label, _ in runs])
    figure, axes = new_figure(*grid_shape(len(columns)), width=5.2)
    flat = axes.ravel()
    for axis, column in zip(flat, columns):
        draw_lines(axis, [(label, data["t"], data[column]) for label, data in runs],
                   TIME_LABEL, column_label(column), column)
    for axis in flat[len(columns):]:
        axis.set_visible(False)
    set_title(figure, title)
    return figure


def _flatten(scene: Mapping, prefix: str = "") -> dict:
    flat = {}
    for key, value in scene.items():
        if isinstance(value, Mapping):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


def differing_parameters(scenes: Sequence[Mapping]) -> list[dict]:
    """For each scene, {"name": value} of the entries in which the scenes differ (short
    names, e.g. "Re", where they are unique; "section.key" otherwise); [output] and
    [checks] left out."""
    flats = [{key: value for key, value in _flatten(scene).items()
              if not key.startswith(("output.", "checks."))} for scene in scenes]
    keys = list(dict.fromkeys(key for flat in flats for key in flat))
    differing = [key for key in keys if len({repr(flat.get(key)) for flat in flats}) > 1]
    short = [key.rsplit(".", 1)[-1] for key in differing]
    names = [name if short.count(name) == 1 else key for key, name in zip(differing, short)]
    return [{name: flat.get(key) for key, name in zip(differing, names)} for flat in flats]


def run_labels(names: Sequence[str], scenes: Sequence[Mapping]) -> list[str]:
    """Legend labels of runs: the folder name and the scene parameters that differ
    ("re10 (Re = 10)")."""
    labels = []
    for name, parameters in zip(names, differing_parameters(scenes)):
        text = ", ".join(f"{key} = {_number(value)}" for key, value in parameters.items())
        labels.append(f"{name} ({text})" if text else name)
    return labels


def common_title(names: Sequence[str], scenes: Sequence[Mapping]) -> str:
    """The title of an overlay: the scene names and the parameters all runs share."""
    shared = [part for part in scene_parameters(scenes[0])
              if all(part in scene_parameters(scene) for scene in scenes[1:])]
    scene_names = ", ".join(dict.fromkeys(names))
    return f"{scene_names}: " + ", ".join(shared) if shared else scene_names


def plot_measures(rows, directory, scene=None, title: str | None = None) -> list[pathlib.Path]:
    """The PNG plots of a run's measures (MEASURE_PNGS) in directory; returns their paths.

    rows: the measure rows (list of dicts) or {column: values}; scene: the run's Scene
    (or scene.toml as a dict) for the title and the [checks] thresholds. Says so and
    returns [] if matplotlib is missing.
    """
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("fluidsurf: matplotlib is not installed; no plots written")
        return []
    scene_dict, name = None, "run"
    if scene is not None:
        scene_dict = scene if isinstance(scene, Mapping) else scene.as_dict()
        source = getattr(scene, "source", None)
        if source and source != "<scene>":
            name = pathlib.Path(source).name
    title = title or scene_title(name, scene_dict)
    checks = (scene_dict or {}).get("checks")
    directory = pathlib.Path(directory)
    return [save_figure(figure, directory / file)
            for file, figure in measure_figures(as_columns(rows), title, checks).items()]


#: Suffixes --out may end in to name a file (otherwise it names a folder).
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def plot_runs(directories: Sequence, out=None, columns: Sequence[str] | None = None,
              dpi: int = 110) -> list[pathlib.Path]:
    """The figures `fluidsurf plot` makes from run folders; returns the files written.

    One run, no columns: its three PNGs (MEASURE_PNGS) again, into the folder `out`
    (default: the run's folder). Several runs: one figure overlaying them, a panel per
    column (default DEFAULT_OVERLAY_COLUMNS), a line per run labelled with its folder's
    name and the scene parameters that differ between the runs; `out` a file (.png,
    .pdf, .svg) or a folder (compare.png in it; default ./compare.png). One run with
    columns: a panel per column (default file: plot_<columns>.png in the run's folder).
    Raises InputError for a folder that is not a run or a column a run does not have.
    """
    from fluidsurf.solver.errors import InputError
    from fluidsurf.solver.output.run_loader import load_run

    if not directories:
        raise InputError("no run folder given")
    runs = [load_run(directory) for directory in directories]
    for run in runs:
        if "t" not in run.measures or not len(run.measures["t"]):
            raise InputError(f"{run.directory}: measures.csv holds no rows yet")
    out = pathlib.Path(out) if out is not None else None
    to_file = out is not None and out.suffix.lower() in FIGURE_SUFFIXES
    if len(runs) == 1 and not columns:
        run = runs[0]
        if to_file:
            raise InputError(f"--out {out}: one run's plots are {len(MEASURE_PNGS)} files "
                             f"({', '.join(MEASURE_PNGS)}); give a folder, or --columns for "
                             "one figure")
        folder = out or run.directory
        folder.mkdir(parents=True, exist_ok=True)
        figures = measure_figures(run.measures, _run_title(run), run.scene.get("checks"))
        return [save_figure(figure, folder / name, dpi) for name, figure in figures.items()]
    if len(runs) == 1:
        check_columns(columns, [runs[0].measures], [str(runs[0].directory)])
        figure = columns_figure(runs[0].measures, columns, _run_title(runs[0]))
        default = runs[0].directory / ("plot_" + "_".join(columns) + ".png")
    else:
        if columns:
            check_columns(columns, [run.measures for run in runs],
                          [str(run.directory) for run in runs])
        names = [run.name for run in runs]
        if len(set(names)) < len(names):  # folders of the same name: the paths as given
            names = [str(directory) for directory in directories]
        labels = run_labels(names, [run.scene for run in runs])
        title = common_title([run.scene_name for run in runs], [run.scene for run in runs])
        figure = overlay_figure(list(zip(labels, [run.measures for run in runs])),
                                columns or DEFAULT_OVERLAY_COLUMNS, title)
        default = pathlib.Path("compare.png")
    if out is None:
        target = default
    elif to_file:
        target = out
    else:
        target = out / default.name
    target.parent.mkdir(parents=True, exist_ok=True)
    return [save_figure(figure, target, dpi)]


def _run_title(run) -> str:
    title = scene_title(run.scene_name, run.scene)
    if run.status not in (None, "done"):
        title += f" [{run.status} at t = {run.provenance.get('t', float('nan')):.4g}]"
    return title
