// add_cell_matrices: the UFCx-kernel scatter into a CSR value array.
#include "fluidsurf/cell_matrices.h"
#include "fluidsurf/geometry.h"

#include "test_meshes.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <stdexcept>

namespace {

using fluidsurf::CellBlock;
using fluidsurf::NodalCoefficient;
using fluidsurf::RowMatrixXi;

/// A UFCx-style kernel: the P1 mass matrix of a flat triangle, |T|/12 (1 + delta_ij),
/// scaled by the first constant (so that the constants reach the kernel).
void p1_mass_kernel(double* A, const double*, const double* c, const double* xyz, const int*,
                    const std::uint8_t*) {
  const Eigen::Vector3d x0(xyz[0], xyz[1], xyz[2]), x1(xyz[3], xyz[4], xyz[5]),
      x2(xyz[6], xyz[7], xyz[8]);
  const double area = 0.5 * (x1 - x0).cross(x2 - x0).norm();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) A[3 * i + j] += c[0] * area / 12.0 * (i == j ? 2.0 : 1.0);
}

/// The mass matrix weighted by a P1 coefficient f (the kernel's w: f at the 3 nodes):
/// int f phi_i phi_j = sum_k f_k int phi_i phi_j phi_k, with
/// int phi_i phi_j phi_k = 2 |T| a! b! c! / 5! for the exponents a, b, c of the three
/// distinct barycentric coordinates (1/10, 1/30 or 1/60 of |T|).
void weighted_mass_kernel(double* A, const double* w, const double*, const double* xyz, const int*,
                          const std::uint8_t*) {
  const Eigen::Vector3d x0(xyz[0], xyz[1], xyz[2]), x1(xyz[3], xyz[4], xyz[5]),
      x2(xyz[6], xyz[7], xyz[8]);
  const double area = 0.5 * (x1 - x0).cross(x2 - x0).norm();
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) {
        const bool all = i == j && j == k, two = !all && (i == j || j == k || i == k);
        A[3 * i + j] += w[k] * area * (all ? 1.0 / 10 : two ? 1.0 / 30 : 1.0 / 60);
      }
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
CellBlock mass_block(const Eigen::VectorXd& constants, const RowMatrixXi& positions) {
  return CellBlock{&p1_mass_kernel,
                   {},
                   {constants.data(), constants.size()},
                   {positions.data(), positions.rows(), positions.cols()}};
}

TEST(CellMatrices, P1MassMatrixRowSumsAreTheLumpedMass) {
  const auto mesh = fluidsurf_test::icosphere(2);
  const int n = static_cast<int>(mesh.x.rows());
  Eigen::VectorXd values = Eigen::VectorXd::Zero(n * n);
  Eigen::VectorXd constants(1);
  constants << 2.0;
  const RowMatrixXi positions = dense_positions(mesh.cells, n);
  fluidsurf::add_cell_matrices({mass_block(constants, positions)}, mesh.x, mesh.cells, mesh.cells,
                               values);
  const Eigen::Map<const Eigen::Matrix<double, -1, -1, Eigen::RowMajor>> M(values.data(), n, n);
  const Eigen::VectorXd lumped = fluidsurf::lumped_mass(mesh.x, mesh.cells);
  EXPECT_LT((M.rowwise().sum() - 2.0 * lumped).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((M - M.transpose()).cwiseAbs().maxCoeff(), 1e-16);
  // The constant function's mass is twice the area.
  EXPECT_NEAR(M.sum(), 2.0 * lumped.sum(), 1e-13);
  // Two blocks into the same entries add up (the function adds, it does not overwrite).
  fluidsurf::add_cell_matrices({mass_block(constants, positions), mass_block(constants, positions)},
                               mesh.x, mesh.cells, mesh.cells, values);
  EXPECT_NEAR(values.sum(), 6.0 * lumped.sum(), 1e-12);
}

TEST(CellMatrices, BadIndicesThrowBeforeAnythingIsAdded) {
  const auto mesh = fluidsurf_test::icosphere(0);
  const int n = static_cast<int>(mesh.x.rows());
  Eigen::VectorXd values = Eigen::VectorXd::Zero(n * n);
  const Eigen::VectorXd constants = Eigen::VectorXd::Ones(1);
  const RowMatrixXi good = dense_positions(mesh.cells, n);
  RowMatrixXi bad = good;
  bad(mesh.cells.rows() - 1, 8) = n * n;  // one past the end, in the last cell
  // The bad block comes second: the first must not have been added either.
  EXPECT_THROW(
      fluidsurf::add_cell_matrices({mass_block(constants, good), mass_block(constants, bad)},
                                   mesh.x, mesh.cells, mesh.cells, values),
      std::invalid_argument);
  EXPECT_EQ(values.cwiseAbs().maxCoeff(), 0.0);
  auto cells = mesh.cells;
  cells(0, 0) = n;
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(constants, good)}, mesh.x, cells,
                                            mesh.cells, values),
               std::invalid_argument);
  const RowMatrixXi short_positions = good.topRows(3);
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(constants, short_positions)}, mesh.x,
                                            mesh.cells, mesh.cells, values),
               std::invalid_argument);
  CellBlock null_kernel = mass_block(constants, good);
  null_kernel.kernel = nullptr;
  EXPECT_THROW(fluidsurf::add_cell_matrices({null_kernel}, mesh.x, mesh.cells, mesh.cells, values),
               std::invalid_argument);
  // A coefficient shorter than its dofs need, a non-positive block size, and cell_dofs
  // of another shape.
  const Eigen::VectorXd short_values = Eigen::VectorXd::Ones(n - 1);
  const CellBlock weighted{&weighted_mass_kernel,
                           {NodalCoefficient{{short_values.data(), n - 1}, 1}},
                           {constants.data(), constants.size()},
                           {good.data(), good.rows(), good.cols()}};
  EXPECT_THROW(fluidsurf::add_cell_matrices({weighted}, mesh.x, mesh.cells, mesh.cells, values),
               std::invalid_argument);
  const CellBlock no_block{&weighted_mass_kernel,
                           {NodalCoefficient{{short_values.data(), n - 1}, 0}},
                           {constants.data(), constants.size()},
                           {good.data(), good.rows(), good.cols()}};
  EXPECT_THROW(fluidsurf::add_cell_matrices({no_block}, mesh.x, mesh.cells, mesh.cells, values),
               std::invalid_argument);
  const fluidsurf::RowMatrixX3i fewer_dofs = mesh.cells.topRows(2);
  EXPECT_THROW(fluidsurf::add_cell_matrices({mass_block(constants, good)}, mesh.x, mesh.cells,
                                            fewer_dofs, values),
               std::invalid_argument);
  EXPECT_EQ(values.cwiseAbs().maxCoeff(), 0.0);
}

