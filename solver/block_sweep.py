"""fieldsplit's preconditioner: a symmetric block Gauss-Seidel sweep (v*, scalars, v*)
over two groups of the system's rows, the tangential velocity v* and the scalar fields.

PETSc's PCFIELDSPLIT applies the same sweep, but it extracts three submatrices of the
system matrix at every set-up, i.e. every step: v*'s diagonal block for its ILU and
both groups' row blocks for the sweep's residuals. On two ranks at 13k vertices that
took 13.5 ms of a 190 ms step (serially 4 ms of 250): the parallel extraction does not
halve, and it was the largest fixed cost of the parallel step (docs/performance.md).
Here the fast assembly (solver/cell_assembly.py) fills these matrices itself in the
same cell loop: serially the row blocks are views of the interleaved CSR matrix's own
arrays and v*'s block a gather of its values; in parallel each group's row block is
assembled from the cell loop's values (COO), v*'s block likewise, and the system
matrix is the two row blocks stacked (stacked_rows). For any other matrix (dolfinx's
block assembly, tests) SplitRows.extract takes them out of the matrix as PCFIELDSPLIT
did.

One application, for the right-hand side x = (x_v, x_s):
    z_v  = K_v^-1 x_v                            (v*'s ILU)
    z_s  = K_s^-1 (x_s - A_sv z_v)               (the scalar block's LU)
    y_v  = z_v + K_v^-1 (x_v - A_vv z_v - A_vs z_s),   y_s = z_s,
which is PCFIELDSPLIT's symmetric_multiplicative composition of the two splits
(tests/test_block_sweep.py compares the two).
"""

from __future__ import annotations

from petsc4py import PETSc

from fluidsurf.solver.errors import SolverFailure


class SplitRows:
    """The system's rows in two groups, v* and the scalar fields: each group's rows with
    every column as a matrix (`row_blocks`: a group's rows numbered on their own, its
    columns the system's) and v*'s diagonal block (`v_block`).

    groups: each group's rows, a sorted IS of the system's global numbering.
    Either extracted from an assembled matrix (`extract`; `refresh` extracts again), or
    live: kept current by whoever assembles them (the fast assembly), with `matrix`
    (the system's AIJ, if there is one) only for taking out the scalar block.
    """

    def __init__(self, groups: tuple[PETSc.IS, PETSc.IS], row_blocks: tuple[PETSc.Mat, PETSc.Mat],
                 v_block: PETSc.Mat | None, matrix: PETSc.Mat | None = None, live: bool = True):
        self.groups = groups
        self.row_blocks = row_blocks
        self.v_block = v_block
        self._matrix = matrix
        self._live = live
        # PETSc 3.18's MPIAIJ submatrix can go wrong when the row and column IS are one
        # object (solver/linear_solver.py, VertexInterleaving): separate equal ones.
        self._columns = tuple(group.duplicate() for group in groups)
        # The scalar row block's own rows (its local range), to take its scalar columns.
        start, end = row_blocks[1].getOwnershipRange()
        self._scalar_block_rows = PETSc.IS().createStride(end - start, start, 1,
                                                          comm=row_blocks[1].getComm())

    @classmethod
    def extract(cls, A: PETSc.Mat, groups: tuple[PETSc.IS, PETSc.IS]) -> "SplitRows":
        """The blocks taken out of the assembled matrix A (again at each `refresh`)."""
        split = cls(groups, tuple(A.createSubMatrix(group, None) for group in groups),
                    None, matrix=A, live=False)
        split.v_block = A.createSubMatrix(groups[0], split._columns[0])
        return split

    def refresh(self) -> None:
        """Extracted blocks: take them out of the matrix again (it has changed)."""
        if self._live:
            return
        for group, block in zip(self.groups, self.row_blocks):
            self._matrix.createSubMatrix(group, None, block)
        self._matrix.createSubMatrix(self.groups[0], self._columns[0], self.v_block)

    def scalar_block(self, reuse: PETSc.Mat | None = None) -> PETSc.Mat:
        """The scalar fields' diagonal block (into `reuse` if given: same pattern), taken
        from the system's AIJ matrix where there is one, else from their row block."""
        if self._matrix is not None:
            return self._matrix.createSubMatrix(self.groups[1], self._columns[1], reuse)
        return self.row_blocks[1].createSubMatrix(self._scalar_block_rows, self._columns[1],
                                                  reuse)

    def destroy(self) -> None:
        for obj in (*self._columns, self._scalar_block_rows):
            obj.destroy()
        if not self._live:  # extracted: ours (live blocks belong to their assembler)
            for obj in (*self.row_blocks, self.v_block):
                obj.destroy()


