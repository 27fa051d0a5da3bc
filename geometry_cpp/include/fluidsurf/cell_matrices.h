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

#include "fluidsurf/geometry.h"

namespace fluidsurf {

/// A UFCx cell kernel: A += the element tensor of one cell (row-major, test index
/// first), from the packed coefficients w, the constants c and the cell's coordinate
/// dofs (3 nodes x 3 coordinates). The last two arguments are unused for cell integrals.
using CellKernel = void (*)(double* A, const double* w, const double* c,
                            const double* coordinate_dofs, const int* entity_local_index,
                            const std::uint8_t* quadrature_permutation);

/// Per-cell rows of packed coefficients / value positions: row-major, any width.
using RowMatrixXd = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowMatrixXi = Eigen::Matrix<std::int32_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

/// Adds every cell's element matrix into the values of a CSR matrix:
///     values[positions(c, k)] += A_c[k],   k = 0 .. positions.cols() - 1,
/// where A_c (row-major, positions.cols() entries) = kernel(coefficients.row(c),
/// constants, coordinates of cell c's nodes).
///
/// @param[in] kernel  the cell kernel.
/// @param[in] x  node coordinates, shape (n_nodes, 3), row-major.
/// @param[in] cell_nodes  the nodes of each cell, shape (n_cells, 3), int32.
/// @param[in] coefficients  packed coefficients, shape (n_cells, n_w) (n_w may be 0).
/// @param[in] constants  packed constants, shape (n_constants,).
/// @param[in] positions  value-array position of each element-matrix entry, shape
///     (n_cells, rows x cols of the element matrix), int32.
/// @param[in,out] values  the CSR value array, added into (the caller zeroes it).
/// @throws std::invalid_argument if the row counts differ, a node index is outside
///     [0, n_nodes) or a position outside [0, values.size()) (checked before any
///     kernel call, so values is unchanged then).
void add_cell_matrices(CellKernel kernel, const Eigen::Ref<const RowMatrixX3d>& x,
                       const Eigen::Ref<const RowMatrixX3i>& cell_nodes,
                       const Eigen::Ref<const RowMatrixXd>& coefficients,
                       const Eigen::Ref<const VectorXd>& constants,
                       const Eigen::Ref<const RowMatrixXi>& positions,
                       Eigen::Ref<VectorXd> values);

}  // namespace fluidsurf
