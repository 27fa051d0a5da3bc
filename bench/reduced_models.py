"""Benchmark: size and step cost of the full model and of each reduced scene.

For the full model (demos/perturbed_sphere.toml) and each reduced demo scene, all at
one mesh size (the paper's h = 4.68e-2 unless --h), builds the simulation, times
`--steps` steps after `--warmup` (bench/step_cost.py's measure_step_cost) and prints
one JSON object: per scene the vertices, unknowns, active fields and terms and the
median per-step times in ms.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/reduced_models.py [--h 0.1] [--steps 10]
"""

import argparse
import json
import pathlib

from mpi4py import MPI

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation
from step_cost import machine, measure_step_cost

DEMOS = pathlib.Path(__file__).resolve().parents[1] / "demos"
#: name -> scene file; the first is the full model.
SCENES = {
    "full (perturbed sphere)": "perturbed_sphere.toml",
    "no bending": "no_bending.toml",
    "spontaneous curvature": "spontaneous_curvature.toml",
    "no flow": "no_flow.toml",
    "fixed sphere, Stokes": "fixed_sphere_stokes.toml",
    "torus, evolving": "torus_evolving.toml",
    "torus, fixed": "torus_fixed.toml",
}


def main():
    quiet_logging()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=4.68e-2, help="mesh size of every scene")
    parser.add_argument("--set", dest="overrides", action="append", default=[],
                        help="section.key=value applied to every scene")
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--only", action="append", help="scene file name(s) to run")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    results = {}
    for name, file in SCENES.items():
        if args.only and file not in args.only:
            continue
        scene = load_scene(str(DEMOS / file), [f"surface.h={args.h}", *args.overrides])
        simulation = Simulation(scene, comm)
        cost = measure_step_cost(simulation, args.steps, args.warmup)
        results[name] = {"scene": f"demos/{file}", **cost}
        del simulation
        if comm.rank == 0:
            print(f"{name}: {cost['unknowns']} unknowns ({', '.join(cost['fields'])}), "
                  f"{cost['median_ms']['total']} ms/step", flush=True)
    if comm.rank == 0:
        print(json.dumps({"benchmark": "reduced models", "h": args.h, "overrides": args.overrides,
                          "ranks": comm.size, "scenes": results, **machine()}, indent=2))


if __name__ == "__main__":
    main()