class RowBlockOperator:
    """A petsc4py python Mat: the system matrix as its two groups' row blocks stacked
    (the parallel fast assembly's, which assembles only the row blocks). Its product is
    theirs; GMRES needs nothing else of it."""

    def __init__(self, split: SplitRows):
        self.split = split

    def mult(self, mat: PETSc.Mat, x: PETSc.Vec, y: PETSc.Vec) -> None:
        for group, rows in zip(self.split.groups, self.split.row_blocks):
            y_group = y.getSubVector(group)
            rows.mult(x, y_group)
            y.restoreSubVector(group, y_group)


def _copy_into(part: PETSc.Vec, whole: PETSc.Vec, group: PETSc.IS) -> None:
    """whole's entries in group = part."""
    view = whole.getSubVector(group)
    part.copy(view)
    whole.restoreSubVector(group, view)


def stacked_rows(split: SplitRows) -> PETSc.Mat:
    """The system matrix as split's row blocks stacked: a RowBlockOperator (square, in
    the system's layout)."""
    columns = split.row_blocks[0].getSizes()[1]
    matrix = PETSc.Mat().createPython((columns, columns), RowBlockOperator(split),
                                      comm=split.row_blocks[0].getComm())
    matrix.setUp()
    return matrix


class BlockSweep:
    """A petsc4py python PC: the symmetric block Gauss-Seidel sweep of the module
    docstring, with v*'s solve `v_ksp` (operator split.v_block) and the scalar fields'
    `scalar_ksp` (operator: their diagonal block, which the caller refreshes), each
    applied once per solve (preonly KSPs, their PCs set from options)."""

    def __init__(self, split: SplitRows, v_ksp: PETSc.KSP, scalar_ksp: PETSc.KSP):
        self.split = split
        self.v_ksp, self.scalar_ksp = v_ksp, scalar_ksp
        v_rows, scalar_rows = split.row_blocks
        self._w = v_rows.createVecRight()  # (z_v, z_s) in the system's layout
        self._t_v, self._z_v, self._d_v = (v_rows.createVecLeft() for _ in range(3))
        self._t_s, self._z_s = (scalar_rows.createVecLeft() for _ in range(2))

    def setUp(self, pc: PETSc.PC) -> None:
        self.split.refresh()

    def _solve(self, ksp: PETSc.KSP, b: PETSc.Vec, x: PETSc.Vec, name: str) -> None:
        ksp.solve(b, x)
        if ksp.getConvergedReason() < 0:
            raise SolverFailure(f"the block sweep's {name} solve failed (KSP reason "
                                f"{ksp.getConvergedReason()}, e.g. a zero pivot)")

    def apply(self, pc: PETSc.PC, x: PETSc.Vec, y: PETSc.Vec) -> None:
        # The sub-solves write into vectors of their own: a sub-vector (a view) lacks
        # operations a sub-PC may use (VecPermute in solver/block_lu.py).
        v_group, scalar_group = self.split.groups
        v_rows, scalar_rows = self.split.row_blocks
        w, z_v, z_s, d_v = self._w, self._z_v, self._z_s, self._d_v
        x_v, x_s = x.getSubVector(v_group), x.getSubVector(scalar_group)
        self._solve(self.v_ksp, x_v, z_v, "v*")
        w.zeroEntries()
        _copy_into(z_v, w, v_group)
        scalar_rows.mult(w, self._t_s)                              # A_sv z_v
        self._t_s.aypx(-1.0, x_s)
        self._solve(self.scalar_ksp, self._t_s, z_s, "scalar fields'")
        _copy_into(z_s, w, scalar_group)
        v_rows.mult(w, self._t_v)                                   # A_vv z_v + A_vs z_s
        self._t_v.aypx(-1.0, x_v)
        self._solve(self.v_ksp, self._t_v, d_v, "v*")              # the backward correction
        d_v.axpy(1.0, z_v)
        x.restoreSubVector(v_group, x_v)
        x.restoreSubVector(scalar_group, x_s)
        _copy_into(d_v, y, v_group)
        _copy_into(z_s, y, scalar_group)

    def destroy(self, pc: PETSc.PC) -> None:
        for obj in (self._w, self._t_v, self._z_v, self._d_v, self._t_s, self._z_s):
            obj.destroy()

    def view(self, pc: PETSc.PC, viewer: PETSc.Viewer) -> None:
        viewer.printfASCII("  symmetric block Gauss-Seidel sweep (v*, scalar fields, v*)\n")
        for name, ksp in (("v*", self.v_ksp), ("scalar fields", self.scalar_ksp)):
            viewer.printfASCII(f"  {name}:\n")
            ksp.view(viewer)
