"""Run under mpirun by tests/test_cell_assembly.py: the parallel fast assembly (COO)
against dolfinx's block assembly on one distributed mesh. Prints one JSON line (rank 0):
the relative infinity-norm differences of the interleaved matrices and right-hand
sides and both matrices' nonzero counts, per scene given on the command line. (At the
initial state: the two simulations share one mesh, which a step would move twice.)"""

import json
import sys

from mpi4py import MPI
from petsc4py import PETSc

from fluidsurf.solver.scene import load_scene
from fluidsurf.solver.simulation import Simulation
from fluidsurf.solver.surfaces import create_surface


def compare(path: str) -> dict:
    scene = load_scene(path, ["surface.h=0.2"])
    surface = create_surface(scene.surface, MPI.COMM_WORLD)
    fast = Simulation(scene, MPI.COMM_WORLD, surface=surface)
    blocks = Simulation(scene, MPI.COMM_WORLD, surface=surface, cell_assembly=False)
    fast._assemble()
    blocks._assemble()
    a, b = fast.interleaving.matrix, blocks.interleaving.matrix
    difference = a.copy()
    difference.axpy(-1.0, b, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    rhs_difference = fast.interleaving.rhs.copy()
    rhs_difference.axpy(-1.0, blocks.interleaving.rhs)
    return {"difference": difference.norm(PETSc.NormType.INFINITY)
            / b.norm(PETSc.NormType.INFINITY),
            "rhs_difference": rhs_difference.norm(PETSc.NormType.INFINITY)
            / blocks.interleaving.rhs.norm(PETSc.NormType.INFINITY),
            "nonzeros": [a.getInfo()["nz_used"], b.getInfo()["nz_used"]],
            "fast_path": fast.cell_assembler is not None and blocks.cell_assembler is None}


results = {path: compare(path) for path in sys.argv[1:]}
if MPI.COMM_WORLD.rank == 0:
    print(json.dumps(results))
