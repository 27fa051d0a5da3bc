"""The fast path of the matrix assembly: the cell matrices of every block form added
straight into the vertex-interleaved matrix that MUMPS factorises.

dolfinx's block assembly (`assemble_matrix_block`) runs one cell loop per block form
and inserts through PETSc's local-to-global maps into a field-blocked matrix, which
VertexInterleaving then copies into vertex order. Here the position of every
element-matrix entry is found once; each step is then one C++ loop over the cells
(fluidsurf.assembly.add_cell_matrices) that gathers each form's coefficients for a cell
from the P1 functions' value arrays, calls every form's kernel and writes its entries
at their positions, with no index search (and no per-form table of packed
coefficients, which dolfinx packs anew every step).

- Serial: the positions are in the interleaved CSR matrix's own value array, so there
  is nothing to copy, and the values are dolfinx's to the last bit (the matrix's cost
  before and after: bench/step_cost.py, docs/performance.md).
- Parallel: the rows of ghost vertices belong to other ranks, so the entries are
  summed into a value array of the rank's distinct (row, column) pairs and handed to
  PETSc's COO assembly (MatSetValuesCOO: the exchange of ghost rows planned once by
  MatSetPreallocationCOO; solver/linear/petsc_capi.py, as petsc4py 3.18 does not wrap them).

- fieldsplit's blocks (solver/linear/block_sweep.py: each group's row block and v*'s
  diagonal block), which PCFIELDSPLIT extracted from the matrix every step (the largest
  fixed cost of the parallel step, docs/performance.md): serially the row blocks share
  the CSR arrays' memory; in parallel they are COO-assembled in place of the whole
  matrix (their values are consecutive slices of the value array), and the system
  matrix is the row blocks stacked. v*'s diagonal block and the scalar rows' v* columns
  (the sweep's first residual), in 3 x 3 vertex blocks (BAIJ), are gathered from the row
  blocks' arrays (VertexBlockCopy).

The right-hand side's linear forms go through the same C++ loop (a cell vector is an
element tensor with one row), into a value array of the rank's distinct rows: owned
rows are copied into the interleaved vector, ghost rows added to their owners' by
VecSetValues. That replaces dolfinx's assembly of each block vector, its ghost
exchange and the copy into vertex order.

The loop calls FFCx 0.5's kernels through their C signature. Forms it cannot take, and
any other FFCx release (`check_ffcx_version`), raise FastAssemblyUnsupported before
anything is built; the Simulation then warns and assembles with dolfinx's block assembly.
"""

from __future__ import annotations

import re

import ffcx
import numpy as np
from dolfinx import cpp, fem
from petsc4py import PETSc

from fluidsurf.assembly import add_cell_matrices
from fluidsurf.solver.linear.block_sweep import SplitRows, VertexBlockCopy, stacked_rows
from fluidsurf.solver.linear.petsc_capi import coo_matrix, ffi, set_coo_values


class FastAssemblyUnsupported(ValueError):
    """The forms need something the fast assembly does not do (facet integrals, dof
    transformations, coefficients other than P1 on the fields' dofmap), or the FFCx
    installed is not the release whose kernels it calls: dolfinx's block assembly, which
    does everything, serves instead."""


#: The FFCx release (major, minor) whose cell kernels the C++ loop calls: their
#: signature, tabulate_tensor_float64(A, w, c, coordinate_dofs, entity_local_index,
#: quadrature_permutation) of ufcx.h (CellKernel, geometry_cpp/include/fluidsurf/
#: cell_matrices.h), and the packed layout of their coefficients. Another release may
#: change either, and a kernel called with the wrong arguments fails silently or crashes.
FFCX_VERSION = (0, 5)


def check_ffcx_version(version: str | None = None) -> None:
    """Refuse, with FastAssemblyUnsupported, an FFCx (version: default the installed
    ffcx.__version__) whose major.minor is not FFCX_VERSION."""
    version = str(ffcx.__version__ if version is None else version)
    found = re.match(r"(\d+)\.(\d+)", version)
    if found is None or (int(found.group(1)), int(found.group(2))) != FFCX_VERSION:
        supported = ".".join(map(str, FFCX_VERSION))
        raise FastAssemblyUnsupported(
            f"FFCx {version}: the fast assembly calls FFCx {supported}'s cell kernels "
            "(their signature and coefficient layout), which other releases may change")


