"""The paper-figure demos (demos/fig*.py, demos/convergence.py): their options, scenes,
output folders, and the figures themselves.

Every figure is built as a matplotlib Figure by a function here (fig1_figure,
sweep_figure, fig3_figure, work_precision_figure) from plain arrays, so that what it
shows can be tested on the object; the demos run the simulations, save what the
figure needs in the output folder and write the PNG. Each figure has a title naming the
scene file and its key parameters (Re, Be, h, tau, preset), labelled axes with the
quantities' definitions, log axes where a quantity spans more than two decades
(solver/output/plots.py's rule), legends wherever there are several lines, a colour bar for
time in slice plots, and panels of the paper's error measure e(t) = ||div_S v - V H||
and of the mesh checks (minimum triangle quality, normal drift) with the scene's
[checks] thresholds.
"""

from __future__ import annotations

import argparse
import pathlib
import sys
from typing import Mapping, Sequence

import numpy as np

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.output.plots import (TIME_LABEL, as_columns, column_label, draw_lines,
                                           new_figure, scene_parameters, scene_title, set_title,
                                           threshold_line)
from fluidsurf.solver.scene.scene import Scene, load_scene

#: The --quick size every figure demo uses (CI): coarse mesh, large step, short time.
QUICK_OVERRIDES = ["surface.h=0.2", "time.tau=0.01", "output.every=5"]
QUICK_T_END = 0.5

SPECTRUM_X = "frequency f (1 / unit time)"
SPECTRUM_Y = r"power of $\sigma_S / \langle\sigma_S\rangle - 1$"


def demo_parser(doc: str, plot_only: bool = True, overrides: bool = True
                ) -> argparse.ArgumentParser:
    """The options every figure demo has: --quick, --preset, --out, --t-end, --overwrite,
    and (unless turned off) --set and --plot-only. --help shows the whole docstring (what
    the figure shows, the runtime)."""
    quiet_logging()
    parser = argparse.ArgumentParser(description=doc,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="coarse mesh, short time (CI)")
    parser.add_argument("--preset", default="converged", choices=["converged", "paper"])
    parser.add_argument("--out", default=None, help="output folder")
    parser.add_argument("--t-end", type=float, default=None)
    if overrides:
        parser.add_argument("--set", dest="overrides", action="append", default=[],
                            metavar="SECTION.KEY=VALUE",
                            help="override a scene value of every run, as `fluidsurf run "
                            "--set` (repeatable), e.g. surface.h=7.8e-2")
    parser.add_argument("--dpi", type=int, default=110, help="resolution of the figure's PNG "
                        "(default 110)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into output folders that already hold runs (their earlier "
                        "files are removed first); without it such folders are refused before "
                        "any run")
    if plot_only:
        parser.add_argument("--plot-only", action="store_true",
                            help="no simulation: make the figure from the runs already in "
                            "--out")
    return parser


def demo_scene(args, scene_file: pathlib.Path, name: str, quick=QUICK_OVERRIDES,
               quick_t_end=QUICK_T_END, extra=()) -> tuple[Scene, pathlib.Path]:
    """The demo's scene with its preset and size, and its output folder.

    The paper preset runs to t = 2 by default: as printed, the scheme blows up between
    t = 2 and 3 (docs/numerics.md, "Numerical presets"). --set overrides come last.
    """
    overrides = [f'numerics.preset="{args.preset}"', *extra]
    t_end = args.t_end or (2.0 if args.preset == "paper" else 10.0)
    if args.quick:
        overrides += list(quick)
        t_end = args.t_end or quick_t_end
    overrides.append(f"time.t_end={t_end}")
    overrides += list(getattr(args, "overrides", []) or [])
    out = pathlib.Path(args.out or f"runs/{name}_{args.preset}{'_quick' if args.quick else ''}")
    return load_scene(str(scene_file), overrides), out


def check_run_folders(args, folders: Sequence[pathlib.Path], program: str, comm=None) -> None:
    """Before any run: every folder a demo will write a run into must be new, or
    --overwrite given (as `fluidsurf run --out`); otherwise print the error and exit 2.
    With --plot-only, every folder must hold a run instead."""
    from fluidsurf.solver.errors import InputError
    from fluidsurf.solver.output.run_output import check_output_folder

    try:
        for folder in folders:
            if getattr(args, "plot_only", False):
                from fluidsurf.solver.output.run_loader import load_run

                load_run(folder)
            else:
                check_output_folder(str(folder), args.overwrite, comm)
    except InputError as error:
        if comm is None or comm.rank == 0:
            print(f"{program}: error: {error}", file=sys.stderr)
        sys.exit(2)


