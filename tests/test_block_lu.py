"""VertexBlockLU (fieldsplit's serial scalar solve): the exact solve of a matrix of
vertex blocks, refactorised on new values, with a fill-reducing METIS order, and a
clear failure on a singular vertex block."""

import numpy as np
import pytest
from petsc4py import PETSc

from fluidsurf.solver.linear.block_lu import VertexBlockLU
from fluidsurf.solver.linear.linear_solver import SolverFailure
from fluidsurf.solver.linear.metis import nested_dissection


def grid_graph(n: int):
    """The vertex graph of an n x n periodic grid (4 neighbours): CSR adjacency."""
    index = np.arange(n * n).reshape(n, n)
    neighbours = np.stack([np.roll(index, shift, axis) for shift in (1, -1)
                           for axis in (0, 1)], axis=-1).reshape(n * n, 4)
    neighbours.sort(axis=1)
    return np.arange(0, 4 * n * n + 1, 4), neighbours.ravel()


def block_matrix(n: int, k: int, seed: int, singular_vertex: int | None = None):
    """A nonsymmetric matrix of k x k blocks on the grid graph: random off-diagonal
    blocks, diagonal blocks dominant, and (k = 3) the middle unknown of each vertex
    without a diagonal entry: a no-pivoting scalar LU of these rows would divide by
    zero; the block LU, which inverts each vertex's block whole, must not. Returns the
    AIJ matrix and its dense copy."""
    rng = np.random.default_rng(seed)
    indptr, neighbours = grid_graph(n)
    vertices = n * n
    dense = np.zeros((k * vertices, k * vertices))
    for i in range(vertices):
        for j in neighbours[indptr[i]:indptr[i + 1]]:
            dense[k * i:k * i + k, k * j:k * j + k] = rng.uniform(-0.2, 0.2, (k, k))
        diagonal = rng.uniform(-0.5, 0.5, (k, k)) + 3 * np.eye(k)
        if k == 3:
            diagonal[1, 1] = 0.0
        if i == singular_vertex:
            diagonal[:] = 1.0  # rank 1
        dense[k * i:k * i + k, k * i:k * i + k] = diagonal
    A = PETSc.Mat().createAIJ(dense.shape, comm=PETSc.COMM_SELF)
    rows, columns = np.nonzero(dense)
    indptr = np.searchsorted(rows, np.arange(dense.shape[0] + 1)).astype(PETSc.IntType)
    A.setPreallocationCSR((indptr, columns.astype(PETSc.IntType)))
    A.setValuesCSR(indptr, columns.astype(PETSc.IntType), dense[rows, columns])
    A.assemble()
    return A, dense


def block_lu(A: PETSc.Mat, k: int, prefix: str) -> PETSc.PC:
    PETSc.Options()[f"{prefix}pc_vertex_block_size"] = k
    pc = PETSc.PC().create(PETSc.COMM_SELF)
    pc.setOptionsPrefix(prefix)
    pc.setOperators(A)
    pc.setType("python")
    pc.setPythonContext(VertexBlockLU())
    return pc


@pytest.mark.parametrize("k", [1, 2, 3])
def test_block_lu_solves_exactly_and_refactorises_new_values(k):
    A, dense = block_matrix(12, k, seed=k)
    pc = block_lu(A, k, f"blocklu{k}_")
    try:
        b, x = A.createVecs()
        b.setArray(np.random.default_rng(0).standard_normal(b.getSize()))
        pc.setUp()
        pc.apply(b, x)
        exact = np.linalg.solve(dense, b.array_r)
        assert np.abs(x.array_r - exact).max() <= 1e-12 * np.abs(exact).max()
        assert pc.getPythonContext().block_size == k
        # New values on the same nonzeros (a refresh): the new matrix's solve.
        B, dense_b = block_matrix(12, k, seed=10 + k)
        A.setValuesCSR(*B.getValuesCSR())
        A.assemble()
        pc.setUp()
        pc.apply(b, x)
        exact = np.linalg.solve(dense_b, b.array_r)
        assert np.abs(x.array_r - exact).max() <= 1e-12 * np.abs(exact).max()
    finally:
        pc.destroy()


