"""Benchmark: cost of one time step of a scene, split into geometry, assembly, solve.

Runs `--steps` steps of the scene (after `--warmup` steps that are not timed: JIT,
first factorisation), and prints one JSON object with median per-step times in ms
(geometry, assembly, solve, total), the cost of one output step (measures and the
gathered checkpoint, paid every `output.every` steps), the problem size, the solver
method and the machine. --restart starts from a state a run of the same scene wrote,
to time a late phase (the Killing benchmark's steady rotation) instead of the start.

    .venv/bin/python bench/step_cost.py demos/perturbed_sphere.toml [--set solver.method=direct]
        [--restart runs/killing/state.npz]
    mpirun -n 2 .venv/bin/python bench/step_cost.py demos/perturbed_sphere.toml
"""

import argparse
import json
import platform
import time

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.output.run_output import cpu_name
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation


def measure_step_cost(simulation: Simulation, steps: int = 20, warmup: int = 3) -> dict:
    """Time `steps` steps of a simulation after `warmup` untimed ones (collective).

    Returns the problem size, active fields and terms, median per-step times in ms
    (geometry, assembly, solve, total), the mean total, the cost of one output step
    (measures and the gathered checkpoint arrays, without the file system), the
    factorisations in the timed steps and the median KSP iterations.
    """
    from fluidsurf.solver.mesh.surface_report import gather_vertex_data

    comm = simulation.comm
    start_time = simulation.t
    for _ in range(warmup):
        simulation.step()
    samples = {"geometry": [], "assembly": [], "solve": [], "total": []}
    factorizations = simulation.solver.total.factorizations
    iterations = []
    for _ in range(steps):
        before = dict(vars(simulation.times))
        comm.Barrier()
        start = time.perf_counter()
        simulation.step()
        comm.Barrier()
        samples["total"].append(time.perf_counter() - start)
        for key in ("geometry", "assembly", "solve"):
            samples[key].append(getattr(simulation.times, key) - before[key])
        iterations.append(simulation.last_stats.iterations)
    output_samples = []
    for _ in range(5):
        comm.Barrier()
        start = time.perf_counter()
        simulation.measures()
        gather_vertex_data(simulation.surface, {"nu": simulation.normals})
        comm.Barrier()
        output_samples.append(time.perf_counter() - start)
    report = simulation.geometry.report()
    return {
        "start_time": start_time, "tau": simulation.tau, "vertices": report.vertices,
        "unknowns": int(simulation.A.getSize()[0]),
        "fields": simulation.fields, "terms": simulation.active_terms(),
        "solver": simulation.scene.solver.method, "steps_timed": steps,
        "median_ms": {k: round(1e3 * float(np.median(v)), 2) for k, v in samples.items()},
        "mean_total_ms": round(1e3 * float(np.mean(samples["total"])), 2),
        "output_step_ms": round(1e3 * float(np.median(output_samples)), 2),
        "factorizations_in_timed_steps": simulation.solver.total.factorizations - factorizations,
        "median_ksp_iterations": float(np.median(iterations)),
    }


def machine() -> dict:
    return {"cpu": cpu_name(), "machine": platform.machine()}


def scene_parser(doc: str, steps: int) -> argparse.ArgumentParser:
    """The benchmarks' common arguments: a scene, its --set overrides, and --steps."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("scene")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--steps", type=int, default=steps)
    return parser


def main():
    quiet_logging()
    parser = scene_parser(__doc__, steps=20)
    parser.add_argument("--warmup", type=int, default=3)
    parser.add_argument("--restart", default=None, help="state.npz to start from")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    scene = load_scene(args.scene, args.overrides)
    simulation = Simulation(scene, comm)
    if args.restart:
        from fluidsurf.solver.formats.state import check_state_scene, read_state

        state = read_state(args.restart)
        check_state_scene(state, scene)
        simulation.restore(state)
    cost = measure_step_cost(simulation, args.steps, args.warmup)
    if comm.rank == 0:
        print(json.dumps({"benchmark": "time step", "scene": args.scene,
                          "overrides": args.overrides, "restart": args.restart,
                          "start_time": round(cost.pop("start_time"), 6), "ranks": comm.size,
                          **cost, **machine()},
                         indent=2))


if __name__ == "__main__":
    main()