def scene_name(scene: Scene) -> str:
    return pathlib.Path(scene.source).name


def demo_title(label: str, scene: Scene, drop: Sequence[str] = ()) -> str:
    """"Fig. 1, perturbed sphere -- perturbed_sphere.toml: Re = 1, Be = 2, h = ..."; drop:
    parameter names left out (a sweep's)."""
    parameters = [part for part in scene_parameters(scene.as_dict())
                  if part.split(" ")[0] not in drop]
    return f"{label} -- {scene_name(scene)}: " + ", ".join(parameters)


def recorded_measures(out: pathlib.Path) -> list[dict]:
    """The rows a run wrote to out/measures.csv (numbers), e.g. of a run that failed."""
    import csv

    with open(pathlib.Path(out) / "measures.csv") as file:
        return [{key: float(value) for key, value in row.items() if value not in ("", None)}
                for row in csv.DictReader(file)]


def columns(rows: list[dict]) -> dict[str, np.ndarray]:
    """Measure rows -> {column: array}."""
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}


def run_measures(folder) -> dict[str, np.ndarray]:
    """measures.csv of a run folder as {column: array} (solver/output/run_loader.py)."""
    from fluidsurf.solver.output.run_loader import load_run

    return load_run(folder).measures


# -- panels ---------------------------------------------------------------------------


def diagnostics_panels(axes, runs: Sequence[tuple[str | None, Mapping]],
                       checks: Mapping | None):
    """Three panels: e(t), the minimum triangle quality and the normal drift, a line per
    (label, data) run (label None: one run, its lines named by the quantity), with the
    [checks] thresholds."""
    def lines(column, name):
        return [(name if label is None else label, data["t"], data[column])
                for label, data in runs]

    draw_lines(axes[0], lines("div_error", "e"), TIME_LABEL, column_label("div_error"),
               "error measure e(t)")
    draw_lines(axes[1], lines("min_quality", "smallest over the mesh"), TIME_LABEL,
               column_label("min_quality"), "mesh check: triangle quality")
    draw_lines(axes[2], lines("normal_drift_deg", "largest over the mesh"), TIME_LABEL,
               "normal drift (deg)", "mesh check: scheme's normal vs the mesh's")
    if checks and checks.get("enabled", True):
        if checks.get("min_quality"):
            threshold_line(axes[1], checks["min_quality"],
                           f"[checks] min_quality = {checks['min_quality']:g}")
        if checks.get("max_normal_drift_deg"):
            threshold_line(axes[2], checks["max_normal_drift_deg"],
                           f"[checks] max_normal_drift_deg = {checks['max_normal_drift_deg']:g}")


