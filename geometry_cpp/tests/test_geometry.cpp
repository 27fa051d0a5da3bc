// GoogleTest suite of the fluidsurf geometry core: convergence on the icosphere, measures,
// mesh motion, vertex normals and every check_surface problem code.
#include "fluidsurf/geometry.h"

#include "test_meshes.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <map>
#include <utility>
#include <vector>

using namespace fluidsurf;
using namespace fluidsurf_test;  // Mesh, make_mesh, icosphere, tetrahedron (test_meshes.h)

namespace {

/// Torus grid of nu x nv quads split into triangles, outward-oriented.
Mesh torus(int nu, int nv, double R = 2.0, double r = 0.7) {
  std::vector<Eigen::Vector3d> pts;
  std::vector<std::array<int, 3>> tris;
  const double pi = std::acos(-1.0);
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      const double u = 2 * pi * i / nu, v = 2 * pi * j / nv;
      pts.push_back({(R + r * std::cos(v)) * std::cos(u), (R + r * std::cos(v)) * std::sin(u),
                     r * std::sin(v)});
    }
  auto id = [&](int i, int j) { return ((i + nu) % nu) * nv + (j + nv) % nv; };
  for (int i = 0; i < nu; ++i)
    for (int j = 0; j < nv; ++j) {
      tris.push_back({id(i, j), id(i + 1, j), id(i + 1, j + 1)});
      tris.push_back({id(i, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  return make_mesh(pts, tris);
}

Mesh with_cells(const Mesh& m, const std::vector<std::array<int, 3>>& tris) {
  Mesh out = m;
  out.cells.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t c = 0; c < tris.size(); ++c)
    for (int k = 0; k < 3; ++k) out.cells(c, k) = tris[c][k];
  return out;
}

std::vector<std::array<int, 3>> cell_list(const Mesh& m) {
  std::vector<std::array<int, 3>> t;
  for (Eigen::Index c = 0; c < m.cells.rows(); ++c)
    t.push_back({m.cells(c, 0), m.cells(c, 1), m.cells(c, 2)});
  return t;
}

double max_abs_dev(const VectorXd& v, double target) {
  return (v.array() - target).abs().maxCoeff();
}

}  // namespace

TEST(Curvature, IcosphereConvergesAtSecondOrder) {
  std::vector<double> h_err, k_err, bb_err, edge;
  for (int level = 2; level <= 5; ++level) {
    const Mesh m = icosphere(level);
    const RowMatrixX3d nu = m.x;  // exact outward normals of the unit sphere
    const Curvature c = curvature(m.x, m.cells, nu);
    h_err.push_back(max_abs_dev(c.mean, -2.0));
    k_err.push_back(max_abs_dev(c.gauss, 1.0));
    bb_err.push_back(max_abs_dev(c.norm_squared, 2.0));
    const MeshMeasures mm = measure_mesh(m.x, m.cells);
    edge.push_back(mm.edge_length_sum / static_cast<double>(mm.edge_count));
    // B = -P exactly in the limit: check symmetry and tangentiality at every level.
    for (Eigen::Index i = 0; i < m.x.rows(); ++i) {
      Eigen::Matrix3d b;
      for (int r = 0; r < 3; ++r)
        for (int s = 0; s < 3; ++s) b(r, s) = c.shape_operator(i, 3 * r + s);
      EXPECT_LT((b - b.transpose()).norm(), 1e-13);
      EXPECT_LT((b * nu.row(i).transpose()).norm(), 1e-13);
    }
  }
  for (std::size_t l = 1; l < h_err.size(); ++l) {
    const double rate = std::log(edge[l - 1] / edge[l]);
    const double order_h = std::log(h_err[l - 1] / h_err[l]) / rate;
    const double order_k = std::log(k_err[l - 1] / k_err[l]) / rate;
    const double order_bb = std::log(bb_err[l - 1] / bb_err[l]) / rate;
    std::printf(
        "level %zu->%zu: max|H+2| %.3e -> %.3e (order %.3f), max|K-1| %.3e -> %.3e "
        "(order %.3f), ||B||^2 order %.3f\n",
        l + 1, l + 2, h_err[l - 1], h_err[l], order_h, k_err[l - 1], k_err[l], order_k, order_bb);
    EXPECT_GT(order_h, 1.7);
    EXPECT_GT(order_k, 1.7);
    EXPECT_GT(order_bb, 1.7);
  }
  EXPECT_LT(h_err.back(), 1e-3);
  EXPECT_LT(k_err.back(), 1e-3);
}

TEST(Curvature, FromGradientMatchesSerialConvenience) {
  const Mesh m = icosphere(2);
  const RowMatrixX3d nu = vertex_normals(m.x, m.cells, NormalWeighting::angle);
  // Split the cells in two "ranks" and sum: same result as the serial call.
  const Eigen::Index half = m.cells.rows() / 2;
  VectorXd mass = VectorXd::Zero(m.x.rows());
  RowMatrixX9d g = RowMatrixX9d::Zero(m.x.rows(), 9);
  const RowMatrixX3i c0 = m.cells.topRows(half), c1 = m.cells.bottomRows(m.cells.rows() - half);
  accumulate_lumped_mass(m.x, c0, mass);
  accumulate_lumped_mass(m.x, c1, mass);
  accumulate_vector_gradient(m.x, c0, nu, g);
  accumulate_vector_gradient(m.x, c1, nu, g);
  const Curvature a = curvature_from_gradient(nu, g, mass);
  const Curvature b = curvature(m.x, m.cells, nu);
  EXPECT_LT((a.shape_operator - b.shape_operator).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((a.mean - b.mean).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Gradient, LinearFunctionIsRecoveredTangentially) {
  const Mesh m = icosphere(3);
  const VectorXd f = m.x.col(2);  // f = z, grad_S f = P e_z
  const RowMatrixX3d g = recover_scalar_gradient(m.x, m.cells, f);
  double err = 0.0;
  for (Eigen::Index i = 0; i < m.x.rows(); ++i) {
    const Eigen::Vector3d nu = m.x.row(i).transpose();
    const Eigen::Vector3d exact = Eigen::Vector3d::UnitZ() - nu.z() * nu;
    err = std::max(err, (g.row(i).transpose() - exact).norm());
  }
  EXPECT_LT(err, 2e-2);
}

TEST(Measures, IcosphereAreaVolumeAndOrientation) {
  const double pi = std::acos(-1.0);
  const Mesh m = icosphere(5);
  const MeshMeasures mm = measure_mesh(m.x, m.cells);
  EXPECT_NEAR(mm.area, 4 * pi, 4 * pi * 2e-3);
  EXPECT_NEAR(mm.volume, 4.0 / 3.0 * pi, 4.0 / 3.0 * pi * 3e-3);
  EXPECT_EQ(mm.n_cells, m.cells.rows());
  EXPECT_EQ(mm.edge_count, 3 * m.cells.rows());
  EXPECT_GT(mm.min_quality, 0.6);
  EXPECT_LE(mm.min_quality, 1.0);
  EXPECT_GT(mm.edge_length_max, mm.edge_length_sum / static_cast<double>(mm.edge_count));
  EXPECT_NEAR(lumped_mass(m.x, m.cells).sum(), mm.area, 1e-12 * mm.area);

  Mesh flipped = m;
  flipped.cells.col(1).swap(flipped.cells.col(2));
  const MeshMeasures mf = measure_mesh(flipped.x, flipped.cells);
  EXPECT_NEAR(mf.volume, -mm.volume, 1e-12);
  EXPECT_NEAR(mf.area, mm.area, 1e-12);
  const SurfaceCheck s = check_surface(flipped.x, flipped.cells);
  EXPECT_TRUE(s.ok) << s.message;
  EXPECT_TRUE(s.inward);
}

TEST(Measures, TriangleQualities) {
  const Mesh m = make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, std::sqrt(3.0) / 2, 0}, {2, 0, 0}},
                           {{0, 1, 2}, {0, 1, 3}});
  const VectorXd q = triangle_qualities(m.x, m.cells);
  EXPECT_NEAR(q[0], 1.0, 1e-14);
  EXPECT_NEAR(q[1], 0.0, 1e-14);
  const MeshMeasures mm = measure_mesh(m.x, m.cells.topRows(0));
  EXPECT_EQ(mm.n_cells, 0);
  EXPECT_TRUE(std::isinf(mm.min_quality));
}

TEST(Motion, ConstantNormalVelocityGrowsSphere) {
  const double R = 1.5, tau = 0.01, V = 3.0;
  Mesh m = icosphere(3);
  const RowMatrixX3d nu = m.x;
  m.x *= R;
  const VectorXd v = VectorXd::Constant(m.x.rows(), V);
  move_vertices_inplace(m.x, v, nu, tau);
  for (Eigen::Index i = 0; i < m.x.rows(); ++i) EXPECT_NEAR(m.x.row(i).norm(), R + tau * V, 1e-14);
}

TEST(Normals, UpdateWithZeroGradientKeepsUnitNormals) {
  const Mesh m = icosphere(2);
  RowMatrixX3d nu = m.x * 2.0;
  const VectorXd mass = lumped_mass(m.x, m.cells);
  update_normals_inplace(nu, RowMatrixX3d::Zero(m.x.rows(), 3), mass, 0.1);
  EXPECT_LT((nu - m.x).cwiseAbs().maxCoeff(), 1e-15);
  // Gradient of V = z: nu - tau P e_z, normalised.
  const VectorXd f = m.x.col(2);
  RowMatrixX3d gs = RowMatrixX3d::Zero(m.x.rows(), 3);
  accumulate_scalar_gradient(m.x, m.cells, f, gs);
  RowMatrixX3d expected = m.x - 0.1 * (gs.array().colwise() / mass.array()).matrix();
  normalize_rows_inplace(expected);
  nu = m.x;
  update_normals_inplace(nu, gs, mass, 0.1);
  EXPECT_LT((nu - expected).cwiseAbs().maxCoeff(), 1e-15);
  VectorXd bad_mass = mass;
  bad_mass[3] = 0.0;
  const RowMatrixX3d before = nu;
  EXPECT_THROW(update_normals_inplace(nu, gs, bad_mass, 0.1), std::invalid_argument);
  EXPECT_EQ((nu - before).cwiseAbs().maxCoeff(), 0.0);  // unchanged on failure
}

TEST(Normals, IcosphereVertexNormalsApproximateX) {
  // Vertex normals are only first-order accurate at the irregular (valence 5) vertices:
  // require an error below 0.1 h and at least first-order decay.
  for (NormalWeighting w : {NormalWeighting::area, NormalWeighting::angle}) {
    double previous = 0.0;
    for (int level = 3; level <= 5; ++level) {
      const Mesh m = icosphere(level);
      const RowMatrixX3d n = vertex_normals(m.x, m.cells, w);
      const double err = (n - m.x).rowwise().norm().maxCoeff();
      const MeshMeasures mm = measure_mesh(m.x, m.cells);
      const double h = mm.edge_length_sum / static_cast<double>(mm.edge_count);
      EXPECT_LT(err, 0.1 * h);
      if (level > 3) {
        EXPECT_LT(err, 0.55 * previous);
      }
      previous = err;
      EXPECT_LT((n.rowwise().norm().array() - 1.0).abs().maxCoeff(), 1e-14);
    }
  }
}

TEST(Normals, NormalizeRowsThrowsOnZeroRow) {
  RowMatrixX3d v(3, 3);
  v << 1, 0, 0, 0, 0, 0, 0, 2, 0;
  try {
    normalize_rows_inplace(v);
    FAIL() << "expected std::invalid_argument";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("row 1"), std::string::npos) << e.what();
  }
  EXPECT_EQ(v(2, 1), 2.0);  // unchanged on failure
  EXPECT_EQ(v(0, 0), 1.0);
}

