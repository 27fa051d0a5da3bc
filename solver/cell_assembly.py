"""The serial fast path of the matrix assembly: the cell matrices of every block form
added straight into the vertex-interleaved CSR matrix that MUMPS factorises.

dolfinx's block assembly (`assemble_matrix_block`) runs one cell loop per block form
and inserts through PETSc's local-to-global maps into a field-blocked matrix, which
VertexInterleaving then copies into vertex order. Here the position of every
element-matrix entry in the interleaved matrix's value array is found once; each step
is then FFCx's packed coefficients per form and one C++ loop over the cells
(fluidsurf.geometry.add_cell_matrices) that calls every form's kernel for a cell and
scatter-adds, with no index search and no copy. At the paper's resolution (41,436
unknowns, 11 block forms) that took the matrix from 124-129 ms a step to 37-55 ms
(bench/step_cost.py, README), with the same values to the last bit.

Serial only: on a distributed mesh the rows of ghost vertices belong to other ranks,
and dolfinx's assembly (which communicates them) is used instead.
"""

from __future__ import annotations

import cffi
import numpy as np
from dolfinx import cpp, fem

from fluidsurf import geometry as geometry_kernels

_ffi = cffi.FFI()


def _cell_kernel(form: fem.FormMetaClass) -> int:
    """The address of the one cell kernel of a form; refuses anything else."""
    ufcx = form.ufcx_form
    # ufcx_integral_type: cell 0, exterior facet 1, interior facet 2.
    counts = [ufcx.num_integrals(kind) for kind in range(3)]
    if counts != [1, 0, 0] or ufcx.integral_ids(0)[0] != -1:
        raise ValueError("the fast assembly takes forms with one cell integral over the whole "
                         "mesh and no facet integrals")
    integral = ufcx.integrals(0)[0]
    if integral.needs_facet_permutations:
        raise ValueError("the fast assembly does not apply facet permutations")
    return int(_ffi.cast("uintptr_t", integral.tabulate_tensor_float64))


class InterleavedCellAssembler:
    """Assembles a block matrix of forms into the interleaved matrix's value array.

    forms[i][j] (or None) couples field j's trial space to field i's test space;
    `spaces` are the fields' spaces, in the block order that `interleaving` was built
    with (each vertex's unknowns at width * dof + slot + component).
    """

    def __init__(self, forms: list[list[fem.FormMetaClass | None]],
                 spaces: list[fem.FunctionSpace], interleaving):
        if interleaving.values is None:
            raise ValueError("the fast assembly needs the serial interleaved matrix")
        mesh = spaces[0].mesh
        for space in spaces:
            if space.element.needs_dof_transformations:
                raise ValueError("the fast assembly takes elements without dof transformations")
        self.matrix = interleaving.matrix
        self.values = interleaving.values
        self._x = mesh.geometry.x
        num_cells = mesh.topology.index_map(mesh.topology.dim).size_local
        self._cell_nodes = np.ascontiguousarray(
            mesh.geometry.dofmap.array.reshape(-1, 3)[:num_cells], dtype=np.int32)
        block_sizes = [space.dofmap.index_map_bs for space in spaces]
        width, slots = sum(block_sizes), np.cumsum([0, *block_sizes[:-1]])
        # Interleaved index of each cell's element dofs, node-major then component (the
        # order of a blocked element's tensor), per field.
        element_rows = []
        for space, bs, slot in zip(spaces, block_sizes, slots):
            dofs = space.dofmap.list.array.reshape(num_cells, -1).astype(np.int64)
            element_rows.append((width * dofs[:, :, None] + slot + np.arange(bs)).reshape(
                num_cells, -1))
        indptr, indices, _ = self.matrix.getValuesCSR()
        size = self.matrix.getSize()[0]
        # CSR columns are sorted within each row, so row * size + column is sorted.
        keys = np.repeat(np.arange(size, dtype=np.int64), np.diff(indptr)) * size + indices
        self._forms, self._kernels, self._positions = [], [], []
        for i, row in enumerate(forms):
            for j, form in enumerate(row):
                if form is None:
                    continue
                rows, columns = element_rows[i], element_rows[j]
                wanted = (rows[:, :, None] * size + columns[:, None, :]).reshape(num_cells, -1)
                positions = np.searchsorted(keys, wanted)
                found = positions < len(keys)
                found[found] = keys[positions[found]] == wanted[found]
                if not found.all():
                    raise ValueError(f"block ({i}, {j}) has entries outside the matrix's "
                                     "nonzero pattern")
                self._forms.append(form)
                self._kernels.append(_cell_kernel(form))
                self._positions.append(positions.astype(np.int32))

    def assemble(self) -> None:
        """Zero the values, add every form's cell matrices, mark the matrix changed."""
        self.values[:] = 0.0
        geometry_kernels.add_cell_matrices(
            self._kernels,
            [cpp.fem.pack_coefficients(form)[(fem.IntegralType.cell, -1)] for form in self._forms],
            [cpp.fem.pack_constants(form) for form in self._forms],
            self._positions, self._x, self._cell_nodes, self.values)
        self.matrix.assemble()  # raises the matrix's state: the PC refactorises
