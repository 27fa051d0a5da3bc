"""Run under mpirun by tests/test_cell_assembly.py: the parallel fast assembly (COO)
against dolfinx's block assembly on one distributed mesh. Prints one JSON line (rank 0):
per scene given on the command line and per solver (the scene's own, and lagged-lu),
the relative infinity-norm differences of the matrices and right-hand sides and the
matrices' nonzero counts. The matrices are the interleaved matrix, or where the fast
assembly keeps fieldsplit's blocks instead (solver/linear/block_sweep.py) each of those against
the same block of dolfinx's matrix. (At the initial state: the two simulations share
one mesh, which a step would move twice.)"""

import json
import sys

from mpi4py import MPI
from petsc4py import PETSc

from fluidsurf.solver.mesh.surfaces import create_surface
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation


def relative_difference(a: PETSc.Mat, b: PETSc.Mat) -> float:
    difference = a.copy()
    difference.axpy(-1.0, b, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
    return difference.norm(PETSc.NormType.INFINITY) / b.norm(PETSc.NormType.INFINITY)


def compare(path: str, overrides: list[str]) -> dict:
    scene = load_scene(path, ["surface.h=0.2", *overrides])
    surface = create_surface(scene.surface, MPI.COMM_WORLD)
    fast = Simulation(scene, MPI.COMM_WORLD, surface=surface)
    blocks = Simulation(scene, MPI.COMM_WORLD, surface=surface, cell_assembly=False)
    fast._assemble()
    blocks._assemble()
    reference = blocks.interleaving.matrix
    split = fast.cell_assembler.split_rows if fast.cell_assembler is not None else None
    if split is None:
        pairs = [(fast.interleaving.matrix, reference)]
    else:
        v_columns = split.groups[0].duplicate()
        pairs = [(split.row_blocks[0], reference.createSubMatrix(split.groups[0], None)),
                 (split.row_blocks[1], reference.createSubMatrix(split.groups[1], None)),
                 (split.v_block, reference.createSubMatrix(split.groups[0], v_columns)),
                 (split.sv_block, reference.createSubMatrix(split.groups[1], v_columns))]
    rhs_difference = fast.interleaving.rhs.copy()
    rhs_difference.axpy(-1.0, blocks.interleaving.rhs)
    return {"split": split is not None,
            "differences": [relative_difference(a, b) for a, b in pairs],
            "nonzeros": [[a.getInfo()["nz_used"], b.getInfo()["nz_used"]] for a, b in pairs],
            # v*'s blocks are kept in vertex blocks: explicit zeros in partly empty ones.
            "vertex_blocks": [a.getType().endswith("baij") for a, _ in pairs],
            "rhs_difference": rhs_difference.norm(PETSc.NormType.INFINITY)
            / blocks.interleaving.rhs.norm(PETSc.NormType.INFINITY),
            "fast_path": fast.cell_assembler is not None and blocks.cell_assembler is None,
            # Kept until every rank is done: PETSc objects freed by the ranks' garbage
            # collectors in different orders can deadlock a collective destroy.
            "_alive": (fast, blocks, pairs)}


results = {f"{path} {' '.join(overrides)}": compare(path, overrides)
           for path in sys.argv[1:] for overrides in ([], ["solver.method=lagged-lu"])}
MPI.COMM_WORLD.Barrier()
if MPI.COMM_WORLD.rank == 0:
    print(json.dumps({key: {k: v for k, v in result.items() if k != "_alive"}
                      for key, result in results.items()}))
