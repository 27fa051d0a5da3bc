"""The `fluidsurf` command line.

    fluidsurf run SCENE.toml [--out DIR] [--set section.key=value ...] [--quiet]
                             [--overwrite] [--restart STATE.npz]
    fluidsurf surface KIND|FILE [--h H] [shape parameters] [--normals SOURCE]
                                [--out FILE] [--json]
    fluidsurf plot DIR [DIR ...] [--out FILE_or_DIR] [--columns COLUMN ...]
    fluidsurf --version

Under MPI (mpirun -n N fluidsurf ...) every rank computes, rank 0 prints (errors too).
Exit codes: 0 done, 2 bad input (nothing run), 3 failed run, 128 + the signal's number
for a run stopped by SIGINT (130) or SIGTERM (143); solver/stepping/run.py says what is kept.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings

from fluidsurf.solver.errors import InputError, RunInterrupted, SurfaceError
from fluidsurf.solver.logs import format_warning, quiet_logging
from fluidsurf.solver.scene.surface_spec import KINDS, NORMAL_SOURCES

#: The shapes `fluidsurf surface KIND` makes; anything else names a file.
SURFACE_KINDS = tuple(kind for kind in KINDS if kind != "file")


def _surface_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "surface", help="build or read a surface and report its geometry",
        description="Build a gmsh surface (sphere | ellipsoid | torus | perturbed-sphere "
        "| harmonic-sphere) or read a closed triangulated surface file, and report mesh "
        "statistics and, where the exact shape is known, the errors of the normal, H and K.")
    parser.add_argument("surface", help="sphere | ellipsoid | torus | perturbed-sphere | "
                        "harmonic-sphere | FILE")
    parser.add_argument("--h", type=float, default=0.1, help="target edge length (default 0.1)")
    parser.add_argument("--radius", type=float, default=1.0, help="sphere radius (default 1)")
    parser.add_argument("--a", type=float, default=1.0, help="ellipsoid semi-axis x (default 1)")
    parser.add_argument("--b", type=float, default=0.8, help="ellipsoid semi-axis y (default 0.8)")
    parser.add_argument("--c", type=float, default=0.6, help="ellipsoid semi-axis z (default 0.6)")
    parser.add_argument("--R", type=float, default=1.0, help="torus major radius (default 1)")
    parser.add_argument("--r", type=float, default=0.4, help="torus tube radius (default 0.4)")
    parser.add_argument("--r0", type=float, default=0.4,
                        help="perturbed sphere amplitude, r = 1 + r0 cos(phi) sin(3 theta) "
                        "(default 0.4)")
    parser.add_argument("--l", type=int, default=2,
                        help="harmonic sphere degree, r = 1 + amplitude P_l(cos theta), "
                        "2 <= l <= 8 (default 2)")
    parser.add_argument("--amplitude", type=float, default=0.01,
                        help="harmonic sphere amplitude (default 0.01)")
    parser.add_argument("--normals", default="auto",
                        help="initial normal source: " + " | ".join(NORMAL_SOURCES)
                        + " (default auto: gmsh for CAD shapes, exact for the perturbed "
                        "sphere, mesh-fit for files)")
    parser.add_argument("--out", help="write the surface with nu, H, K (.xdmf, .pvd, .vtu, "
                        ".msh, .obj, .stl, ...)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(handler=_run_surface)


def _run_surface(args) -> int:
    from mpi4py import MPI

    from fluidsurf.solver.scene.surface_spec import SurfaceSpec

    comm = MPI.COMM_WORLD
    kind, path = (args.surface, None) if args.surface in SURFACE_KINDS else ("file", args.surface)
    harmonic = dict(l=args.l, amplitude=args.amplitude) if kind == "harmonic-sphere" else {}
    spec = SurfaceSpec(kind=kind, path=path, h=args.h, radius=args.radius, a=args.a, b=args.b,
                       c=args.c, R=args.R, r=args.r, r0=args.r0, normals=args.normals,
                       **harmonic)
    if args.out:
        from fluidsurf.solver.output.surface_file import check_output_path

        check_output_path(args.out)

    from fluidsurf.solver.mesh.surface_report import format_report, surface_report
    from fluidsurf.solver.mesh.surfaces import create_surface

    surface = create_surface(spec, comm)
    report = surface_report(surface)
    if args.out:
        from fluidsurf.solver.output.surface_file import write_surface

        curvature = surface.vertex_geometry.curvature(surface.normals)
        write_surface(args.out, surface, {"nu": surface.normals, "H": curvature.mean,
                                          "K": curvature.gauss})
    if comm.rank == 0:
        print(json.dumps(report) if args.json else format_report(report))
    return 0


def _run_parser(subparsers) -> None:
    parser = subparsers.add_parser(
        "run", help="run a scene (TOML) and write measures, surfaces, plots, provenance",
        description="Run the time stepper on a scene file. Output folder: measures.csv, "
        "surface.pvd, PNG plots, scene.toml (resolved), provenance.json, state.npz.")
    parser.add_argument("scene", help="scene file (TOML)")
    parser.add_argument("--out", default=None,
                        help="output folder (default runs/<scene name>)")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        metavar="SECTION.KEY=VALUE", help="override a scene value (repeatable)")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into an output folder that already holds a run")
    parser.add_argument("--restart", metavar="STATE.npz",
                        help="continue from the state.npz of an earlier run of this scene")
    parser.set_defaults(handler=_run_run)


def _run_run(args) -> int:
    import pathlib

    from mpi4py import MPI

    from fluidsurf.solver.errors import RunInterrupted, SimulationFailure
    from fluidsurf.solver.scene.scene import load_scene
    from fluidsurf.solver.stepping.run import run_scene

    scene = load_scene(args.scene, args.overrides)
    out = args.out or str(pathlib.Path("runs") / pathlib.Path(args.scene).stem)
    rank0 = MPI.COMM_WORLD.rank == 0
    try:
        run_scene(scene, out, MPI.COMM_WORLD, progress=not args.quiet,
                  command=sys.argv, overwrite=args.overwrite, restart=args.restart)
    except SimulationFailure as error:
        if rank0:
            print(f"fluidsurf: run failed: {error}; output so far and the last good state "
                  f"are in {out}", file=sys.stderr)
        return 3
    except RunInterrupted as interruption:
        if rank0 and not interruption.reported:
            print(f"fluidsurf: interrupted: {interruption}", file=sys.stderr, flush=True)
        return interruption.exit_code
    return 0


def _plot_parser(subparsers) -> None:
    from fluidsurf.solver.output.plots import DEFAULT_OVERLAY_COLUMNS, MEASURE_PNGS

    parser = subparsers.add_parser(
        "plot", help="plot the measures of one run again, or overlay several runs",
        description="Plot run folders' measures.csv. One folder: its plots again ("
        + ", ".join(MEASURE_PNGS) + ") into --out (a folder; default the run's folder), "
        "or with --columns one figure of those columns. Several folders: one figure, a "
        "panel per column (default: " + " ".join(DEFAULT_OVERLAY_COLUMNS) + "), a line "
        "per run labelled with its folder's name and the scene parameters that differ "
        "between the runs (default file ./compare.png).")
    parser.add_argument("runs", nargs="+", metavar="DIR", help="run folder(s)")
    parser.add_argument("--out", default=None, metavar="FILE_or_DIR",
                        help="a figure file (.png, .pdf, .svg) or a folder")
    parser.add_argument("--columns", nargs="+", default=None, metavar="COLUMN",
                        help="measures.csv columns to plot against t (e.g. E_N sigma_S "
                        "div_error)")
    parser.add_argument("--dpi", type=int, default=110, help="resolution of PNGs (default 110)")
    parser.set_defaults(handler=_run_plot)


def _run_plot(args) -> int:
    from fluidsurf.solver.output.plots import plot_runs

    if args.dpi <= 0:
        raise InputError(f"--dpi {args.dpi}: must be positive")
    for path in plot_runs(args.runs, args.out, args.columns, dpi=args.dpi):
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    import fluidsurf

    parser = argparse.ArgumentParser(
        prog="fluidsurf", description="Fluid deformable surfaces: surface Navier-Stokes "
        "with Helfrich bending on evolving triangulated surfaces.")
    parser.add_argument("--version", action="version",
                        version=f"fluidsurf {fluidsurf.__version__}")
    subparsers = parser.add_subparsers(dest="command", required=True)
    _surface_parser(subparsers)
    _run_parser(subparsers)
    _plot_parser(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    quiet_logging()
    warnings.formatwarning = format_warning
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except (InputError, SurfaceError) as error:
        # Every rank raises the same error (solver/mesh/surfaces.py broadcasts rank 0's): one
        # prints it.
        if _rank() == 0:
            print(f"fluidsurf: error: {error}", file=sys.stderr)
        return 2
    except RunInterrupted as interruption:  # before the run started (no output yet)
        if _rank() == 0:
            print(f"fluidsurf: interrupted: {interruption}", file=sys.stderr)
        return interruption.exit_code
    except KeyboardInterrupt:  # Ctrl-C while reading the input
        if _rank() == 0:
            print("fluidsurf: interrupted: stopped by SIGINT", file=sys.stderr)
        return 128 + 2


def _rank() -> int:
    from mpi4py import MPI

    return MPI.COMM_WORLD.rank


if __name__ == "__main__":
    sys.exit(main())