TEST(CellMatrices, CoefficientsAreReadAtTheCellsDofs) {
  // A dof numbering unlike the nodes' (reversed), a blocked coefficient (block size 3)
  // whose second component is f(node) = 1 + z: the weighted mass must equal the one
  // assembled with f packed by node, i.e. the gather must use cell_dofs and the block.
  const auto mesh = fluidsurf_test::icosphere(2);
  const int n = static_cast<int>(mesh.x.rows());
  const fluidsurf::RowMatrixX3i cell_dofs = (n - 1) - mesh.cells.array();
  Eigen::VectorXd blocked = Eigen::VectorXd::Zero(3 * n), by_node(n);
  for (int node = 0; node < n; ++node) {
    by_node[node] = 1.0 + mesh.x(node, 2);
    blocked[3 * (n - 1 - node) + 1] = by_node[node];
    blocked[3 * (n - 1 - node)] = blocked[3 * (n - 1 - node) + 2] = 1e3;  // must not be read
  }
  const Eigen::VectorXd none;
  const RowMatrixXi positions = dense_positions(mesh.cells, n);
  Eigen::VectorXd reference = Eigen::VectorXd::Zero(n * n), gathered = reference;
  // The reference reads f by node (cell_dofs = cell_nodes, block size 1).
  fluidsurf::add_cell_matrices({CellBlock{&weighted_mass_kernel,
                                          {NodalCoefficient{{by_node.data(), n}, 1}},
                                          {none.data(), 0},
                                          {positions.data(), positions.rows(), positions.cols()}}},
                               mesh.x, mesh.cells, mesh.cells, reference);
  // The same through the reversed dofs and the blocked array: a kernel of three values
  // per node sees (1e3, f, 1e3); a wrapper passes the middle one on.
  struct Middle {
    static void kernel(double* A, const double* w, const double* c, const double* xyz, const int* e,
                       const std::uint8_t* q) {
      const double f[3] = {w[1], w[4], w[7]};
      weighted_mass_kernel(A, f, c, xyz, e, q);
    }
  };
  fluidsurf::add_cell_matrices({CellBlock{&Middle::kernel,
                                          {NodalCoefficient{{blocked.data(), 3 * n}, 3}},
                                          {none.data(), 0},
                                          {positions.data(), positions.rows(), positions.cols()}}},
                               mesh.x, mesh.cells, cell_dofs, gathered);
  EXPECT_LT((gathered - reference).cwiseAbs().maxCoeff(), 1e-15 * reference.cwiseAbs().maxCoeff());
  // The kernel itself: the entries sum to int f dA (sum_j phi_j = 1), which for P1 f is
  // the lumped masses' sum of m_node f_node.
  const Eigen::VectorXd lumped = fluidsurf::lumped_mass(mesh.x, mesh.cells);
  EXPECT_NEAR(reference.sum(), lumped.dot(by_node), 1e-12);
}

}  // namespace
