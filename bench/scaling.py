"""Benchmark: step cost against problem size, on 1 and 2 ranks.

For each mesh size (default: the paper's h = 6.68e-2, 4.68e-2, 3.34e-2, about 3.5k,
7k and 14k vertices) runs bench/step_cost.py on a scene (default the perturbed
sphere) serially and under `mpirun -n 2`, `--repeats` times with the rank counts
alternating, and prints one JSON object: every run (unknowns, the median per-step
breakdown, the mean total, factorisations, GMRES iterations); per size the mean totals
of each rank count, their median and the speed-up of each pair of runs with its median;
and the growth of the serial step, t ~ N^p, from the median mean of each size (p between
consecutive sizes and fitted over all, and fitted for each repeat alone). (The mean,
because the lagged solvers' steps differ: a step that refreshes a factorisation costs
more than the steps that reuse it.)

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/scaling.py [--h 0.0668 0.0468 0.0334]
        [--ranks 1 2] [--steps 10] [--repeats 1] [--h2-over-tau 0.447] [--scene demos/killing.toml]
        [--set solver.method='"direct"'] [--restart 'runs/killing_h{h}/state.npz']

--h2-over-tau refines tau with h (tau = h^2 / value; the paper's convergence path is
0.447), which keeps the ratio of the viscous stiffness (~ 1/h^2) to the 1/tau mass
fixed; by default every size runs the scene's tau. --restart times a late phase: each
size starts from the state.npz that a run of the same scene at that h wrote ({h} in
the path is replaced by the size's h as given).

Each run is a separate process (as a user would start it), so one size's memory and
MUMPS state do not affect the next. On a 2-core machine the 2-rank runs use both
cores: nothing else should run meanwhile.
"""

import argparse
import json
import math
import os
import pathlib
import statistics
import subprocess
import sys

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent


def run_step_cost(scene: str, h: float, ranks: int, steps: int, warmup: int,
                  overrides: list[str], restart: str | None = None) -> dict:
    command = [sys.executable, str(HERE / "step_cost.py"), scene, "--set", f"surface.h={h}",
               *(arg for override in overrides for arg in ("--set", override)),
               *(["--restart", restart] if restart else []),
               "--steps", str(steps), "--warmup", str(warmup)]
    if ranks > 1:
        command = ["mpirun", "-n", str(ranks), "--oversubscribe",
                   *(["--allow-run-as-root"] if os.geteuid() == 0 else []), *command]
    environment = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    result = subprocess.run(command, capture_output=True, text=True, env=environment,
                            cwd=ROOT, check=False)
    if result.returncode != 0:
        raise RuntimeError(f"{' '.join(command)} failed:\n{result.stderr[-3000:]}")
    output = result.stdout
    return json.loads(output[output.index("{"):])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default=str(ROOT / "demos" / "perturbed_sphere.toml"))
    parser.add_argument("--h", nargs="+", default=["6.68e-2", "4.68e-2", "3.34e-2"])
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--h2-over-tau", type=float, default=None,
                        help="refine tau with h on this path (the paper's: 0.447), "
                             "tau = h^2 / value, instead of the scene's tau at every size")
    parser.add_argument("--repeats", type=int, default=1,
                        help="runs of each size and rank count, alternating the rank counts")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="scene override for every run, e.g. solver.method='\"direct\"'")
    parser.add_argument("--restart", default=None,
                        help="state file per size, with {h} for the size's h")
    args = parser.parse_args()
    runs = []
    for h_text in args.h:
        h = float(h_text)
        restart = args.restart.replace("{h}", h_text) if args.restart else None
        overrides = list(args.overrides)
        if args.h2_over_tau:
            overrides.append(f"time.tau={h * h / args.h2_over_tau:.6g}")
        # Repeats alternate the rank counts at one size, so that each speed-up compares
        # runs minutes apart (the development machine's speed drifts by 15-30 % over minutes).
        for repeat in range(args.repeats):
            for ranks in args.ranks:
                cost = run_step_cost(args.scene, h, ranks, args.steps, args.warmup,
                                     overrides, restart)
                runs.append({"h": h, "tau": cost["tau"], "ranks": ranks, "repeat": repeat,
                             "vertices": cost["vertices"], "unknowns": cost["unknowns"],
                             "median_ms": cost["median_ms"],
                             "mean_total_ms": cost["mean_total_ms"],
                             "factorizations": cost["factorizations_in_timed_steps"],
                             "ksp_iterations": cost["median_ksp_iterations"],
                             "output_step_ms": cost["output_step_ms"]})
                print(f"h = {h:g}, {ranks} rank(s), repeat {repeat + 1}: {cost['unknowns']} "
                      f"unknowns, {cost['mean_total_ms']} ms/step (mean)", file=sys.stderr,
                      flush=True)
    sizes = []
    for h_text in args.h:
        h = float(h_text)
        size = {"h": h, "unknowns": next(run["unknowns"] for run in runs if run["h"] == h)}
        for ranks in args.ranks:
            means = [run["mean_total_ms"] for run in runs
                     if run["h"] == h and run["ranks"] == ranks]
            size[f"mean_ms_{ranks}_ranks"] = means
            size[f"median_of_means_{ranks}_ranks"] = round(statistics.median(means), 2)
        if 1 in args.ranks:
            for ranks in args.ranks:
                if ranks > 1:
                    ratios = [a / b for a, b in zip(size["mean_ms_1_ranks"],
                                                    size[f"mean_ms_{ranks}_ranks"])]
                    size[f"speedup_{ranks}_ranks"] = [round(r, 3) for r in ratios]
                    size[f"median_speedup_{ranks}_ranks"] = round(statistics.median(ratios), 3)
        sizes.append(size)
    growth = {}
    if 1 in args.ranks and len(sizes) > 1:
        unknowns = np.array([size["unknowns"] for size in sizes], dtype=float)
        serial = np.array([size["median_of_means_1_ranks"] for size in sizes])
        growth = {
            # Exponents p of t ~ N^p from the median serial mean of each size.
            "consecutive": [round(math.log(serial[i + 1] / serial[i])
                                  / math.log(unknowns[i + 1] / unknowns[i]), 3)
                            for i in range(len(sizes) - 1)],
            "least_squares": round(float(np.polyfit(np.log(unknowns), np.log(serial), 1)[0]), 3),
            # The same fit for each repeat on its own (its runs of every size).
            "least_squares_per_repeat": [
                round(float(np.polyfit(np.log(unknowns), np.log(
                    [size["mean_ms_1_ranks"][repeat] for size in sizes]), 1)[0]), 3)
                for repeat in range(args.repeats)],
        }
    machine = cost.get("cpu"), cost.get("machine")
    print(json.dumps({"benchmark": "step cost scaling", "scene": args.scene,
                      "overrides": args.overrides, "h2_over_tau": args.h2_over_tau,
                      "restart": args.restart,
                      "solver": cost.get("solver"), "steps": args.steps,
                      "repeats": args.repeats, "sizes": sizes, "serial_growth": growth,
                      "runs": runs, "cpu": machine[0], "machine": machine[1]}, indent=2))


if __name__ == "__main__":
    main()
