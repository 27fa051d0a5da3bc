"""Shared plumbing of the paper-figure demos: arguments, scene, output folder, pyplot."""

from __future__ import annotations

import argparse
import pathlib

import numpy as np

from fluidsurf.solver.scene import Scene, load_scene

#: The --quick size every figure demo uses (CI): coarse mesh, large step, short time.
QUICK_OVERRIDES = ["surface.h=0.2", "time.tau=0.01", "output.every=5"]
QUICK_T_END = 0.5


def demo_parser(doc: str) -> argparse.ArgumentParser:
    """--quick, --preset, --out, --t-end: the options every figure demo has."""
    from fluidsurf.solver.cli import quiet_logging

    quiet_logging()
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="coarse mesh, short time (CI)")
    parser.add_argument("--preset", default="converged", choices=["converged", "paper"])
    parser.add_argument("--out", default=None, help="output folder")
    parser.add_argument("--t-end", type=float, default=None)
    return parser


def demo_scene(args, scene_file: pathlib.Path, name: str, quick=QUICK_OVERRIDES,
               quick_t_end=QUICK_T_END, extra=()) -> tuple[Scene, pathlib.Path]:
    """The demo's scene with its preset and size, and its output folder.

    The paper preset runs to t = 2 by default: as printed, the scheme blows up between
    t = 2 and 3 (README, "Numerical presets").
    """
    overrides = [f'numerics.preset="{args.preset}"', *extra]
    t_end = args.t_end or (2.0 if args.preset == "paper" else 10.0)
    if args.quick:
        overrides += list(quick)
        t_end = args.t_end or quick_t_end
    overrides.append(f"time.t_end={t_end}")
    out = pathlib.Path(args.out or f"runs/{name}_{args.preset}{'_quick' if args.quick else ''}")
    return load_scene(str(scene_file), overrides), out


def recorded_measures(out: pathlib.Path) -> list[dict]:
    """The rows a run wrote to out/measures.csv (numbers), e.g. of a run that failed."""
    import csv

    with open(pathlib.Path(out) / "measures.csv") as file:
        return [{key: float(value) for key, value in row.items() if value not in ("", None)}
                for row in csv.DictReader(file)]


def columns(rows: list[dict]) -> dict[str, np.ndarray]:
    """Measure rows -> {column: array}."""
    return {key: np.array([row[key] for row in rows]) for key in rows[0]}


def pyplot():
    """matplotlib.pyplot on the Agg back end (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
