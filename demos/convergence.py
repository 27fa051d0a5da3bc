"""Convergence and work-precision: error against (h, tau) and against wall time.

Killing benchmark: e = ||div_S v - V H|| at t_end on the paper's levels (h^2/tau fixed,
Sec. 4.3), with EOC_h = log(e_i/e_(i+1)) / log(h_i/h_(i+1)) and EOC_tau likewise; e
with div_S v from the 1-ring quadratic fits (div_error), e_vertex with the lumped
projection (div_error_vertex, EOC_h_vertex), e0 and e0_vertex the same at t = 0.
Perturbed sphere: E_N, E_T at fixed times through the first peak and sigma_S at fixed
times, each against a reference run (the paper's Fig. 1 quantities).
--fixed-h H runs the time step alone: h = H on every level and tau = TAU0 / 2^k
(--tau0, default 1e-2; --levels, default 5), the errors against the smallest tau and
EOC_tau from them, so that a user sees whether a result has converged in tau at the h
it uses, and, with --work-precision, what each preset and solver pays for it.

    .venv/bin/python demos/convergence.py [--quick] [--levels N] [--t-end T]
        [--benchmark killing|perturbed|both] [--preset converged|paper]
        [--solver fieldsplit|direct|lagged-lu] [--reference-level K] [--work-precision]
        [--fixed-h H [--tau0 TAU0]]
        [--set SECTION.KEY=VALUE ...] [--out DIR] [--overwrite]

--set overrides a scene value of every run after the level's own (h, tau, t_end, output),
e.g. numerics.rigid_mode_projection=false.
--levels N takes the N coarsest of LEVELS (the paper's four from the second on; default
4) or, with --quick, of QUICK_LEVELS (default all 3).
--solver picks the solver of the table's runs (default fieldsplit, 5x faster than the
direct solve at the paper's resolution; the GMRES methods give the direct solve's answer
to their rtol, 1e-12 for fieldsplit).
--reference-level K (perturbed sphere): the errors are measured against one run at
LEVELS[K-1], finer than every level of the table (default: the table's finest level,
whose own error then is not in the others' and which gets none).
--work-precision also runs each level with every solver method and both presets and
plots error against wall time (log-log), one line per (preset, solver); the error is
measured against the reference run of --preset and --solver (the finest level's for
the Killing benchmark's e, which needs none). Output: convergence_<benchmark>.csv,
a Markdown table (.md) and PNGs in DIR (default runs/convergence[_quick]); the runs in
DIR/<benchmark>/h<h>_<preset>_<solver>. Folders that already hold runs are refused
before any run unless --overwrite is given.

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: --quick --benchmark killing 4 s, with --work-precision (every
solver, both presets) 43 s. Full studies (docs/results.md, the same machine): the
Killing benchmark's five levels to t = 10 took 91 min; the perturbed sphere's four
levels and a reference level to t = 0.5 spent 7.8 min in their time loops.
"""

from __future__ import annotations

import csv
import json
import math
import pathlib
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.output.figures import (check_run_folders, columns, demo_parser, save,
                                             scene_name, work_precision_figure)
from fluidsurf.solver.output.plots import scene_parameters
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.run import run_scene

HERE = pathlib.Path(__file__).resolve().parent
SCENES = {"killing": HERE / "killing.toml", "perturbed": HERE / "perturbed_sphere.toml"}
#: (h, tau): one coarser level, then the paper's four (Sec. 4.3), h^2/tau = 0.447.
LEVELS = [(1.3e-1, 3.78e-2), (7.80e-2, 1.36e-2), (4.68e-2, 4.90e-3), (3.34e-2, 2.50e-3),
          (2.13e-2, 1.01e-3)]
#: CI-sized levels, h^2/tau = 2.24 fixed (smaller steps than the paper's ratio, so
#: that t_end = 0.25 takes more than a handful of steps on the coarse meshes).
QUICK_LEVELS = [(0.2, 0.0179), (0.14, 0.00877), (0.1, 0.00447)]
#: Sample times of the perturbed-sphere transient (first peak of E_N near t = 0.3).
SAMPLE_TIMES = (0.1, 0.2, 0.3, 0.5, 1.0)
SOLVERS = ("direct", "lagged-lu", "fieldsplit")
PRESETS = ("converged", "paper")


def level_tau(h: float, tau: float, t_end: float) -> float:
    """tau rounded so that t_end is a whole number of steps (at least 4)."""
    steps = max(4, round(t_end / tau))
    return t_end / steps


