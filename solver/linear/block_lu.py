"""The scalar block's solve: a one-rank LU of vertex blocks in a nested-dissection order
(on several ranks one per rank, on overlapping blocks under PCASM).

fieldsplit (solver/linear/linear_solver.py) applies an exact solve of the block of the scalar
fields (V, p, H: one small dense block per pair of neighbouring vertices) once per GMRES
iteration, and refactorises it only when the lagged factors cost more than they save.
So the triangular solves, not the factorisation, dominate, and PETSc's own block-CSR
(BAIJ) triangular solve on a METIS nested-dissection ordering of the vertices is several
times faster than MUMPS's solve phase on the same block. Its factorisation is slower
than MUMPS's (no dense supernodes), a cost paid only at refreshes (measurements in
docs/performance.md).

METIS's nested dissection (solver/linear/metis.py) orders the vertex graph; the matrix is
permuted once into that order, so that PETSc factorises it with its natural-ordering
BAIJ kernels and no permutation. PETSc's
LU does not pivot; its BAIJ kernels invert each vertex's diagonal block whole, so a
small single diagonal entry (p's is 0.02 against V-H couplings of 2 at the paper's
resolution) does not matter, and a singular block raises SolverFailure.
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from fluidsurf.solver.errors import SolverFailure
from fluidsurf.solver.linear.metis import nested_dissection
from fluidsurf.solver.linear.petsc_capi import failed_reason


class VertexBlockLU:
    """A petsc4py python PC: the exact LU of a serial AIJ operator whose unknowns come in
    consecutive groups of `block_size` per vertex (the option `pc_vertex_block_size`
    under the PC's prefix, read at the first set-up; default 1).

    The first set-up orders the vertices (nested dissection) and builds the permuted
    block matrix with a map from the operator's CSR values to its block values; later
    set-ups (a new matrix with the same nonzeros) copy the values and factorise again.
    """

    def __init__(self):
        self.block_size = None
        # Built at the first set-up (_build).
        self._lu = self._blocks = self._x = self._unknown_order = None

    def setUp(self, pc: PETSc.PC) -> None:
        A = pc.getOperators()[0]
        if A.getComm().getSize() > 1:
            raise RuntimeError("VertexBlockLU factorises a matrix of one rank; on several "
                               "ranks use it as PCASM's sub-PC (fieldsplit's default)")
        indptr, indices, values = A.getValuesCSR()
        if self._lu is None:
            self.block_size = PETSc.Options(pc.getOptionsPrefix()).getInt(
                "pc_vertex_block_size", 1)
            self._build(A.getSize()[0], indptr, indices)
        self._blocks.setValuesBlockedCSR(self._block_indptr, self._block_indices,
                                         self._block_values(values))
        self._blocks.assemble()  # raises its state: the set-up below refactorises
        self._lu.setUp()
        reason = failed_reason(self._lu)
        if reason != 0:
            raise SolverFailure("the scalar block's LU failed (PCFailedReason "
                                f"{reason}: a singular vertex block or Schur complement)")

    def _build(self, n: int, indptr: np.ndarray, indices: np.ndarray) -> None:
        k = self.block_size
        if n % k:
            raise ValueError(f"{n} unknowns are not groups of {k} per vertex")
        vertices = n // k
        row_of_entry = np.repeat(np.arange(n), np.diff(indptr))
        # The vertex graph: a block (I, J) exists where any of its entries does.
        pairs = np.unique(row_of_entry // k * vertices + indices // k)
        block_rows, block_columns = np.divmod(pairs, vertices)
        off_diagonal = block_rows != block_columns
        graph_indptr = np.searchsorted(block_rows[off_diagonal], np.arange(vertices + 1))
        order = nested_dissection(graph_indptr, block_columns[off_diagonal])
        position = np.empty(vertices, np.int32)
        position[order] = np.arange(vertices, dtype=np.int32)
        # Blocks renumbered and sorted by (new row, new column): a block CSR.
        new_pairs = np.sort(position[block_rows].astype(np.int64) * vertices
                            + position[block_columns])
        new_rows, new_columns = np.divmod(new_pairs, vertices)
        self._block_indptr = np.searchsorted(new_rows, np.arange(vertices + 1)).astype(np.int32)
        self._block_indices = new_columns.astype(np.int32)
        # Each entry's place in setValuesBlockedCSR's layout: the blocks one after
        # another, each k x k row-major.
        new_row = position[row_of_entry // k].astype(np.int64)
        block = np.searchsorted(new_pairs, new_row * vertices + position[indices // k])
        self._value_place = k * k * block + (row_of_entry % k) * k + indices % k
        self._stored = np.zeros(k * k * len(new_pairs))
        # The unknowns in the new order: unknown_order[i] is the operator's index of the
        # permuted system's i-th.
        self._unknown_order = PETSc.IS().createGeneral(
            (k * order[:, None] + np.arange(k)).ravel().astype(PETSc.IntType), comm=PETSc.COMM_SELF)
        self._blocks = PETSc.Mat().createBAIJ(
            (n, n), k, csr=(self._block_indptr, self._block_indices, self._stored),
            comm=PETSc.COMM_SELF)
        self._lu = PETSc.PC().create(PETSc.COMM_SELF)
        self._lu.setType("lu")
        self._lu.setFactorSolverType("petsc")
        self._lu.setFactorOrdering("natural")
        self._lu.setOperators(self._blocks)
        self._x = self._blocks.createVecRight()

    def _block_values(self, values: np.ndarray) -> np.ndarray:
        self._stored[self._value_place] = values
        return self._stored

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        # VecPermute, not numpy indexing: a third of the cost at this size (petsc4py's
        # array views cost more than the gather itself).
        x.copy(self._x)
        self._x.permute(self._unknown_order)
        self._lu.apply(self._x, y)
        y.permute(self._unknown_order, invert=True)

    def destroy(self, pc: PETSc.PC) -> None:
        for obj in (self._lu, self._blocks, self._x, self._unknown_order):
            if obj is not None:
                obj.destroy()
        self._lu = self._blocks = self._x = self._unknown_order = None

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer) -> None:
        viewer.printfASCII(f"  LU of {self.block_size}x{self.block_size} vertex blocks "
                           "(BAIJ, METIS nested dissection)\n")
