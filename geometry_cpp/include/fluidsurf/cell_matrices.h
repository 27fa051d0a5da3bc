// fluidsurf cell-matrix scatter: the inner loop of a finite element matrix assembly,
// with the element kernel passed as a C function pointer and the global matrix as the
// value array of a CSR matrix whose nonzero pattern the caller fixed beforehand.
//
// The kernel has the UFCx cell-integral ABI (tabulate_tensor_float64 of FFCx 0.5), so
// kernels that FFCx generates from UFL forms plug in unchanged; nothing here depends on
// dolfinx. The caller precomputes, once per nonzero pattern, the position in the value
// array of every entry of every cell's element matrix; each assembly is then a kernel
// call and a scatter-add per cell, with no index search and no hash lookup.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <vector>

#include "fluidsurf/geometry.h"

namespace fluidsurf {

/// A UFCx cell kernel: A += the element tensor of one cell (row-major, test index
/// first), from the packed coefficients w, the constants c and the cell's coordinate
/// dofs (3 nodes x 3 coordinates). The last two arguments are unused for cell integrals.
using CellKernel = void (*)(double* A, const double* w, const double* c,
                            const double* coordinate_dofs, const int* entity_local_index,
                            const std::uint8_t* quadrature_permutation);

/// Per-cell rows of value positions: row-major, any width.
using RowMatrixXi = Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// A kernel coefficient that is a P1 (or blocked P1) function: its value array, with
/// block_size values per dof. For cell c the kernel reads, node k by node k,
/// values[block_size * cell_dofs(c, k) + j], j = 0 .. block_size - 1 (dolfinx's packed
/// layout for such a function, which add_cell_matrices builds per cell instead of the
/// caller packing a table of every cell's values for every form).
struct NodalCoefficient {
  Eigen::Map<const VectorXd> values;
  int block_size;
};

/// One bilinear form's part of an assembly: its kernel, its coefficients in the
/// kernel's order (possibly none), its packed constants, and the value-array position
/// of every entry of every cell's element matrix (one row per cell, rows x cols of the
/// element matrix, row-major).
struct CellBlock {
  CellKernel kernel;
  std::vector<NodalCoefficient> coefficients;
  Eigen::Map<const VectorXd> constants;
  Eigen::Map<const RowMatrixXi> positions;
};

/// Adds every cell's element tensors, of every block, into the values of a CSR matrix
/// (or of a vector: a linear form's cell vector is an element tensor of one row):
///     values[b.positions(c, k)] += A_bc[k],   k = 0 .. b.positions.cols() - 1,
/// where A_bc = b.kernel(w_bc, b.constants, coordinates of cell c's nodes) and w_bc
/// the block's coefficients at cell c's dofs. One loop over the cells calls all blocks'
/// kernels for a cell in turn, so the coordinates are gathered once and the writes of
/// one cell stay in the same rows (cheaper than a loop per block: docs/performance.md);
/// gathering the coefficients there too, from values the cell's blocks share, saves
/// dolfinx's packing of a table per form.
///
/// @param[in] blocks  the forms' kernels, coefficients, constants and positions.
/// @param[in] x  node coordinates, shape (n_nodes, 3), row-major.
/// @param[in] cell_nodes  the geometry nodes of each cell, shape (n_cells, 3), int32.
/// @param[in] cell_dofs  the P1 dofs of each cell, shape (n_cells, 3), int32 (the
///     coefficients' dofmap, which may number the nodes unlike cell_nodes).
/// @param[in,out] values  the CSR value array, added into (the caller zeroes it).
/// @throws std::invalid_argument if a block's kernel is null, its row count differs
///     from cell_nodes', cell_dofs' shape differs from cell_nodes', a node index is
///     outside [0, n_nodes), a position outside [0, values.size()), a block size is not
///     positive or a coefficient has fewer than block_size * (largest dof + 1) values
///     (checked before any kernel call, so values is unchanged then).
void add_cell_matrices(const std::vector<CellBlock>& blocks,
                       const Eigen::Ref<const RowMatrixX3d>& x,
                       const Eigen::Ref<const RowMatrixX3i>& cell_nodes,
                       const Eigen::Ref<const RowMatrixX3i>& cell_dofs,
                       Eigen::Ref<VectorXd> values);

}  // namespace fluidsurf
