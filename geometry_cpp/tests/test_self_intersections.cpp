// GoogleTest suite of self_intersections (CGAL): closed meshes without intersections,
// a vertex pushed through the opposite side, two overlapping components, the cap.
#include "fluidsurf/geometry.h"
#include "test_meshes.h"

#include <gtest/gtest.h>

#include <stdexcept>

namespace {

using fluidsurf::RowMatrixX3i;
using fluidsurf::self_intersections;
using fluidsurf::SelfIntersections;
using fluidsurf_test::icosphere;
using fluidsurf_test::make_mesh;
using fluidsurf_test::Mesh;
using fluidsurf_test::tetrahedron;

/// Regular octahedron with vertices +-e_k, outward-oriented.
Mesh octahedron() {
  return make_mesh(
      {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}},
      {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}});
}

/// a and b in one mesh (b shifted by `shift`, its vertices numbered after a's).
Mesh two_components(const Mesh& a, const Mesh& b, const Eigen::RowVector3d& shift) {
  Mesh m;
  const Eigen::Index na = a.x.rows();
  m.x.resize(na + b.x.rows(), 3);
  m.x.topRows(na) = a.x;
  m.x.bottomRows(b.x.rows()) = b.x.rowwise() + shift;
  m.cells.resize(a.cells.rows() + b.cells.rows(), 3);
  m.cells.topRows(a.cells.rows()) = a.cells;
  m.cells.bottomRows(b.cells.rows()) = b.cells.array() + static_cast<std::int32_t>(na);
  return m;
}

bool cell_has_vertex(const RowMatrixX3i& cells, std::int32_t c, std::int32_t v) {
  return cells(c, 0) == v || cells(c, 1) == v || cells(c, 2) == v;
}

TEST(SelfIntersections, ClosedMeshesHaveNone) {
  for (const Mesh& m : {tetrahedron(), octahedron(), icosphere(1), icosphere(3)}) {
    const SelfIntersections s = self_intersections(m.x, m.cells);
    EXPECT_EQ(s.pairs.rows(), 0);
    EXPECT_EQ(s.points.rows(), 0);
    EXPECT_EQ(s.n_degenerate, 0);
    EXPECT_TRUE(s.complete);
  }
  // Two disjoint octahedra in one mesh: none either.
  const Mesh apart = two_components(octahedron(), octahedron(), {3.0, 0.0, 0.0});
  EXPECT_EQ(self_intersections(apart.x, apart.cells).pairs.rows(), 0);
}

TEST(SelfIntersections, VertexPushedThroughTheOppositeSide) {
  Mesh m = icosphere(2);
  m.x.row(0) *= -1.5;  // from the sphere through its centre to beyond the antipode
  const SelfIntersections s = self_intersections(m.x, m.cells);
  ASSERT_GT(s.pairs.rows(), 0);
  EXPECT_TRUE(s.complete);
  EXPECT_EQ(s.points.rows(), s.pairs.rows());
  for (Eigen::Index r = 0; r < s.pairs.rows(); ++r) {
    EXPECT_LT(s.pairs(r, 0), s.pairs(r, 1));
    if (r > 0) {
      EXPECT_TRUE(s.pairs(r - 1, 0) < s.pairs(r, 0) ||
                  (s.pairs(r - 1, 0) == s.pairs(r, 0) && s.pairs(r - 1, 1) < s.pairs(r, 1)));
    }
    // Every pair has one of the stretched cells around vertex 0 and a cell that does not
    // touch it; they meet on the far side of the sphere, where vertex 0 now is.
    const bool first = cell_has_vertex(m.cells, s.pairs(r, 0), 0);
    const bool second = cell_has_vertex(m.cells, s.pairs(r, 1), 0);
    EXPECT_NE(first, second);
    const Eigen::Vector3d p = s.points.row(r);
    EXPECT_GT(p.dot(m.x.row(0).normalized()), 0.8);
    EXPECT_LT(p.norm(), 1.0 + 1e-9);
  }
}

TEST(SelfIntersections, TwoOverlappingOctahedra) {
  const Mesh m = two_components(octahedron(), octahedron(), {0.5, 0.2, 0.1});
  const SelfIntersections s = self_intersections(m.x, m.cells);
  ASSERT_GT(s.pairs.rows(), 0);
  for (Eigen::Index r = 0; r < s.pairs.rows(); ++r) {
    EXPECT_LT(s.pairs(r, 0), 8);  // one cell of each octahedron
    EXPECT_GE(s.pairs(r, 1), 8);
  }
}

TEST(SelfIntersections, CapStopsTheSearch) {
  const Mesh m = two_components(icosphere(3), icosphere(3), {0.3, 0.0, 0.0});
  const SelfIntersections all = self_intersections(m.x, m.cells, 1000000);
  ASSERT_GT(all.pairs.rows(), 20);
  EXPECT_TRUE(all.complete);
  const SelfIntersections few = self_intersections(m.x, m.cells, 5);
  EXPECT_EQ(few.pairs.rows(), 5);
  EXPECT_FALSE(few.complete);
  // Exactly as many as there are: complete.
  const auto n = all.pairs.rows();
  const SelfIntersections exact = self_intersections(m.x, m.cells, n);
  EXPECT_EQ(exact.pairs.rows(), n);
  EXPECT_TRUE(exact.complete);
}

TEST(SelfIntersections, DegenerateCellsAreCountedNotSearched) {
  Mesh m = octahedron();
  m.x.row(4) << 0.5, 0.5, 0.0;  // on the edge (0, 2): cell (0, 2, 4) is collinear
  const SelfIntersections s = self_intersections(m.x, m.cells);
  EXPECT_EQ(s.n_degenerate, 1);
}

TEST(SelfIntersections, BadInputThrows) {
  Mesh m = octahedron();
  EXPECT_THROW(self_intersections(m.x, m.cells, 0), std::invalid_argument);
  m.cells(3, 1) = 6;
  EXPECT_THROW(self_intersections(m.x, m.cells), std::invalid_argument);
  m = octahedron();
  m.x(4, 2) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(self_intersections(m.x, m.cells), std::invalid_argument);
  m = octahedron();
  m.cells.row(1) = m.cells.row(1).reverse().eval();  // orientation flip
  try {
    self_intersections(m.x, m.cells);
    ADD_FAILURE() << "no exception for an inconsistently oriented cell";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("cell"), std::string::npos) << e.what();
  }
}

}  // namespace
