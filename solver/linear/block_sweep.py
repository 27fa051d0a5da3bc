"""fieldsplit's preconditioner: a symmetric block Gauss-Seidel sweep (v*, scalars, v*)
over two groups of the system's rows, the tangential velocity v* and the scalar fields.

PETSc's PCFIELDSPLIT applies the same sweep, but it extracts three submatrices of the
system matrix at every set-up, i.e. every step: v*'s diagonal block for its ILU and
both groups' row blocks for the sweep's residuals. The parallel extraction does not
halve with two ranks, and it was the largest fixed cost of the parallel step
(docs/performance.md).
Here the fast assembly (solver/assembly/cell_assembly.py) fills these matrices itself in the
same cell loop: serially the row blocks are views of the interleaved CSR matrix's own
arrays; in parallel each group's row block is assembled from the cell loop's values
(COO), and the system matrix is the two row blocks stacked (stacked_rows). v*'s block
and the scalar rows' v* columns (the first residual's) are kept in 3 x 3 vertex blocks
(BAIJ), gathered from the row blocks (VertexBlockCopy). For any other matrix
(dolfinx's block assembly, tests) SplitRows.extract takes them out of the matrix as
PCFIELDSPLIT did.

One application, for the right-hand side x = (x_v, x_s):
    z_v  = K_v^-1 x_v                            (v*'s ILU)
    z_s  = K_s^-1 (x_s - A_sv z_v)               (the scalar block's LU)
    y_v  = z_v + K_v^-1 (x_v - A_vv z_v - A_vs z_s),   y_s = z_s,
which is PCFIELDSPLIT's symmetric_multiplicative composition of the two splits
(tests/test_block_sweep.py compares the two).
"""

from __future__ import annotations

import numpy as np
from petsc4py import PETSc

from fluidsurf.solver.errors import SolverFailure
from fluidsurf.solver.linear.petsc_capi import local_value_arrays


class SplitRows:
    """The system's rows in two groups, v* and the scalar fields: each group's rows with
    every column as a matrix (`row_blocks`: a group's rows numbered on their own, its
    columns the system's), v*'s diagonal block (`v_block`) and, optionally, the scalar
    rows' v* columns (`sv_block`: the sweep's first residual needs no more), kept in
    vertex blocks by VertexBlockCopy where the solver's rows come so many to a vertex.

    groups: each group's rows, a sorted IS of the system's global numbering.
    Either extracted from an assembled matrix (`extract`; `refresh` extracts again), or
    live: kept current by whoever assembles them (the fast assembly), with `matrix`
    (the system's AIJ, if there is one) only for taking out the scalar block.
    """

    def __init__(self, groups: tuple[PETSc.IS, PETSc.IS], row_blocks: tuple[PETSc.Mat, PETSc.Mat],
                 v_block: PETSc.Mat | None, matrix: PETSc.Mat | None = None, live: bool = True,
                 sv_block: PETSc.Mat | None = None):
        self.groups = groups
        self.row_blocks = row_blocks
        self.v_block = v_block
        self.sv_block = sv_block
        self._matrix = matrix
        self._live = live
        # PETSc 3.18's MPIAIJ submatrix can go wrong when the row and column IS are one
        # object (solver/linear/linear_solver.py, VertexInterleaving): separate equal ones.
        self._columns = tuple(group.duplicate() for group in groups)
        # The scalar row block's own rows (its local range), to take its scalar columns.
        start, end = row_blocks[1].getOwnershipRange()
        self._scalar_block_rows = PETSc.IS().createStride(end - start, start, 1,
                                                          comm=row_blocks[1].getComm())

    @classmethod
    def extract(cls, A: PETSc.Mat, groups: tuple[PETSc.IS, PETSc.IS],
                per_vertex: tuple[int, int] | None = None) -> "SplitRows":
        """The blocks taken out of the assembled matrix A (again at each `refresh`).
        per_vertex: the groups' rows per vertex (each vertex's consecutive), to keep
        v*'s block and the scalar rows' v* columns in vertex blocks (VertexBlockCopy,
        as the fast assembly does); None: v*'s block as extracted, no coupling block."""
        split = cls(groups, tuple(A.createSubMatrix(group, None) for group in groups),
                    None, matrix=A, live=False)
        split._extracted, split._copies = [], []
        if per_vertex is None:
            split.v_block = A.createSubMatrix(groups[0], split._columns[0])
            split._extracted.append((groups[0], split._columns[0], split.v_block))
            return split
        v_k, scalars_k = per_vertex
        for rows, columns, k in ((groups[0], split._columns[0], (v_k, v_k)),
                                 (groups[1], split._columns[0], (scalars_k, v_k))):
            block = A.createSubMatrix(rows, columns)
            split._extracted.append((rows, columns, block))
            split._copies.append(VertexBlockCopy(block, block.getSizes(), k))
        split.v_block, split.sv_block = (copy.matrix for copy in split._copies)
        return split

    def refresh(self) -> None:
        """Extracted blocks: take them out of the matrix again (it has changed)."""
        if self._live:
            return
        for group, block in zip(self.groups, self.row_blocks):
            self._matrix.createSubMatrix(group, None, block)
        for rows, columns, block in self._extracted:
            self._matrix.createSubMatrix(rows, columns, block)
        for copy in self._copies:
            copy.update()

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
            for obj in (*self.row_blocks, *(block for *_, block in self._extracted),
                        *(copy.matrix for copy in self._copies)):
                obj.destroy()