def _cell_kernel(form: fem.FormMetaClass) -> int:
    """The address of the one cell kernel of a form; refuses anything else."""
    ufcx = form.ufcx_form
    # ufcx_integral_type: cell 0, exterior facet 1, interior facet 2.
    counts = [ufcx.num_integrals(kind) for kind in range(3)]
    if counts != [1, 0, 0] or ufcx.integral_ids(0)[0] != -1:
        raise FastAssemblyUnsupported("the fast assembly takes forms with one cell integral "
                                      "over the whole mesh and no facet integrals")
    integral = ufcx.integrals(0)[0]
    if integral.needs_facet_permutations:
        raise FastAssemblyUnsupported("the fast assembly does not apply facet permutations")
    return int(ffi.cast("uintptr_t", integral.tabulate_tensor_float64))


def _nodal_coefficients(form: fem.FormMetaClass, cell_dofs: np.ndarray) -> list:
    """A form's coefficients as (value array, block size), in its kernel's order, for
    the C++ loop to gather per cell; refuses any that is not P1 on the fields' dofmap,
    and checks the layout against dolfinx's own packing once."""
    num_cells = len(cell_dofs)
    sources = []
    for function in form.coefficients:
        space = function.function_space
        dofs = space.dofmap.list().array
        if (space.element.needs_dof_transformations or space.dofmap.dof_layout.num_dofs != 3
                or not np.array_equal(dofs.reshape(-1, 3)[:num_cells], cell_dofs)):
            raise FastAssemblyUnsupported("the fast assembly takes P1 coefficients on the "
                                          f"fields' dofmap; {function.name} is not one")
        sources.append((function.x.array, space.dofmap.index_map_bs))
    if not sources:
        return sources
    packed = cpp.fem.pack_coefficients(form)[(fem.IntegralType.cell, -1)][:num_cells]
    gathered = np.hstack([values.reshape(-1, bs)[cell_dofs].reshape(num_cells, -1)
                          for values, bs in sources])
    if not np.array_equal(gathered, packed):
        raise ValueError("a form's coefficients are not laid out as dolfinx packs them")
    return sources


