"""Benchmark: step cost against problem size, on 1 and 2 ranks.

For each mesh size (default: the paper's h = 6.68e-2, 4.68e-2, 3.34e-2, about 3.5k,
7k and 14k vertices) runs bench/step_cost.py on a scene (default the perturbed
sphere) serially and under `mpirun -n 2`, and prints one JSON object: per size and
rank count the unknowns, the median per-step breakdown (geometry, assembly, solve,
total, output), the mean total and the factorisations, then the growth exponent of the
serial mean total between consecutive sizes (t ~ N^p) and the 2-rank speed-up of the
mean total per size. (The mean, because the lagged solvers' steps differ: a step that
refreshes a factorisation costs more than the steps that reuse it.)

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/scaling.py [--h 0.0668 0.0468 0.0334]
        [--ranks 1 2] [--steps 10] [--scene demos/killing.toml] [--set solver.method='"direct"']
        [--restart 'runs/killing_h{h}/state.npz']

--restart times a late phase: each size starts from the state.npz that a run of the
same scene at that h wrote ({h} in the path is replaced by the size's h as given).

Each run is a separate process (as a user would start it), so one size's memory and
MUMPS state do not affect the next. On a 2-core machine the 2-rank runs use both
cores: nothing else should run meanwhile.
"""

import argparse
import json
import math
import os
import pathlib
import subprocess
import sys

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
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="scene override for every run, e.g. solver.method='\"direct\"'")
    parser.add_argument("--restart", default=None,
                        help="state file per size, with {h} for the size's h")
    args = parser.parse_args()
    runs = []
    for h_text in args.h:
        h = float(h_text)
        restart = args.restart.replace("{h}", h_text) if args.restart else None
        for ranks in args.ranks:
            cost = run_step_cost(args.scene, h, ranks, args.steps, args.warmup, args.overrides,
                                 restart)
            runs.append({"h": h, "ranks": ranks, "vertices": cost["vertices"],
                         "unknowns": cost["unknowns"], "median_ms": cost["median_ms"],
                         "mean_total_ms": cost["mean_total_ms"],
                         "factorizations": cost["factorizations_in_timed_steps"],
                         "output_step_ms": cost["output_step_ms"]})
            print(f"h = {h:g}, {ranks} rank(s): {cost['unknowns']} unknowns, "
                  f"{cost['mean_total_ms']} ms/step (mean)", file=sys.stderr, flush=True)
    serial = [run for run in runs if run["ranks"] == 1]
    growth = [{"from_unknowns": a["unknowns"], "to_unknowns": b["unknowns"],
               "exponent": math.log(b["mean_total_ms"] / a["mean_total_ms"])
               / math.log(b["unknowns"] / a["unknowns"])}
              for a, b in zip(serial, serial[1:])]
    speedup = []
    for run in runs:
        if run["ranks"] > 1:
            one = next((s for s in serial if s["h"] == run["h"]), None)
            if one:
                speedup.append({"h": run["h"], "ranks": run["ranks"],
                                "speedup": one["mean_total_ms"] / run["mean_total_ms"]})
    machine = cost.get("cpu"), cost.get("machine")
    print(json.dumps({"benchmark": "step cost scaling", "scene": args.scene,
                      "overrides": args.overrides, "restart": args.restart,
                      "solver": cost.get("solver"), "runs": runs,
                      "serial_growth": growth, "speedup": speedup,
                      "cpu": machine[0], "machine": machine[1]}, indent=2))


if __name__ == "__main__":
    main()
