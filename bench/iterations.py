"""Benchmark: GMRES iterations per step of a scene with its lagged factorisation
refreshed at every step, so that they measure the preconditioner alone.

In a timing run the lagged methods (fieldsplit's scalar LU, lagged-lu's LU) refresh by
the cost rule, which reads measured wall times: two runs of the same preconditioner
then show different iteration counts (docs/performance.md, 2026-12-15 at 9e487da). Here every step
factorises afresh, so the counts depend only on the matrices and the preconditioner,
and compare ranks and `--set 'solver.petsc_options={...}'` variants directly. Prints
one JSON object: the iterations of each step, their median, the problem size, ranks.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/iterations.py demos/perturbed_sphere.toml
        --set surface.h=0.0334 [--steps 8]
    mpirun -n 2 .venv/bin/python bench/iterations.py ... \\
        --set 'solver.petsc_options={fieldsplit_scalars_pc_asm_overlap=8}'
"""

import json
import statistics

from mpi4py import MPI

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation
from step_cost import machine, scene_parser


def main():
    quiet_logging()
    parser = scene_parser(__doc__, steps=8)
    args = parser.parse_args()
    if args.steps < 1:
        parser.error(f"--steps {args.steps}: must be at least 1")
    scene = load_scene(args.scene, args.overrides)
    if scene.solver.method not in ("fieldsplit", "lagged-lu"):
        parser.error(f"[solver] method = {scene.solver.method!r} does not lag a "
                     "factorisation (fieldsplit or lagged-lu do)")
    comm = MPI.COMM_WORLD
    simulation = Simulation(scene, comm)
    simulation.solver.refresh_every_step = True
    iterations = []
    for _ in range(args.steps):
        simulation.step()
        iterations.append(simulation.last_stats.iterations)
    if comm.rank == 0:
        print(json.dumps({"benchmark": "iterations with a fresh factorisation each step",
                          "scene": args.scene, "overrides": args.overrides,
                          "ranks": comm.size, "solver": simulation.scene.solver.method,
                          "unknowns": int(simulation.A.getSize()[0]),
                          "iterations": iterations,
                          "median_iterations": statistics.median(iterations),
                          **machine()}, indent=2))


if __name__ == "__main__":
    main()
