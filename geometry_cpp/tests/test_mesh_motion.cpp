// GoogleTest suite of the ALE mesh-motion kernels: the tangential move, the normal update
// of sliding vertices, the tangent frames and the element systems of the slide.
#include "fluidsurf/geometry.h"

#include "test_meshes.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <stdexcept>

using namespace fluidsurf;
using namespace fluidsurf_test;  // Mesh, icosphere (test_meshes.h)

namespace {

/// A tangential field on the unit sphere: rotation about z plus a non-rigid part.
RowMatrixX3d tangential_field(const RowMatrixX3d& x) {
  RowMatrixX3d w(x.rows(), 3);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    const Eigen::Vector3d p = x.row(i).transpose();
    const Eigen::Vector3d n = p.normalized();
    Eigen::Vector3d v =
        Eigen::Vector3d(-p.y(), p.x(), 0.0) * (1.0 + p.z()) + Eigen::Vector3d(0.3, -0.2, 0.5);
    v -= v.dot(n) * n;
    w.row(i) = v.transpose();
  }
  return w;
}

}  // namespace

TEST(MeshMotion, TangentialMoveAddsTauW) {
  const Mesh m = icosphere(1);
  RowMatrixX3d x = m.x;
  const RowMatrixX3d w = tangential_field(m.x);
  move_vertices_tangentially_inplace(x, w, 0.25);
  EXPECT_LT((x - (m.x + 0.25 * w)).cwiseAbs().maxCoeff(), 1e-15);
  RowMatrixX3d short_w(3, 3);
  EXPECT_THROW(move_vertices_tangentially_inplace(x, short_w, 0.1), std::invalid_argument);
}

TEST(MeshMotion, NormalUpdateWithoutSlideIsThePapersUpdate) {
  const Mesh m = icosphere(2);
  const VectorXd mass = lumped_mass(m.x, m.cells);
  VectorXd V(m.x.rows());
  for (Eigen::Index i = 0; i < V.size(); ++i) V[i] = std::sin(2 * m.x(i, 0)) + m.x(i, 2);
  RowMatrixX3d gradient_sum = RowMatrixX3d::Zero(m.x.rows(), 3);
  accumulate_scalar_gradient(m.x, m.cells, V, gradient_sum);
  RowMatrixX3d paper = vertex_normals(m.x, m.cells, NormalWeighting::angle);
  RowMatrixX3d ale = paper;
  update_normals_inplace(paper, gradient_sum, mass, 0.01);
  const RowMatrixX9d B = RowMatrixX9d::Random(m.x.rows(), 9);  // any B: w = 0
  update_normals_ale_inplace(ale, gradient_sum, mass, B, RowMatrixX3d::Zero(m.x.rows(), 3), 0.01);
  EXPECT_LT((ale - paper).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(MeshMotion, NormalOfASlidingVertexFollowsTheSphere) {
  // Unit sphere, V = 0, B = -P: nu_i <- normalise(nu_i + tau w_i), the normal at the slid
  // position x_i + tau w_i to second order in tau.
  const Mesh m = icosphere(2);
  const Eigen::Index n = m.x.rows();
  RowMatrixX3d normals(n, 3);
  RowMatrixX9d B(n, 9);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d nu = m.x.row(i).transpose().normalized();
    normals.row(i) = nu.transpose();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - nu * nu.transpose();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) B(i, 3 * r + c) = -P(r, c);
  }
  const RowMatrixX3d w = tangential_field(m.x);
  const RowMatrixX3d zero = RowMatrixX3d::Zero(n, 3);
  const VectorXd mass = lumped_mass(m.x, m.cells);
  for (double tau : {1e-2, 5e-3}) {
    RowMatrixX3d updated = normals;
    update_normals_ale_inplace(updated, zero, mass, B, w, tau);
    double error = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d moved = (m.x.row(i) + tau * w.row(i)).transpose().normalized();
      error = std::max(error, (updated.row(i).transpose() - moved).norm());
    }
    EXPECT_LT(error, 2.0 * tau * tau) << "tau = " << tau;
    // Without the term the normal stays behind by O(tau).
    double lag = 0.0;
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d moved = (m.x.row(i) + tau * w.row(i)).transpose().normalized();
      lag = std::max(lag, (normals.row(i).transpose() - moved).norm());
    }
    EXPECT_GT(lag, 0.5 * tau);
  }
}

TEST(MeshMotion, TangentFramesAreRightHandedAndOrthonormal) {
  const Mesh m = icosphere(2);
  const RowMatrixX3d normals = vertex_normals(m.x, m.cells, NormalWeighting::angle);
  const RowMatrixX6d frames = tangent_frames(normals);
  for (Eigen::Index i = 0; i < normals.rows(); ++i) {
    const Eigen::Vector3d t1 = frames.row(i).head<3>().transpose();
    const Eigen::Vector3d t2 = frames.row(i).tail<3>().transpose();
    const Eigen::Vector3d nu = normals.row(i).transpose();
    EXPECT_NEAR(t1.norm(), 1.0, 1e-14);
    EXPECT_NEAR(t2.norm(), 1.0, 1e-14);
    EXPECT_NEAR(t1.dot(t2), 0.0, 1e-14);
    EXPECT_NEAR(t1.dot(nu), 0.0, 1e-14);
    EXPECT_LT((t1.cross(t2) - nu).norm(), 1e-14);
  }
  RowMatrixX3d bad = normals;
  bad.row(3).setZero();
  EXPECT_THROW(tangent_frames(bad), std::invalid_argument);
}

TEST(MeshMotion, ElementSystemsAreSymmetricAndTheShapeTermIsTheEquilateralStiffness) {
  const Mesh m = icosphere(1);
  const RowMatrixX6d frames = tangent_frames(vertex_normals(m.x, m.cells, NormalWeighting::angle));
  RowMatrixX36d conformal(m.cells.rows(), 36), both(m.cells.rows(), 36);
  RowMatrixX6d rhs_conformal(m.cells.rows(), 6), rhs_both(m.cells.rows(), 6);
  tangential_motion_element_systems(m.x, m.cells, frames, m.x, 0.0, conformal, rhs_conformal);
  tangential_motion_element_systems(m.x, m.cells, frames, m.x, 2.0, both, rhs_both);
  for (Eigen::Index c = 0; c < m.cells.rows(); ++c) {
    const Eigen::Map<const Eigen::Matrix<double, 6, 6, Eigen::RowMajor>> E(conformal.row(c).data());
    EXPECT_LT((E - E.transpose()).cwiseAbs().maxCoeff(), 1e-14);
    // The shape term alone: 2 * K^Q_ab (t_alpha,a . t_beta,b), K^Q = (3 delta - 1)/(2 sqrt 3).
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        for (int alpha = 0; alpha < 2; ++alpha)
          for (int beta = 0; beta < 2; ++beta) {
            const auto fa = frames.row(m.cells(c, a)).segment<3>(3 * alpha);
            const auto fb = frames.row(m.cells(c, b)).segment<3>(3 * beta);
            const double kq = (a == b ? 2.0 : -1.0) / (2.0 * std::sqrt(3.0));
            const int k = 6 * (2 * a + alpha) + 2 * b + beta;
            EXPECT_NEAR(both(c, k) - conformal(c, k), 2.0 * kq * fa.dot(fb), 1e-13);
          }
  }
  EXPECT_THROW(tangential_motion_element_systems(m.x, m.cells, frames, m.x, -1.0, both, rhs_both),
               std::invalid_argument);
}
