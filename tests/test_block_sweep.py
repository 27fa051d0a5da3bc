"""fieldsplit's block sweep (solver/linear/block_sweep.py) against PETSc's PCFIELDSPLIT with the
same composition (symmetric_multiplicative) and the same sub-solvers, on the system
matrix of the perturbed sphere; and a failed sub-solve raised as SolverFailure."""

import numpy as np
import pytest
from mpi4py import MPI
from petsc4py import PETSc

from conftest import ROOT
from fluidsurf.solver.linear.block_sweep import BlockSweep, SplitRows, VertexBlockCopy
from fluidsurf.solver.linear.linear_solver import MonolithicSolver, SolverFailure
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation
from test_linear_solver import two_field_matrix


def exact_ksp(A: PETSc.Mat) -> PETSc.KSP:
    ksp = PETSc.KSP().create(PETSc.COMM_SELF)
    ksp.setType("preonly")
    ksp.getPC().setType("lu")
    ksp.getPC().setFactorSolverType("mumps")
    ksp.setOperators(A)
    return ksp


@pytest.mark.parametrize("live", [True, False])
def test_the_sweep_is_pcfieldsplits_symmetric_multiplicative(live):
    """One application to a random vector, both sub-solves exact (MUMPS): the same
    vector to rounding. live: the fast assembly's blocks (views and a gather); else the
    blocks extracted from the matrix."""
    scene = load_scene(str(ROOT / "demos" / "perturbed_sphere.toml"), overrides=["surface.h=0.2"])
    simulation = Simulation(scene, MPI.COMM_SELF)
    simulation.step()
    simulation._assemble()  # the matrix of the second step, with flow
    A = simulation.interleaving.matrix
    split = simulation.cell_assembler.split_rows if live else SplitRows.extract(
        A, simulation.interleaving.group_rows())
    v_group, scalar_group = split.groups
    assert 0 < v_group.getSize() < A.getSize()[0] == v_group.getSize() + scalar_group.getSize()
    scalar_block = split.scalar_block()

    fieldsplit = PETSc.PC().create(PETSc.COMM_SELF)
    fieldsplit.setOperators(A)
    fieldsplit.setType("fieldsplit")
    fieldsplit.setFieldSplitType(PETSc.PC.CompositeType.SYMMETRIC_MULTIPLICATIVE)
    fieldsplit.setFieldSplitIS(("v", v_group), ("scalars", scalar_group))
    fieldsplit.setUp()
    for sub in fieldsplit.getFieldSplitSubKSP():
        sub.setType("preonly")
        sub.getPC().setType("lu")
        sub.getPC().setFactorSolverType("mumps")
    sweep = PETSc.PC().create(PETSc.COMM_SELF)
    sweep.setOperators(A)
    sweep.setType("python")
    sweep.setPythonContext(BlockSweep(split, exact_ksp(split.v_block), exact_ksp(scalar_block)))
    sweep.setUp()

    x = A.createVecRight()
    x.setArray(np.random.default_rng(0).standard_normal(x.getLocalSize()))
    expected, result = A.createVecLeft(), A.createVecLeft()
    fieldsplit.apply(x, expected)
    sweep.apply(x, result)
    assert expected.norm() > 0
    result.axpy(-1.0, expected)
    print("relative difference", result.norm() / expected.norm())
    assert result.norm() <= 1e-12 * expected.norm()


def test_a_failed_sub_solve_raises_solver_failure():
    """v*'s ILU on a block with a zero pivot (its first diagonal entry and the row's
    couplings within the block zeroed): the solve raises SolverFailure naming v*."""
    n = 40
    A = two_field_matrix(n, 0.3)
    A.setValue(0, 0, 0.0)
    A.setValue(0, 2, 0.0)
    A.assemble()
    splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                            comm=PETSc.COMM_SELF) for slot in (0, 1))
    solver = MonolithicSolver(A, "fieldsplit", splits=splits,
                              petsc_options={"fieldsplit_v_pc_factor_levels": 0})
    b, x = A.createVecs()
    b.set(1.0)
    with pytest.raises(SolverFailure, match="v\\*"):
        solver.solve(b, x)


def test_vertex_block_copy_follows_its_source():
    """v*'s block in 3 x 3 vertex blocks (VertexBlockCopy) from an AIJ source whose
    pattern is not block-complete: the same matrix (entries missing from the source stay
    0), again after the source's values change; rows not in vertex groups are refused."""
    rng = np.random.default_rng(7)
    n = 12  # 4 vertices
    dense = rng.standard_normal((n, n))
    dense[np.abs(dense) < 0.6] = 0.0  # holes inside blocks too
    source = PETSc.Mat().createAIJ((n, n), comm=PETSc.COMM_SELF)
    source.setPreallocationNNZ(n)
    rows, columns = np.nonzero(dense)
    for i, j in zip(rows, columns):
        source.setValue(i, j, dense[i, j])
    source.assemble()
    copy = VertexBlockCopy(source, ((n, n), (n, n)))
    assert copy.matrix.getType() == "seqbaij" and copy.matrix.getBlockSize() == 3
    assert np.array_equal(copy.matrix.convert("dense", PETSc.Mat()).getDenseArray(), dense)
    changed = np.where(dense != 0.0, rng.standard_normal((n, n)), 0.0)
    for i, j in zip(rows, columns):  # new values, the same pattern (as at every step)
        source.setValue(i, j, changed[i, j])
    source.assemble()
    copy.update()
    assert np.array_equal(copy.matrix.convert("dense", PETSc.Mat()).getDenseArray(), changed)
    with pytest.raises(ValueError, match="12 rows are not groups of 5 per vertex"):
        VertexBlockCopy(source, ((n, n), (n, n)), (5, 3))
