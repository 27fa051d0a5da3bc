"""Benchmark: the cost of a step with ALE mesh motion against the normal-only motion.

Builds one Simulation per variant of the same scene in this process and steps them in
turn, one step each per round, so that the machine's drift in speed falls on all of
them alike; prints one JSON object with each variant's median step time, its ratio to
the first variant's (round by round: the median of the per-round ratios), the median
geometry time (which holds the mesh motion), the tangential motion's CG iterations and
the GMRES iterations.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/mesh_motion_cost.py demos/perturbed_sphere.toml
        [--steps 30] [--set surface.h=0.1]

Variants: normal/evolved (the paper's motion), normal/mesh-fit, ale/evolved,
ale/mesh-fit.
"""

import json
import time

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.output.run_output import cpu_name
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation
from step_cost import scene_parser

VARIANTS = (("normal", "evolved"), ("normal", "mesh-fit"), ("ale", "evolved"), ("ale", "mesh-fit"))


def main():
    quiet_logging()
    parser = scene_parser(__doc__, steps=30)
    parser.add_argument("--warmup", type=int, default=3)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    simulations = [Simulation(load_scene(args.scene, args.overrides + [
        f'numerics.mesh_motion="{motion}"', f'numerics.normal="{normal}"']), comm)
        for motion, normal in VARIANTS]
    for _ in range(args.warmup):
        for simulation in simulations:
            simulation.step()
    totals = [[] for _ in VARIANTS]
    geometry = [[] for _ in VARIANTS]
    iterations = [[] for _ in VARIANTS]
    mesh_iterations = [[] for _ in VARIANTS]
    for _ in range(args.steps):
        for k, simulation in enumerate(simulations):
            before = simulation.times.geometry
            comm.Barrier()
            start = time.perf_counter()
            simulation.step()
            comm.Barrier()
            totals[k].append(time.perf_counter() - start)
            geometry[k].append(simulation.times.geometry - before)
            iterations[k].append(simulation.last_stats.iterations)
            motion = simulation.tangential_motion
            mesh_iterations[k].append(motion.iterations if motion is not None else 0)
    totals = np.array(totals)
    result = {
        "benchmark": "mesh motion cost", "scene": args.scene, "overrides": args.overrides,
        "ranks": comm.size, "vertices": simulations[0].geometry.report().vertices,
        "unknowns": int(simulations[0].A.getSize()[0]), "steps": args.steps,
        "cpu": cpu_name(), "variants": {}}
    for k, (motion, normal) in enumerate(VARIANTS):
        result["variants"][f"{motion}/{normal}"] = {
            "median_step_ms": round(1e3 * float(np.median(totals[k])), 2),
            "ratio_to_normal_evolved": round(float(np.median(totals[k] / totals[0])), 3),
            "median_geometry_ms": round(1e3 * float(np.median(geometry[k])), 2),
            "median_gmres_iterations": float(np.median(iterations[k])),
            "median_mesh_motion_cg_iterations": float(np.median(mesh_iterations[k])),
        }
    if comm.rank == 0:
        print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
