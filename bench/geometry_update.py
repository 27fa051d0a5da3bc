"""Benchmark: the geometry update between time steps (paper steps 1-3).

Times, on the perturbed sphere at the paper's mesh size h = 4.68e-2 (about 7k
vertices) and at h/2 (4x the vertices): mesh motion X += tau V nu, the normal update
nu <- normalise(nu - tau grad_S V) with grad_S V recovered at the vertices, and the
curvature reconstruction (B, H, K, ||B||^2) from nu, each including its vertex sums
across ranks. Prints one JSON object: median and min of the repeats in milliseconds,
problem size, ranks and machine.

    .venv/bin/python bench/geometry_update.py [--repeats 50]
    mpirun -n 2 .venv/bin/python bench/geometry_update.py
"""

import argparse
import json
import platform
import time

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.mesh.surfaces import create_surface
from fluidsurf.solver.output.run_output import cpu_name
from fluidsurf.solver.scene.surface_spec import SurfaceSpec


def time_call(comm, function, repeats):
    samples = []
    for _ in range(repeats):
        comm.Barrier()
        start = time.perf_counter()
        function()
        comm.Barrier()
        samples.append(time.perf_counter() - start)
    return 1e3 * float(np.median(samples)), 1e3 * float(np.min(samples))


def bench_size(comm, h, repeats):
    surface = create_surface(SurfaceSpec(kind="perturbed-sphere", h=h, r0=0.4), comm)
    geometry = surface.vertex_geometry
    normals = surface.normals.copy()
    x = geometry.x
    velocity = 1e-3 * np.sin(3 * x[:, 0]) * np.cos(2 * x[:, 2])
    tau = 1e-3

    def move():
        geometry.move_vertices(velocity, normals, tau)

    def normal_update():
        geometry.update_normals_inplace(normals, velocity, tau)

    def curvature():
        geometry.curvature(normals)

    def full_update():
        geometry.move_vertices(velocity, normals, tau)
        geometry.update_normals_inplace(normals, velocity, tau)
        geometry.curvature(normals)

    report = geometry.report()
    result = {"h": h, "vertices": report.vertices, "cells": report.cells}
    for name, function in [("move_ms", move), ("normal_update_ms", normal_update),
                           ("curvature_ms", curvature), ("steps_1_3_ms", full_update)]:
        median, best = time_call(comm, function, repeats)
        result[name] = round(median, 3)
        result[name.replace("_ms", "_min_ms")] = round(best, 3)
    return result


def main():
    quiet_logging()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=50)
    parser.add_argument("--sizes", type=float, nargs="+", default=[4.68e-2, 2.34e-2])
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    results = [bench_size(comm, h, args.repeats) for h in args.sizes]
    if comm.rank == 0:
        if len(results) > 1:
            growth = np.log(results[-1]["steps_1_3_ms"] / results[0]["steps_1_3_ms"]) / np.log(
                results[-1]["vertices"] / results[0]["vertices"])
        else:
            growth = None
        print(json.dumps({
            "benchmark": "geometry update (steps 1-3)",
            "ranks": comm.size, "repeats": args.repeats, "cpu": cpu_name(),
            "machine": platform.machine(), "python": platform.python_version(),
            "sizes": results,
            "growth_exponent_in_vertices": None if growth is None else round(float(growth), 3),
        }, indent=2))


if __name__ == "__main__":
    main()
