"""The cell loop of the fast FE assembly (the C++ module ``_geometry.assembly``).

fluidsurf.solver.assembly.cell_assembly finds, once, the position of every element-matrix
entry in the value array of the matrix (or vector) it assembles into; each step is then
one call of :func:`add_cell_matrices`, which runs FFCx's cell kernels through their C
ABI (``geometry_cpp/include/fluidsurf/cell_matrices.h``) and adds their entries at those
positions. The kernels are called with FFCx 0.5's ``tabulate_tensor_float64`` signature:
the caller checks the FFCx version before it hands their addresses here.

Arrays follow :mod:`fluidsurf.geometry`'s conventions (``x`` float64 ``(n, 3)``, cells
int32 ``(n_cells, 3)``); the arrays written or read in place are not coerced.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from fluidsurf import _geometry
from fluidsurf.geometry import _cells, _coords

_assembly = _geometry.assembly

__all__ = ["add_cell_matrices"]


def add_cell_matrices(kernels: list[int], coefficients: list, constants: list,
                      positions: list[np.ndarray], x: npt.ArrayLike, cell_nodes: npt.ArrayLike,
                      cell_dofs: npt.ArrayLike, values: np.ndarray) -> None:
    """``values[positions[b][c, k]] += A_bc[k]`` for every block ``b`` and cell ``c``: an
    assembly into the value array of a CSR matrix whose pattern is fixed, or of a vector
    (a linear form's cell vector is an element tensor of one row) (C++
    ``add_cell_matrices``; one loop over the cells, all blocks per cell).

    ``kernels[b]`` is the address of a UFCx cell kernel (FFCx's
    ``tabulate_tensor_float64``) that adds block ``b``'s row-major element tensor of one
    cell from its coefficients, ``constants[b]`` and the coordinates of the cell's nodes
    ``x[cell_nodes[c]]``. ``coefficients[b]`` lists the block's P1 coefficients in the
    kernel's order as ``(values, block_size)``: for cell ``c`` the kernel gets, node by
    node, ``values[block_size * cell_dofs[c, k] + j]`` (dolfinx's packed layout).
    ``positions[b]`` (int32, ``(n_cells, entries)``), the coefficient value arrays
    (float64, read in place: views of the functions' arrays) and ``values`` (float64,
    written in place) are not coerced. Indices outside ``x``, ``values`` or a
    coefficient raise ``ValueError`` before anything is added.
    """
    _assembly.add_cell_matrices(
        [int(k) for k in kernels], [[(w, int(bs)) for w, bs in block] for block in coefficients],
        [np.ascontiguousarray(c, dtype=np.float64).ravel() for c in constants],
        list(positions), _coords(x), _cells(cell_nodes), _cells(cell_dofs), values)