TEST(Kernels, RejectOutOfRangeCellsAndSizeMismatch) {
  const Mesh m = tetrahedron();
  RowMatrixX3i bad = m.cells;
  bad(2, 1) = 7;
  VectorXd mass = VectorXd::Zero(4);
  EXPECT_THROW(accumulate_lumped_mass(m.x, bad, mass), std::invalid_argument);
  VectorXd short_mass = VectorXd::Zero(3);
  EXPECT_THROW(accumulate_lumped_mass(m.x, m.cells, short_mass), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------
// check_surface
// ---------------------------------------------------------------------------------------

void expect_problem(const Mesh& m, const std::string& code, const std::string& fragment) {
  const SurfaceCheck s = check_surface(m.x, m.cells);
  EXPECT_FALSE(s.ok);
  EXPECT_EQ(s.problem, code) << s.message;
  EXPECT_NE(s.message.find(fragment), std::string::npos)
      << "message '" << s.message << "' lacks '" << fragment << "'";
}

TEST(CheckSurface, ClosedSurfacesPass) {
  for (const Mesh& m : {tetrahedron(), icosphere(3)}) {
    const SurfaceCheck s = check_surface(m.x, m.cells);
    EXPECT_TRUE(s.ok) << s.problem << ": " << s.message;
    EXPECT_EQ(s.problem, "");
    EXPECT_EQ(s.euler_characteristic, 2);
    EXPECT_EQ(s.n_components, 1);
    EXPECT_EQ(s.n_edges, 3 * m.cells.rows() / 2);
    EXPECT_EQ(s.n_unreferenced_vertices, 0);
    EXPECT_GT(s.signed_volume, 0.0);
    EXPECT_FALSE(s.inward);
  }
  const Mesh t = torus(16, 8);
  const SurfaceCheck s = check_surface(t.x, t.cells);
  EXPECT_TRUE(s.ok) << s.problem << ": " << s.message;
  EXPECT_EQ(s.euler_characteristic, 0);
  EXPECT_EQ(s.n_components, 1);
  const double pi = std::acos(-1.0);
  EXPECT_GT(s.signed_volume, 0.0);
  EXPECT_LT(s.signed_volume, 2 * pi * pi * 2.0 * 0.7 * 0.7);
}

TEST(CheckSurface, TwoComponentsAndUnreferencedVertex) {
  const Mesh a = tetrahedron();
  Mesh m;
  m.x.resize(9, 3);
  m.x.topRows(4) = a.x;
  m.x.middleRows(4, 4) = a.x.rowwise() + Eigen::RowVector3d(5, 0, 0);
  m.x.row(8) << 100, 100, 100;
  auto tris = cell_list(a);
  for (const auto& c : cell_list(a)) tris.push_back({c[0] + 4, c[1] + 4, c[2] + 4});
  m = with_cells(m, tris);
  const SurfaceCheck s = check_surface(m.x, m.cells);
  EXPECT_TRUE(s.ok) << s.message;
  EXPECT_EQ(s.n_components, 2);
  EXPECT_EQ(s.euler_characteristic, 4);
  EXPECT_EQ(s.n_vertices_used, 8);
  EXPECT_EQ(s.n_unreferenced_vertices, 1);
}

TEST(CheckSurface, Empty) {
  const Mesh t = tetrahedron();
  expect_problem(with_cells(t, {}), "empty", "no cells");
}

TEST(CheckSurface, IndexOutOfRange) {
  const Mesh t = tetrahedron();
  auto tris = cell_list(t);
  tris[2][1] = 4;
  expect_problem(with_cells(t, tris), "index_out_of_range", "cell 2");
  expect_problem(with_cells(t, tris), "index_out_of_range", "[0, 3]");
  tris[2][1] = -1;
  expect_problem(with_cells(t, tris), "index_out_of_range", "-1");
}

TEST(CheckSurface, NonFiniteCoordinates) {
  Mesh t = tetrahedron();
  t.x(2, 1) = std::nan("");
  expect_problem(t, "non_finite_coordinates", "vertex 2");
  // A NaN in an unreferenced vertex is fine.
  Mesh u = tetrahedron();
  u.x.conservativeResize(5, 3);
  u.x.row(4) << std::nan(""), 0, 0;
  EXPECT_TRUE(check_surface(u.x, u.cells).ok);
}

TEST(CheckSurface, CoordinatesTooLarge) {
  // 1e300 passes the finiteness check but its areas and volume overflow (inf / NaN);
  // the check names the vertex before the degenerate-triangle check sees a NaN area.
  Mesh t = tetrahedron();
  t.x(3, 2) = 1e300;
  expect_problem(t, "coordinates_too_large", "vertex 3 has coordinate 1e+300");
  t.x(3, 2) = -2e100;
  expect_problem(t, "coordinates_too_large", "-2e+100");
  // At the bound the volume (cubes) is still finite: accepted.
  const Mesh big{tetrahedron().x * kMaxCoordinate, tetrahedron().cells};
  const SurfaceCheck s = check_surface(big.x, big.cells);
  EXPECT_TRUE(s.ok) << s.message;
  EXPECT_TRUE(std::isfinite(s.signed_volume));
  EXPECT_GT(s.signed_volume, 0.0);
  // An unreferenced far vertex is fine.
  Mesh u = tetrahedron();
  u.x.conservativeResize(5, 3);
  u.x.row(4) << 1e300, 0, 0;
  EXPECT_TRUE(check_surface(u.x, u.cells).ok);
}

TEST(CheckSurface, DegenerateTriangle) {
  const Mesh t = tetrahedron();
  auto tris = cell_list(t);
  tris[1] = {0, 3, 3};
  expect_problem(with_cells(t, tris), "degenerate_triangle", "cell 1");
  // Collinear vertices.
  const Mesh c = make_mesh({{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {0, 1, 0}}, {{0, 1, 3}, {0, 2, 1}});
  expect_problem(c, "degenerate_triangle", "cell 1");
}

TEST(CheckSurface, DuplicateTriangle) {
  const Mesh t = tetrahedron();
  auto tris = cell_list(t);
  tris.push_back({tris[1][2], tris[1][1], tris[1][0]});
  expect_problem(with_cells(t, tris), "duplicate_triangle", "cells 1 ");
  expect_problem(with_cells(t, tris), "duplicate_triangle", "and 4");
}

TEST(CheckSurface, OpenSurface) {
  const Mesh t = tetrahedron();
  auto tris = cell_list(t);
  tris.pop_back();
  expect_problem(with_cells(t, tris), "open_surface", "3 boundary edges");
}

TEST(CheckSurface, NonManifoldEdge) {
  // Two tetrahedra a b p q and a b q r glued on face a b q, keeping that face once:
  // edge (0, 1) = a b lies in three cells, no edge is open.
  const Mesh m =
      make_mesh({{0, 0, 0}, {1, 0, 0}, {0.5, 1, 0}, {0.5, 0.3, 1}, {0.5, -1, 0}},
                {{0, 1, 2}, {0, 1, 3}, {0, 2, 3}, {1, 2, 3}, {0, 1, 4}, {0, 3, 4}, {1, 3, 4}});
  expect_problem(m, "non_manifold_edge", "edge (0, 1) is shared by 3 cells");
  // Two closed tetrahedra sharing an edge: four cells on it.
  const Mesh t = tetrahedron();
  Mesh two;
  two.x.resize(6, 3);
  two.x.topRows(4) = t.x;
  two.x.row(4) << 3, 3, 3;
  two.x.row(5) << 3, -3, 3;
  auto tris = cell_list(t);
  // second tetrahedron 0 1 4 5
  for (const auto& c : std::vector<std::array<int, 3>>{{0, 1, 4}, {0, 5, 1}, {0, 4, 5}, {1, 5, 4}})
    tris.push_back(c);
  expect_problem(with_cells(two, tris), "non_manifold_edge", "shared by 4 cells");
}

TEST(CheckSurface, InconsistentOrientation) {
  const Mesh t = tetrahedron();
  auto tris = cell_list(t);
  std::swap(tris[2][1], tris[2][2]);
  expect_problem(with_cells(t, tris), "inconsistent_orientation", "cells ");
  const SurfaceCheck s = check_surface(t.x, with_cells(t, tris).cells);
  EXPECT_NE(s.message.find(" 2 "), std::string::npos) << s.message;
}

TEST(CheckSurface, NonManifoldVertex) {
  // Two tetrahedra touching at vertex 0 only.
  const Mesh t = tetrahedron();
  Mesh m;
  m.x.resize(7, 3);
  m.x.topRows(4) = t.x;
  for (int i = 1; i < 4; ++i) m.x.row(3 + i) = 2.0 * t.x.row(0) - t.x.row(i);
  auto tris = cell_list(t);
  // Point reflection through vertex 0 keeps orientation of (0, i, j) -> (0, i', j')
  // reversed, so reverse the copied cells to stay outward.
  for (const auto& c : cell_list(t)) {
    auto map = [](int v) { return v == 0 ? 0 : v + 3; };
    tris.push_back({map(c[0]), map(c[2]), map(c[1])});
  }
  const Mesh cones = with_cells(m, tris);
  expect_problem(cones, "non_manifold_vertex", "vertex 0");
}

TEST(CheckSurface, LargeMeshIsFast) {
  const Mesh m = icosphere(7);  // 327680 cells
  const SurfaceCheck s = check_surface(m.x, m.cells);
  EXPECT_TRUE(s.ok) << s.message;
  EXPECT_EQ(s.euler_characteristic, 2);
}