def level_name(h: float, tau: float, fixed_h: bool) -> str:
    """A level's folder name: h alone on the (h, tau) path, h and tau at a fixed h."""
    return f"h{h:g}_tau{tau:g}" if fixed_h else f"h{h:g}"


def run_level(benchmark: str, h: float, tau: float, t_end: float, preset: str, solver: str,
              out: pathlib.Path, overwrite: bool = False, extra=()) -> dict:
    overrides = [f"surface.h={h}", f"time.tau={tau}", f"time.t_end={t_end}",
                 f'numerics.preset="{preset}"', f'solver.method="{solver}"',
                 "output.every=1", "output.plots=false", "output.checkpoint=false",
                 "output.pvd_every=100000000",
                 # A row every step: more rows than the default max_frames on fine levels.
                 f"output.max_frames={max(2000, round(t_end / tau) + 2)}", *extra]
    scene = load_scene(str(SCENES[benchmark]), overrides)
    rows = run_scene(scene, str(out), MPI.COMM_WORLD, progress=False, command=sys.argv,
                     overwrite=overwrite)
    provenance = None
    if MPI.COMM_WORLD.rank == 0:
        provenance = json.loads((out / "provenance.json").read_text())
    provenance = MPI.COMM_WORLD.bcast(provenance)
    data = columns(rows)
    # Cost of the time loop (geometry, assembly, solve, output), without the set-up
    # (mesh, JIT compilation) that a longer run amortises.
    loop_s = sum(provenance["time_split_s"].values())
    return {"h": h, "tau": tau, "preset": preset, "solver": solver, "data": data,
            "wall_s": loop_s, "steps": int(data["step"][-1]),
            "vertices": provenance["mesh"]["vertices"], "unknowns": provenance["unknowns"]}


def transient_error(run: dict, reference: dict) -> dict:
    """Relative errors of E_N, E_T (max over the sample times, scaled by the reference's
    peak) and of sigma_S (max relative error over the sample times)."""
    errors = {}
    times = [t for t in SAMPLE_TIMES if t <= reference["data"]["t"][-1] + 1e-12]
    for key in ("E_N", "E_T"):
        ours = np.interp(times, run["data"]["t"], run["data"][key])
        ref = np.interp(times, reference["data"]["t"], reference["data"][key])
        errors[key] = float(np.max(np.abs(ours - ref)) / np.max(np.abs(reference["data"][key])))
    ours = np.interp(times, run["data"]["t"], run["data"]["sigma_S"])
    ref = np.interp(times, reference["data"]["t"], reference["data"]["sigma_S"])
    errors["sigma_S"] = float(np.max(np.abs(ours - ref) / np.abs(ref)))
    return errors


def orders(sizes, errors) -> list[float]:
    return [math.log(errors[i] / errors[i + 1]) / math.log(sizes[i] / sizes[i + 1])
            if errors[i] > 0 and errors[i + 1] > 0 else float("nan")
            for i in range(len(errors) - 1)]


def table(benchmark: str, runs: list[dict], reference: dict | None) -> list[dict]:
    """One row per run of the main (preset, solver): sizes, errors, EOCs, cost."""
    rows = []
    for run in runs:
        row = {"h": run["h"], "tau": run["tau"], "vertices": run["vertices"],
               "unknowns": run["unknowns"],
               "steps": run["steps"],
               "loop_s": run["wall_s"], "ms_per_step": 1e3 * run["wall_s"] / max(run["steps"], 1)}
        if benchmark == "killing":
            row["e"] = float(run["data"]["div_error"][-1])
            # The lumped-projection e (div_error_vertex), and both at t = 0.
            row["e_vertex"] = float(run["data"]["div_error_vertex"][-1])
            row["e0"] = float(run["data"]["div_error"][0])
            row["e0_vertex"] = float(run["data"]["div_error_vertex"][0])
            row["L_drift"] = float(abs(np.linalg.norm(
                [run["data"][k][-1] for k in ("L_x", "L_y", "L_z")])
                / np.linalg.norm([run["data"][k][0] for k in ("L_x", "L_y", "L_z")]) - 1))
        elif run is not reference:
            row.update({f"err_{k}": v for k, v in transient_error(run, reference).items()})
        rows.append(row)
    error_key = "e" if benchmark == "killing" else "err_E_N"
    valid = [r for r in rows if error_key in r]
    eocs = [("EOC_h", "h", error_key), ("EOC_tau", "tau", error_key)]
    if benchmark == "killing":
        eocs.append(("EOC_h_vertex", "h", "e_vertex"))
    for name, size, key in eocs:
        if len({r[size] for r in valid}) < len(valid):
            continue  # that size is held fixed (--fixed-h): no order in it
        eoc = orders([r[size] for r in valid], [r[key] for r in valid])
        for row, value in zip(valid[1:], eoc):
            row[name] = value
    return rows