def test_nested_dissection_is_a_permutation_that_cuts_fill():
    """On a 30 x 30 periodic grid METIS's order fills the block LU at least 3x less
    than a random order (the fill a bad order costs in factor memory and solve time)."""
    n, k = 30, 2
    indptr, neighbours = grid_graph(n)
    order = nested_dissection(indptr, neighbours)
    assert np.array_equal(np.sort(order), np.arange(n * n))
    A, _ = block_matrix(n, k, seed=1)
    pc = block_lu(A, k, "blocklu_fill_")
    try:
        pc.setUp()
        metis_fill = pc.getPythonContext()._lu.getFactorMatrix().getInfo()["nz_used"]
    finally:
        pc.destroy()
    # The same matrix with its vertices shuffled, factorised in natural order.
    shuffle = np.random.default_rng(2).permutation(n * n)
    unknowns = PETSc.IS().createGeneral((k * shuffle[:, None] + np.arange(k)).ravel()
                                        .astype(PETSc.IntType), comm=PETSc.COMM_SELF)
    shuffled = A.createSubMatrix(unknowns, unknowns)
    natural = PETSc.PC().create(PETSc.COMM_SELF)
    natural.setOperators(shuffled)
    natural.setType("lu")
    natural.setFactorOrdering("natural")
    natural.setUp()
    random_fill = natural.getFactorMatrix().getInfo()["nz_used"]
    natural.destroy()
    print("factor entries: METIS", metis_fill, "random", random_fill)
    assert 3 * metis_fill < random_fill


def test_a_singular_vertex_block_fails_with_a_named_reason():
    A, _ = block_matrix(6, 3, seed=3, singular_vertex=7)
    pc = block_lu(A, 3, "blocklu_singular_")
    try:
        with pytest.raises(SolverFailure, match="scalar block's LU failed"):
            pc.setUp()
    finally:
        pc.destroy()


def test_unknowns_not_in_vertex_groups_are_refused():
    A, _ = block_matrix(4, 1, seed=4)  # 16 unknowns, not groups of 3
    pc = block_lu(A, 3, "blocklu_groups_")
    try:
        with pytest.raises(ValueError, match="16 unknowns are not groups of 3"):
            pc.setUp()
    finally:
        pc.destroy()


def test_a_solver_alive_at_exit_does_not_crash_the_interpreter():
    """A one-rank fieldsplit solver (its PCs python PCs) held until the process exits,
    and its PCs held by the script too: PetscFinalize would destroy them after Python
    has finalised (a segfault, exit code 59, before solvers were destroyed at exit and
    their python PCs dropped)."""
    import subprocess
    import sys

    script = """
import numpy as np
from petsc4py import PETSc
from fluidsurf.solver.linear.linear_solver import MonolithicSolver
n = 40
A = PETSc.Mat().createAIJ([n, n], nnz=5, comm=PETSc.COMM_SELF)
for i in range(n):
    for offset, value in ((0, 4.0), (-2, -1.0), (2, 1.0), (-1, 0.1), (1, 0.1)):
        if 0 <= i + offset < n:
            A.setValue(i, i + offset, value)
A.assemble()
splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                        comm=PETSc.COMM_SELF) for slot in (0, 1))
solver = MonolithicSolver(A, "fieldsplit", splits=splits)
b, x = A.createVecs()
b.set(1.0)
solver.solve(b, x)
assert solver.sub_ksps[1].getPC().getType() == "python"
# References to the python PCs held past the solver's destroy at exit.
held_pcs = (solver.ksp.getPC(), solver.sub_ksps[1].getPC())
print("solved")
"""
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0 and "solved" in result.stdout, result.stderr[-2000:]