class InterleavedCellAssembler:
    """Assembles a block matrix of forms into the interleaved matrix (`matrix`: in
    serial the interleaving's own, in parallel a COO-assembled one of the same layout,
    or with `split` the stack of the COO-assembled row blocks).

    forms[i][j] (or None) couples field j's trial space to field i's test space;
    vector_forms[i] (or None) is field i's right-hand side (assemble_vector);
    `spaces` are the fields' spaces, in the block order that `interleaving` was built
    with (which numbers each vertex's unknowns: VertexInterleaving.global_index).
    split: also keep the blocks of fieldsplit's sweep current (`split_rows`, for the
    interleaving's two groups of rows: solver/linear/block_sweep.py): serially the row blocks
    are views of the matrix's arrays; in parallel only they are assembled (COO), and
    `matrix` is their stack; v*'s block and the scalar rows' v* columns are gathered
    from the row blocks (VertexBlockCopy).
    """

    def __init__(self, forms: list[list[fem.FormMetaClass | None]],
                 spaces: list[fem.FunctionSpace], interleaving,
                 vector_forms: list[fem.FormMetaClass | None] | None = None,
                 split: bool = False):
        check_ffcx_version()
        mesh = spaces[0].mesh
        for space in spaces:
            if space.element.needs_dof_transformations:
                raise FastAssemblyUnsupported("the fast assembly takes elements without dof "
                                              "transformations")
        self._x = mesh.geometry.x
        num_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        self._cell_nodes = np.ascontiguousarray(
            mesh.geometry.dofmap.array.reshape(-1, 3)[:num_cells], dtype=np.int32)
        block_sizes = [space.dofmap.index_map_bs for space in spaces]
        if block_sizes != interleaving.block_sizes:
            raise ValueError("the spaces do not match the interleaving's fields")
        distributed = mesh.comm.size > 1
        # Global interleaved index of each cell's element dofs, node-major then component
        # (the order of a blocked element's tensor), per field.
        vertices = []
        for space in spaces:
            dofs = space.dofmap.list.array.reshape(num_cells, -1)
            if distributed:
                dofs = space.dofmap.index_map.local_to_global(dofs.ravel()).reshape(dofs.shape)
            vertices.append(dofs.astype(np.int64))
        if any(not np.array_equal(v, vertices[0]) for v in vertices):
            raise ValueError("the fields' spaces number the vertices differently")
        element_rows = [(interleaving.global_index(v, f)[:, :, None] + np.arange(bs))
                        .reshape(num_cells, -1)
                        for f, (v, bs) in enumerate(zip(vertices, block_sizes))]
        blocks = [(i, j, form) for i, row in enumerate(forms) for j, form in enumerate(row)
                  if form is not None]
        self._forms = [form for _, _, form in blocks]
        self._kernels = [_cell_kernel(form) for form in self._forms]
        self._cell_dofs = np.ascontiguousarray(
            spaces[0].dofmap.list.array.reshape(num_cells, -1), dtype=np.int32)
        self._coefficients = [_nodal_coefficients(form, self._cell_dofs) for form in self._forms]
        self._vector = _VectorBlocks(vector_forms or [], element_rows, self._cell_dofs,
                                     interleaving.matrix.getOwnershipRange())
        # Every block's element-matrix entries as row * size + column (global), per cell.
        size = interleaving.matrix.getSize()[0]
        keys = [(element_rows[i][:, :, None] * size + element_rows[j][:, None, :])
                .reshape(num_cells, -1) for i, j, _ in blocks]
        self.split_rows = None
        self._coo = distributed
        if distributed:
            # Each entry's position is its (row, column) pair's among this rank's distinct
            # pairs: the cell loop sums what the rank's own cells share, so PETSc's COO
            # assembly gets each pair once: fewer entries to hand over, each cheaper
            # than a repeated one (docs/performance.md, "Figures behind the code's
            # choices").
            pairs, self._positions = _distinct_positions(keys)
            self.values = np.zeros(len(pairs))
            if split:
                self._split_coo(interleaving, pairs // size, pairs % size)
            else:
                self.matrix = coo_matrix(mesh.comm, interleaving.matrix.getSizes(),
                                         pairs // size, pairs % size)
            return
        if interleaving.values is None:
            raise ValueError("the serial fast assembly needs the interleaved CSR arrays")
        self.matrix = interleaving.matrix
        self.values = interleaving.values
        indptr, indices, _ = self.matrix.getValuesCSR()
        entry_rows = np.repeat(np.arange(size, dtype=np.int64), np.diff(indptr))
        # CSR columns are sorted within each row, so row * size + column is sorted.
        pattern = entry_rows * size + indices
        self._positions = []
        for (i, j, _), wanted in zip(blocks, keys):
            positions = np.searchsorted(pattern, wanted)
            found = positions < len(pattern)
            found[found] = pattern[positions[found]] == wanted[found]
            if not found.all():
                raise ValueError(f"block ({i}, {j}) has entries outside the matrix's "
                                 "nonzero pattern")
            self._positions.append(positions.astype(np.int32))
        if split:
            self._split_views(interleaving, indptr, indices)

    def _split_views(self, interleaving, indptr, indices) -> None:
        """Serial split_rows: each group's rows are one range of the CSR matrix's rows,
        so its row block is a matrix on slices of the CSR arrays (the values shared:
        nothing to copy); the vertex-block copies gather from them."""
        size = len(indptr) - 1
        row_group, _ = interleaving.group_positions(np.arange(size))
        row_blocks = []
        for group in (0, 1):
            first, last = np.flatnonzero(row_group == group)[[0, -1]]
            if not np.all(row_group[first:last + 1] == group):
                raise ValueError(f"group {group}'s rows are not one range of rows")
            begin, end = indptr[first], indptr[last + 1]
            row_blocks.append(PETSc.Mat().createAIJWithArrays(
                (last + 1 - first, size),
                ((indptr[first:last + 2] - begin).astype(PETSc.IntType),
                 indices[begin:end], self.values[begin:end]), comm=PETSc.COMM_SELF))
        for block in row_blocks:
            block.assemble()
        self._copies = _vertex_block_copies(row_blocks, interleaving)
        self.split_rows = SplitRows(interleaving.group_rows(), tuple(row_blocks),
                                    self._copies[0].matrix, matrix=self.matrix,
                                    sv_block=self._copies[1].matrix)

    def _split_coo(self, interleaving, rows: np.ndarray, columns: np.ndarray) -> None:
        """Parallel split_rows: the rank's distinct pairs (rows, columns) regrouped by
        the group of their row, so that each row block's COO values are one slice of
        `values`; the vertex-block copies gather from them; `matrix` is the row
        blocks' stack (nothing assembles the whole matrix)."""
        comm = interleaving.matrix.getComm()
        row_group, row_index = interleaving.group_positions(rows)
        order = np.argsort(row_group, kind="stable")  # within a group still sorted
        place = np.empty_like(order)
        place[order] = np.arange(len(order))
        self._positions = [place[p].astype(np.int32) for p in self._positions]
        rows, columns, row_group, row_index = (a[order] for a in (rows, columns, row_group,
                                                                  row_index))
        bounds = np.searchsorted(row_group, [0, 1, 2])
        self._row_slices = [slice(bounds[g], bounds[g + 1]) for g in (0, 1)]
        columns_of_system = interleaving.matrix.getSizes()[1]
        row_blocks = tuple(coo_matrix(comm, (interleaving.group_sizes(g), columns_of_system),
                                      row_index[part], columns[part])
                           for g, part in enumerate(self._row_slices))
        for rows_of_group, part in zip(row_blocks, self._row_slices):
            set_coo_values(rows_of_group, self.values[part])  # assembled, for the copies
        self._copies = _vertex_block_copies(row_blocks, interleaving)
        self.split_rows = SplitRows(interleaving.group_rows(), row_blocks,
                                    self._copies[0].matrix, sv_block=self._copies[1].matrix)
        self.matrix = stacked_rows(self.split_rows)

    def assemble(self) -> None:
        """Every form's cell matrices into the matrix, which is marked changed (its
        state raised: the PC refactorises)."""
        self.values[:] = 0.0
        add_cell_matrices(
            self._kernels, self._coefficients,
            [cpp.fem.pack_constants(form) for form in self._forms],
            self._positions, self._x, self._cell_nodes, self._cell_dofs, self.values)
        split = self.split_rows
        if self._coo and split is not None:
            for rows, part in zip(split.row_blocks, self._row_slices):
                set_coo_values(rows, self.values[part])
        elif self._coo:
            set_coo_values(self.matrix, self.values)
        else:
            self.matrix.assemble()
            if split is not None:  # views of the values: only their state is raised
                for block in split.row_blocks:
                    block.stateIncrease()
        if split is not None:
            for copy in self._copies:
                copy.update()

    def assemble_vector(self, rhs: PETSc.Vec) -> None:
        """Every right-hand-side form's cell vectors into rhs (interleaved layout)."""
        blocks = self._vector
        blocks.values[:] = 0.0
        add_cell_matrices(
            blocks.kernels, blocks.coefficients,
            [cpp.fem.pack_constants(form) for form in blocks.forms],
            blocks.positions, self._x, self._cell_nodes, self._cell_dofs, blocks.values)
        blocks.owned_values[blocks.owned_rows] = blocks.values[blocks.owned]
        rhs.array[:] = blocks.owned_values
        if rhs.getComm().getSize() > 1:
            rhs.setValues(blocks.ghost_rows, blocks.values[blocks.ghost],
                          addv=PETSc.InsertMode.ADD_VALUES)
            rhs.assemblyBegin()
            rhs.assemblyEnd()


def _vertex_block_copies(row_blocks, interleaving) -> tuple[VertexBlockCopy, VertexBlockCopy]:
    """v*'s diagonal block and the scalar rows' v* columns, gathered from the groups'
    row blocks in vertex blocks (solver/linear/block_sweep.py)."""
    v_per_vertex, scalars_per_vertex = interleaving.group_width(0), interleaving.group_width(1)
    v_sizes, scalar_sizes = interleaving.group_sizes(0), interleaving.group_sizes(1)
    return (VertexBlockCopy(row_blocks[0], (v_sizes, v_sizes), (v_per_vertex, v_per_vertex),
                            interleaving.group_positions),
            VertexBlockCopy(row_blocks[1], (scalar_sizes, v_sizes),
                            (scalars_per_vertex, v_per_vertex), interleaving.group_positions))


def _distinct_positions(keys: list[np.ndarray]) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct values of all key arrays (sorted) and, for each array, the position
    of each of its entries among them (int32, the array's shape)."""
    distinct, inverse = np.unique(np.concatenate([k.ravel() for k in keys] or [[]])
                                  .astype(np.int64), return_inverse=True)
    positions, offset = [], 0
    for k in keys:
        positions.append(inverse[offset:offset + k.size].astype(np.int32).reshape(k.shape))
        offset += k.size
    return distinct, positions


class _VectorBlocks:
    """The right-hand side's forms for the cell loop: kernels, coefficients, and each
    cell-vector entry's position in `values`, an array over the rank's distinct rows
    (global interleaved indices, sorted). The owned ones are the slice `owned` of it
    (their local indices `owned_rows`, copied through `owned_values`, the rank's whole
    vector); the others, `ghost`, are other ranks' rows (`ghost_rows`)."""

    def __init__(self, forms, element_rows, cell_dofs, ownership):
        fields = [(f, form) for f, form in enumerate(forms) if form is not None]
        self.forms = [form for _, form in fields]
        self.kernels = [_cell_kernel(form) for form in self.forms]
        self.coefficients = [_nodal_coefficients(form, cell_dofs) for form in self.forms]
        rows, self.positions = _distinct_positions([element_rows[f] for f, _ in fields])
        self.values = np.zeros(len(rows))
        start, end = ownership
        first, last = np.searchsorted(rows, [start, end])
        self.owned = slice(first, last)
        self.ghost = np.r_[0:first, last:len(rows)]
        self.owned_rows = rows[self.owned] - start
        self.ghost_rows = rows[self.ghost].astype(PETSc.IntType)
        self.owned_values = np.zeros(end - start)  # rows no local cell touches stay 0