def write_table(rows: list[dict], path: pathlib.Path, title: str) -> None:
    keys = list(dict.fromkeys(k for row in rows for k in row))
    with open(path.with_suffix(".csv"), "w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)

    def fmt(value):
        if value is None or value == "":
            return ""
        if isinstance(value, int):
            return str(value)
        return f"{value:.3g}" if isinstance(value, float) else str(value)

    lines = [f"### {title}", "", "| " + " | ".join(keys) + " |",
             "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(fmt(row.get(k, "")) for k in keys) + " |" for row in rows]
    path.with_suffix(".md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines), flush=True)


def main():
    parser = demo_parser(__doc__, plot_only=False)
    parser.add_argument("--benchmark", default="both", choices=["killing", "perturbed", "both"])
    parser.add_argument("--levels", type=int, default=None)
    parser.add_argument("--solver", default="fieldsplit", choices=SOLVERS)
    parser.add_argument("--reference-level", type=int, default=None)
    parser.add_argument("--work-precision", action="store_true")
    parser.add_argument("--fixed-h", type=float, default=None,
                        help="hold h at this value and halve tau from --tau0 on each level")
    parser.add_argument("--tau0", type=float, default=1e-2,
                        help="with --fixed-h, the largest tau (default 1e-2)")
    args = parser.parse_args()
    fixed_h = args.fixed_h is not None
    if fixed_h:
        if not 0.01 <= args.fixed_h <= 0.5:
            parser.error(f"--fixed-h {args.fixed_h:g}: between 0.01 and 0.5")
        if not 0 < args.tau0 <= 0.1:
            parser.error(f"--tau0 {args.tau0:g}: between 0 (excluded) and 0.1")
        if args.reference_level is not None:
            parser.error("--reference-level: not with --fixed-h (the reference is the "
                         "smallest tau at the same h)")
        if args.levels is not None and not 2 <= args.levels <= 8:
            parser.error(f"--levels {args.levels}: between 2 and 8 with --fixed-h")
    all_levels = QUICK_LEVELS if args.quick else LEVELS
    if fixed_h:
        levels = [(args.fixed_h, args.tau0 / 2**k) for k in range(args.levels or 5)]
    elif args.levels is not None and not 1 <= args.levels <= len(all_levels):
        parser.error(f"--levels {args.levels}: between 1 and {len(all_levels)}"
                     + (" with --quick" if args.quick else ""))
    else:
        levels = all_levels[: args.levels or (len(QUICK_LEVELS) if args.quick else 4)]
    if args.reference_level is not None:
        if not len(levels) < args.reference_level <= len(all_levels):
            parser.error(f"--reference-level {args.reference_level}: must be finer than the "
                         f"table's {len(levels)} levels and at most {len(all_levels)}")
        reference_level = all_levels[args.reference_level - 1]
    out = pathlib.Path(args.out or f"runs/convergence{'_quick' if args.quick else ''}")
    benchmarks = ["killing", "perturbed"] if args.benchmark == "both" else [args.benchmark]
    combos = [(args.preset, args.solver)]
    if args.work_precision:
        combos += [(p, s) for p in PRESETS for s in SOLVERS if (p, s) != combos[0]]
    folders = [out / benchmark / f"{level_name(h, tau, fixed_h)}_{preset}_{solver}"
               for benchmark in benchmarks for h, tau in levels for preset, solver in combos]
    if args.reference_level is not None and "perturbed" in benchmarks:
        folders.append(out / "perturbed" / f"h{reference_level[0]:g}_reference")
    check_run_folders(args, folders, "convergence", MPI.COMM_WORLD)
    summary = {}
    for benchmark in benchmarks:
        t_end = args.t_end or (0.25 if args.quick else (1.0 if benchmark == "killing" else 0.5))
        runs = {combo: [] for combo in combos}
        for h, tau in levels:
            tau = level_tau(h, tau, t_end)
            for preset, solver in combos:
                folder = f"{level_name(h, tau, fixed_h)}_{preset}_{solver}"
                run = run_level(benchmark, h, tau, t_end, preset, solver,
                                out / benchmark / folder, args.overwrite, args.overrides)
                runs[(preset, solver)].append(run)
                if MPI.COMM_WORLD.rank == 0:
                    print(f"{benchmark}: h = {h:g}, tau = {tau:.4g}, {preset}/{solver}: "
                          f"{run['steps']} steps in {run['wall_s']:.1f} s", flush=True)
        main_runs = runs[combos[0]]
        reference = None
        if benchmark == "perturbed":
            reference = main_runs[-1]
            if args.reference_level is not None:
                h, tau = reference_level
                reference = run_level(benchmark, h, level_tau(h, tau, t_end), t_end,
                                      *combos[0], out / benchmark / f"h{h:g}_reference",
                                      args.overwrite, args.overrides)
                if MPI.COMM_WORLD.rank == 0:
                    print(f"{benchmark}: reference h = {h:g}: {reference['steps']} steps in "
                          f"{reference['wall_s']:.1f} s", flush=True)
                main_runs = main_runs + [reference]
        rows = table(benchmark, main_runs, reference)
        summary[benchmark] = rows
        if MPI.COMM_WORLD.rank == 0:
            out.mkdir(parents=True, exist_ok=True)
            against = None if reference is None else (
                f"tau = {reference['tau']:.3g}" if fixed_h else f"h = {reference['h']:g}")
            write_table(rows, out / f"convergence_{benchmark}",
                        f"{benchmark}, preset {args.preset}, t_end = {t_end:g}"
                        + (f", h = {args.fixed_h:g} fixed" if fixed_h else "")
                        + (f", errors against {against}" if reference else ""))
            if args.work_precision:
                _work_precision_plot(benchmark, runs, combos, out,
                                     reference or runs[combos[0]][-1], t_end, args.dpi,
                                     fixed_h)
    return summary


def _work_precision_plot(benchmark: str, runs: dict, combos: list, out: pathlib.Path,
                         reference: dict, t_end: float, dpi: int = 110,
                         fixed_h: bool = False) -> None:
    """Error against wall time, one line per (preset, solver): the Killing benchmark's e;
    the perturbed sphere's E_N(t) and E_T(t) (one panel each) and sigma_S against the
    reference run. CSV: one row per run, `error` being e or E_N's."""
    keys = ["e"] if benchmark == "killing" else ["E_N", "E_T"]
    level_key = "tau" if fixed_h else "h"  # what changes from level to level
    points, lines = {}, []
    for preset, solver in combos:
        points[(preset, solver)] = []
        for run in runs[(preset, solver)]:
            if benchmark == "killing":
                errors = {"e": float(run["data"]["div_error"][-1])}
            elif run[level_key] == reference[level_key]:
                # At the reference's own level the difference is only the preset's or
                # the solver's (lagged-lu, fieldsplit: to their rtol), not a discretisation error.
                continue
            else:
                errors = transient_error(run, reference)
            points[(preset, solver)].append((run["wall_s"], errors))
            line = {"preset": preset, "solver": solver, "h": run["h"], "tau": run["tau"],
                    "loop_s": run["wall_s"], "error": errors[keys[0]]}
            line.update({f"error_{k}": v for k, v in errors.items() if k != keys[0]})
            lines.append(line)
    scene = load_scene(str(SCENES[benchmark]))
    parameters = [part for part in scene_parameters(scene.as_dict())
                  if part.split(" ")[0] in ("Re", "Be")]
    if fixed_h:
        sizes = ", ".join(f"{run['tau']:.3g}" for run in runs[combos[0]])
        path = f"h = {reference['h']:g} fixed, tau = {sizes}"
    else:
        sizes = ", ".join(f"{run['h']:g}" for run in runs[combos[0]])
        path = f"h = {sizes} (h^2/tau fixed)"
    title = (f"work-precision, {benchmark} -- {scene_name(scene)}: " + ", ".join(parameters)
             + f", {path}, t_end = {t_end:g}")
    against = f"tau = {reference['tau']:.3g}" if fixed_h else f"h = {reference['h']:g}"
    ylabels = {"e": r"$e = \Vert\mathrm{div}_S\, v - V H\Vert_{L^2}$ at t_end"}
    ylabels.update({key: f"max error of {key}(t) / its peak, against {against}"
                    for key in ("E_N", "E_T")})
    figure = work_precision_figure(points, keys, ylabels, title)
    save(figure, out / f"work_precision_{benchmark}.png", dpi)
    with open(out / f"work_precision_{benchmark}.csv", "w", newline="") as file:
        columns_in_order = dict.fromkeys(key for line in lines for key in line)
        writer = csv.DictWriter(file, fieldnames=list(columns_in_order))
        writer.writeheader()
        writer.writerows(lines)


if __name__ == "__main__":
    main()