class VertexBlockCopy:
    """A block of the system matrix in vertex blocks (`matrix`): the rows of an assembled
    AIJ matrix `source` and its v* columns, as block-CSR (BAIJ) where a vertex
    has as many of the rows as of the columns (v*'s diagonal block: 3 x 3; the scalar
    rows by v* columns with three scalar fields), else AIJ; its values gathered by
    `update` from the source's arrays. The source is a group's row block (the fast
    assembly's: columns of the whole system, which `columns` maps to the groups) or the
    block itself (extracted: columns None).

    Block storage, not AIJ, for v*'s block: its ILU(1) gives the same iterations, and
    its solves and set-up (the ILU and PCASM's overlapping block) cost about half as
    much (docs/performance.md).

    Where each entry's value lies in the source's arrays is found once, by writing each
    source entry's number into them and inserting the numbers into the new matrix: no
    storage order or column map of PETSc's is assumed.
    """

    def __init__(self, source: PETSc.Mat, sizes, per_vertex: tuple[int, int] = (3, 3),
                 columns=None):
        """sizes: the block's ((local, global) rows, (local, global) columns), per_vertex
        of each per vertex (a vertex's consecutive); columns: of the source's global
        columns, the group each is in and its index there (the block takes v*'s, group
        0), or None (the source's columns are the block's)."""
        for (local, total), k, what in zip(sizes, per_vertex, ("rows", "columns")):
            if local % k or total % k:
                raise ValueError(f"the block's {local} {what} are not groups of {k} per vertex")
        comm = source.getComm()
        # The source's arrays, kept: they stay in place while its nonzero pattern does.
        self._sources = sources = local_value_arrays(source)
        saved = [array.copy() for array in sources]
        first = 1  # numbers from 1: an entry that stays 0 has no source entry
        for array in sources:
            array[:] = np.arange(first, first + len(array))
            first += len(array)
        indptr, source_columns, numbers = source.getValuesCSR()
        for array, values in zip(sources, saved):
            array[:] = values
        if columns is None:
            block_columns, kept = source_columns, np.ones(len(source_columns), dtype=bool)
        else:
            group, block_columns = columns(source_columns)
            kept = group == 0
        local_rows = np.repeat(np.arange(len(indptr) - 1), np.diff(indptr))[kept]
        block_columns = block_columns[kept].astype(PETSc.IntType)
        numbers = numbers[kept]
        row_entries = np.searchsorted(local_rows, np.arange(len(indptr)))
        # The rank's first row and column, and the (vertex) blocks of each block row in
        # the diagonal part (owned columns) and in the other.
        if comm.getSize() > 1:
            row_start, column_start = (comm.tompi4py().exscan(size[0]) or 0 for size in sizes)
        else:
            row_start = column_start = 0
        rows_k, columns_k = per_vertex
        blocked = rows_k == columns_k
        if not blocked:
            rows_k = columns_k = 1  # AIJ: entries, not vertex blocks
        column_vertices = sizes[1][1] // columns_k
        pairs = np.unique(local_rows // rows_k * column_vertices + block_columns // columns_k)
        pair_rows, pair_columns = np.divmod(pairs, column_vertices)
        owned = ((pair_columns >= column_start // columns_k)
                 & (pair_columns < (column_start + sizes[1][0]) // columns_k))
        nonzeros = tuple(np.bincount(pair_rows[part], minlength=sizes[0][0] // rows_k)
                         .astype(PETSc.IntType) for part in (owned, ~owned))
        nonzeros = nonzeros if comm.getSize() > 1 else nonzeros[0]
        self.matrix = (PETSc.Mat().createBAIJ(sizes, rows_k, nnz=nonzeros, comm=comm) if blocked
                       else PETSc.Mat().createAIJ(sizes, nnz=nonzeros, comm=comm))
        self.matrix.setOption(PETSc.Mat.Option.NEW_NONZERO_ALLOCATION_ERR, True)
        for row in range(len(indptr) - 1):
            entries = slice(row_entries[row], row_entries[row + 1])
            self.matrix.setValues(row_start + row, block_columns[entries], numbers[entries])
        self.matrix.assemble()
        bounds = np.cumsum([0] + [len(array) for array in sources])
        # For each of the matrix's value arrays: the source array it draws on, and for
        # its entries (or the `slots` of them that have a source) their source positions.
        self._gathers = []
        for target in local_value_arrays(self.matrix):
            number = target.astype(np.int64) - 1
            present = number >= 0
            part = np.unique(np.searchsorted(bounds, number[present], side="right") - 1)
            if len(part) > 1:
                raise RuntimeError("a part of the block draws on two parts of its source")
            part = int(part[0]) if len(part) else 0
            slots = None if present.all() else np.flatnonzero(present)
            target[:] = 0.0
            self._gathers.append((target, part, slots, number[present] - bounds[part]))
        self.update()

    def update(self) -> None:
        """The values gathered from the source (as it is now); the matrix's state raised."""
        for target, part, slots, positions in self._gathers:
            if slots is None:
                np.take(self._sources[part], positions, out=target)
            else:
                target[slots] = self._sources[part][positions]
        self.matrix.stateIncrease()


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
        # operations a sub-PC may use (VecPermute in solver/linear/block_lu.py).
        v_group, scalar_group = self.split.groups
        v_rows, scalar_rows = self.split.row_blocks
        w, z_v, z_s, d_v = self._w, self._z_v, self._z_s, self._d_v
        x_v, x_s = x.getSubVector(v_group), x.getSubVector(scalar_group)
        self._solve(self.v_ksp, x_v, z_v, "v*")
        if self.split.sv_block is not None:
            self.split.sv_block.mult(z_v, self._t_s)                # A_sv z_v
            _copy_into(z_v, w, v_group)
        else:
            w.zeroEntries()
            _copy_into(z_v, w, v_group)
            scalar_rows.mult(w, self._t_s)                          # A_sv z_v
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
