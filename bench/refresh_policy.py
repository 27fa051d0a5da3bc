"""The lagged factorisation's refresh policy: counts under the counted-operations cost
(the one in use), under wall time (the earlier policy, whose trajectory depended on the
machine's speed), and with a refresh forced every 10 steps (a way to make restarts
exact that was not adopted: a state.npz carries the held factorisation's matrix instead).

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/refresh_policy.py [--h 4.68e-2] [--steps 200]

Prints one JSON object per policy: factorisations and GMRES iterations over the steps of
the perturbed sphere's transient (demos/perturbed_sphere.toml, tau = 4.9e-3), and the
mean solve and step times (wall: compare them within one run only).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import time

from fluidsurf.solver.linear import linear_solver
from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation

SCENE = pathlib.Path(__file__).resolve().parents[1] / "demos" / "perturbed_sphere.toml"


def run(scene, steps: int, policy: str) -> dict:
    solver_class = linear_solver.MonolithicSolver
    counted, lagged = solver_class._counted_cost, solver_class._solve_lagged

    def timed_solve(self, *args, **kwargs):
        self._bench_start = time.perf_counter()
        return lagged(self, *args, **kwargs)

    if policy == "wall time":
        solver_class._solve_lagged = timed_solve
        solver_class._counted_cost = (
            lambda self, before, fresh, iterations: time.perf_counter() - self._bench_start)
    try:
        simulation = Simulation(scene)
        wall = 0.0
        for step in range(steps):
            start = time.perf_counter()
            simulation.step()
            wall += time.perf_counter() - start
            if policy == "refresh every 10 steps" and (step + 1) % 10 == 0:
                simulation.solver._direct_steps_left = max(simulation.solver._direct_steps_left, 1)
    finally:
        solver_class._counted_cost, solver_class._solve_lagged = counted, lagged
    return {"policy": policy, "steps": steps,
            "factorizations": simulation.solver.total.factorizations,
            "iterations": simulation.solver.total.iterations,
            "solve_ms": round(1e3 * simulation.times.solve / steps, 1),
            "step_ms": round(1e3 * wall / steps, 1)}


def main():
    quiet_logging()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=4.68e-2)
    parser.add_argument("--steps", type=int, default=200)
    args = parser.parse_args()
    scene = load_scene(str(SCENE), [f"surface.h={args.h}", "time.tau=4.9e-3",
                                    "checks.enabled=false"])
    for policy in ("counted operations", "wall time", "refresh every 10 steps"):
        print(json.dumps(run(scene, args.steps, policy)), flush=True)


if __name__ == "__main__":
    main()
