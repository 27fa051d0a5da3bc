// add_cell_matrices: the UFCx-kernel scatter into a CSR value array.
#include "fluidsurf/cell_matrices.h"
#include "fluidsurf/geometry.h"

#include "test_meshes.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <stdexcept>

namespace {

using fluidsurf::CellBlock;
using fluidsurf::RowMatrixXd;
using fluidsurf::RowMatrixXi;

/// A UFCx-style kernel: the P1 mass matrix of a flat triangle, |T|/12 (1 + delta_ij),
/// scaled by the first constant (so that the constants reach the kernel).
void p1_mass_kernel(double* A, const double*, const double* c, const double* xyz,
                    const int*, const std::uint8_t*) {
  const Eigen::Vector3d x0(xyz[0], xyz[1], xyz[2]), x1(xyz[3], xyz[4], xyz[5]),
      x2(xyz[6], xyz[7], xyz[8]);
  const double area = 0.5 * (x1 - x0).cross(x2 - x0).norm();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) A[3 * i + j] += c[0] * area / 12.0 * (i == j ? 2.0 : 1.0);
}

/// Positions of a dense n x n matrix stored row-major (every entry a "nonzero").
RowMatrixXi dense_positions(const fluidsurf::RowMatrixX3i& cells, int n) {
  RowMatrixXi positions(cells.rows(), 9);
  for (Eigen::Index c = 0; c < cells.rows(); ++c)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) positions(c, 3 * i + j) = n * cells(c, i) + cells(c, j);
  return positions;
}

/// One block of the mass kernel, viewing the given arrays.
CellBlock mass_block(const RowMatrixXd& coefficients, const Eigen::VectorXd& constants,
                     const RowMatrixXi& positions) {
  return CellBlock{&p1_mass_kernel, {coefficients.data(), coefficients.rows(), coefficients.cols()},
                   {constants.data(), constants.size()},
                   {positions.data(), positions.rows(), positions.cols()}};
}

TEST(CellMatrices, P1MassMatrixRowSumsAreTheLumpedMass) {
  const auto mesh = fluidsurf_test::icosphere(2);
  const int n = static_cast<int>(mesh.x.rows());
  Eigen::VectorXd values = Eigen::VectorXd::Zero(n * n);
  const RowMatrixXd no_coefficients(mesh.cells.rows(), 0);
  Eigen::VectorXd constants(1);
  constants << 2.0;
  const RowMatrixXi positions = dense_positions(mesh.cells, n);
  fluidsurf::add_cell_matrices({mass_block(no_coefficients, constants, positions)}, mesh.x,
                               mesh.cells, values);
  const Eigen::Map<const Eigen::Matrix<double, -1, -1, Eigen::RowMajor>> M(values.data(), n, n);
  const Eigen::VectorXd lumped = fluidsurf::lumped_mass(mesh.x, mesh.cells);
  EXPECT_LT((M.rowwise().sum() - 2.0 * lumped).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-16);
  // The constant function's mass is twice the area.
  EXPECT_NEAR(M.sum(), 2.0 * lumped.sum(), 1e-13);
  // Two blocks into the same entries add up (the function adds, it does not overwrite).
  fluidsurf::add_cell_matrices({mass_block(no_coefficients, constants, positions),
                                mass_block(no_coefficients, constants, positions)},
                               mesh.x, mesh.cells, values);
  EXPECT_NEAR(values.sum(), 6.0 * lumped.sum(), 1e-12);
}

TEST(CellMatrices, BadIndicesThrowBeforeAnythingIsAdded) {
  const auto mesh = fluidsurf_test::icosphere(0);
  const int n = static_cast<int>(mesh.x.rows());
  Eigen::VectorXd values = Eigen::VectorXd::Zero(n * n);
  const RowMatrixXd none(mesh.cells.rows(), 0);
  const Eigen::VectorXd constants = Eigen::VectorXd::Ones(1);
  const RowMatrixXi good = dense_positions(mesh.cells, n);
  RowMatrixXi bad = good;
  bad(mesh.cells.rows() - 1, 8) = n * n;  // one past the end, in the last cell
  // The bad block comes second: the first must not have been added either.
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(none, constants, good),
                                             mass_block(none, constants, bad)},
                                            mesh.x, mesh.cells, values),
               std::invalid_argument);
  EXPECT_EQ(values.cwiseAbs().maxCoeff(), 0.0);
  auto cells = mesh.cells;
  cells(0, 0) = n;
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(none, constants, good)}, mesh.x, cells,
                                            values),
               std::invalid_argument);
  const RowMatrixXi short_positions = good.topRows(3);
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(none, constants, short_positions)},
                                            mesh.x, mesh.cells, values),
               std::invalid_argument);
  CellBlock null_kernel = mass_block(none, constants, good);
  null_kernel.kernel = nullptr;
  EXPECT_THROW(fluidsurf::add_cell_matrices({null_kernel}, mesh.x, mesh.cells, values),
               std::invalid_argument);
  EXPECT_EQ(values.cwiseAbs().maxCoeff(), 0.0);
}

}  // namespace
