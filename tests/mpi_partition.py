"""Run under mpirun by tests/test_partition.py: the surface's partition over the ranks.
Prints one JSON line (rank 0): per rank its owned cells and vertices and a digest of
its cells' sorted centroids."""

import hashlib
import json
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.mesh.surfaces import create_surface
from fluidsurf.solver.scene.scene import load_scene

comm = MPI.COMM_WORLD
surface = create_surface(load_scene(sys.argv[1], ["surface.h=0.15"]).surface, comm)
mesh = surface.mesh
cells = mesh.topology.index_map(2).size_local
centroids = np.round(mesh.geometry.x[mesh.geometry.dofmap.array.reshape(-1, 3)[:cells]]
                     .mean(axis=1), 9)
centroids = centroids[np.lexsort(centroids.T[::-1])]
mine = {"cells": cells, "vertices": mesh.topology.index_map(0).size_local,
        "digest": hashlib.sha1(centroids.tobytes()).hexdigest()}
ranks = comm.gather(mine, root=0)
if comm.rank == 0:
    print(json.dumps(ranks))