def _shaded_surface(axis, x, cells, values, norm, cmap):
    """A triangulated surface in a 3-D axis, coloured by values (per vertex) and shaded
    by a light from the viewer's upper left."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    triangles = x[cells]
    normals = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True) + 1e-300
    light = np.array([-0.4, -0.6, 0.7])
    light /= np.linalg.norm(light)
    shade = 0.45 + 0.55 * np.clip(normals @ light, 0, 1)
    colours = cmap(norm(values[cells].mean(axis=1)))
    colours[:, :3] *= shade[:, None]
    axis.add_collection3d(Poly3DCollection(triangles, facecolors=colours, edgecolors="none"))
    limit = np.abs(x).max()
    for set_limits in (axis.set_xlim, axis.set_ylim, axis.set_zlim):
        set_limits(-limit, limit)
    axis.set_box_aspect((1, 1, 1))
    axis.set_xlabel("x", labelpad=-12), axis.set_ylabel("y", labelpad=-12)
    axis.set_zlabel("z", labelpad=-12)
    from matplotlib.ticker import NullFormatter

    # (set_xticklabels([]) on a 3-D axis defeats the constrained layout)
    for coordinate in (axis.xaxis, axis.yaxis, axis.zaxis):
        coordinate.set_major_formatter(NullFormatter())


# -- Fig. 1 ---------------------------------------------------------------------------


def fig1_figure(data: Mapping, title: str, snapshots: Sequence[tuple] = (),
                checks: Mapping | None = None):
    """Fig. 1 (perturbed sphere): optional snapshots (t, x, cells, V) of the surface
    coloured by the normal velocity V; E_T, E_N and E_T + E_N against t; E_T against
    E_N; sigma_S; then e(t) and the mesh checks."""
    import matplotlib
    from matplotlib.figure import Figure

    data = as_columns(data)
    rows = 3 if snapshots else 2
    # Spacing set by hand: the constrained layout collapses with 3-D axes and a colour bar.
    figure = Figure(figsize=(15.0, 4.0 * rows + 0.8))
    # 12 columns: four snapshots of three, three panels of four.
    grid = figure.add_gridspec(rows, 12, height_ratios=[1.15] + [1] * (rows - 1),
                               left=0.07, right=0.97, bottom=0.05, top=1 - 0.7 / (4 * rows),
                               hspace=0.32, wspace=2.4)
    if snapshots:
        shown = list(snapshots)[:4]
        largest = max(np.abs(V).max() for _, _, _, V in shown) or 1.0
        norm = matplotlib.colors.Normalize(-largest, largest)
        cmap = matplotlib.colormaps["coolwarm"]
        snapshot_axes = []
        for index, (t, x, cells, V) in enumerate(shown):
            axis = figure.add_subplot(grid[0, 3 * index:3 * index + 3], projection="3d")
            _shaded_surface(axis, np.asarray(x), np.asarray(cells), np.asarray(V), norm, cmap)
            axis.set_title(f"t = {t:.3g}", fontsize="medium")
            snapshot_axes.append(axis)
        colourbar = figure.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap),
                                    ax=snapshot_axes, shrink=0.8, pad=0.02, fraction=0.03)
        colourbar.set_label("normal velocity V")
    top = 1 if snapshots else 0
    t = data["t"]
    axes = [figure.add_subplot(grid[top, 4 * column:4 * column + 4]) for column in range(3)]
    draw_lines(axes[0], [(r"$E_T$", t, data["E_T"]), (r"$E_N$", t, data["E_N"]),
                         (r"$E_T + E_N$", t, data["E_T"] + data["E_N"],
                          {"color": "k", "linestyle": "--"})],
               TIME_LABEL, r"kinetic energy ($\frac{1}{2}\int |v|^2$, $\frac{1}{2}\int V^2$)",
               "kinetic energies")
    draw_lines(axes[1], [("trajectory", data["E_N"], data["E_T"])], column_label("E_N"),
               column_label("E_T"), r"$E_T$ against $E_N$", log_x=None)
    draw_lines(axes[2], [(r"$\sigma_S$", t, data["sigma_S"])], TIME_LABEL,
               column_label("sigma_S"), "distance from the sphere of equal area")
    diagnostics_panels([figure.add_subplot(grid[top + 1, 4 * column:4 * column + 4])
                        for column in range(3)], [(None, data)], checks)
    set_title(figure, title)
    return figure


# -- Figs. 2 and 4 --------------------------------------------------------------------


def sweep_figure(sweeps: Mapping[str, Sequence[tuple]], title: str,
                 row_titles: Mapping[str, str], no_flow: Mapping | None = None,
                 checks: Mapping | None = None):
    """Figs. 2 and 4: a row per swept parameter (sweeps: {"Re": [(value, data), ...],
    "Be": ...}): sigma_S against t (log), the power spectrum of sigma_S / <sigma_S>
    (log-log), e(t), the minimum triangle quality and the normal drift, a line per value;
    no_flow: the "no flow" run (dashed, in the sigma_S panels)."""
    from fluidsurf.solver.output.analysis import power_spectrum

    names = list(sweeps)
    figure, axes = new_figure(5, len(names), width=4.3, height=3.9)
    for row, name in enumerate(names):
        runs = [(f"{name} = {value:g}", as_columns(data)) for value, data in sweeps[name]]
        lines = [(label, data["t"], data["sigma_S"]) for label, data in runs]
        if no_flow is not None:
            flat = as_columns(no_flow)
            lines.append(("no flow", flat["t"], flat["sigma_S"],
                          {"color": "k", "linestyle": "--"}))
        draw_lines(axes[row, 0], lines, TIME_LABEL, column_label("sigma_S"),
                   f"{row_titles.get(name, name)}: " + r"$\sigma_S$")
        spectra = []
        for label, data in runs:
            frequencies, power = power_spectrum(data["t"], data["sigma_S"])
            if len(frequencies):
                spectra.append((label, frequencies, power))
        draw_lines(axes[row, 1], spectra, SPECTRUM_X, SPECTRUM_Y, "power spectrum",
                   log_x=True, log_y=True)
        diagnostics_panels(axes[row, 2:], runs, checks)
    set_title(figure, title)
    return figure


# -- Fig. 3 ---------------------------------------------------------------------------


def fig3_figure(contours: Sequence[tuple], data: Mapping, title: str,
                checks: Mapping | None = None, plane: str = "z = 0"):
    """Fig. 3 (Killing field): the slices (t, segments (n, 2, 3)) of the surface
    through the rotation axis, coloured by t with a colour bar; the half extents
    against t; sigma_S; then e(t) and the mesh checks."""
    import matplotlib
    from matplotlib.collections import LineCollection

    data = as_columns(data)
    figure, axes = new_figure(3, 2, width=5.0, height=4.0)
    slice_axis = axes[0, 0]
    times = [t for t, _ in contours]
    norm = matplotlib.colors.Normalize(min(times, default=0.0), max(times, default=1.0))
    cmap = matplotlib.colormaps["viridis"]
    for t, segments in contours:
        segments = np.asarray(segments)
        if len(segments):
            slice_axis.add_collection(LineCollection(segments[:, :, [0, 1]],
                                                     colors=[cmap(norm(t))], linewidths=0.9))
    slice_axis.set_aspect("equal")
    slice_axis.autoscale()
    slice_axis.set_xlabel("x"), slice_axis.set_ylabel("y (rotation axis)")
    slice_axis.set_title(f"slice {plane} of the surface", fontsize="medium")
    colourbar = figure.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap),
                                ax=slice_axis)
    colourbar.set_label("t")
    t = data["t"]
    draw_lines(axes[0, 1], [(f"{axis} extent / 2", t, data[f"extent_{axis}"] / 2)
                            for axis in "xyz"],
               TIME_LABEL, "half extent (max - min of the coordinate) / 2",
               "flattening along the axis y")
    draw_lines(axes[0, 2], [(r"$\sigma_S$", t, data["sigma_S"])], TIME_LABEL,
               column_label("sigma_S"), "distance from the sphere of equal area")
    diagnostics_panels(axes[1], [(None, data)], checks)
    set_title(figure, title)
    return figure


# -- convergence ----------------------------------------------------------------------


def work_precision_figure(points: Mapping[tuple, Sequence[tuple]], keys: Sequence[str],
                          ylabels: Mapping[str, str], title: str):
    """Error against the time loop's wall time (log-log), a line per (preset, solver):
    points {(preset, solver): [(wall_s, {key: error}), ...]}, a panel per key."""
    figure, axes = new_figure(len(keys), 1, width=6.0, height=4.5)
    for axis, key in zip(axes[0], keys):
        lines = [(f"{preset}, {solver}", [wall for wall, _ in run_points],
                  [errors[key] for _, errors in run_points], {"marker": "o"})
                 for (preset, solver), run_points in points.items() if run_points]
        # error against cost: log-log even over less than two decades
        draw_lines(axis, lines, "wall time of the time loop (s)", ylabels.get(key, key),
                   key if len(keys) > 1 else None, log_x=True, log_y=True)
    set_title(figure, title)
    return figure


def save(figure, path, dpi: int = 110) -> pathlib.Path:
    """Write a figure (solver/output/plots.py's save_figure)."""
    from fluidsurf.solver.output.plots import save_figure

    return save_figure(figure, path, dpi)


__all__ = ["QUICK_OVERRIDES", "QUICK_T_END", "check_run_folders", "columns", "demo_parser",
           "demo_scene", "demo_title", "diagnostics_panels", "fig1_figure", "fig3_figure",
           "recorded_measures", "run_measures", "save", "scene_name", "scene_title",
           "sweep_figure", "work_precision_figure"]
