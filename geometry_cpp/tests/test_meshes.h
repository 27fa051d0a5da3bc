// Test meshes shared by the GoogleTest suites of geometry_cpp (test_geometry.cpp,
// test_fitted_normals.cpp).
#pragma once

#include "fluidsurf/geometry.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

namespace fluidsurf_test {

/// A serial triangle surface: vertex coordinates and cells, as the core takes them.
struct Mesh {
  fluidsurf::RowMatrixX3d x;
  fluidsurf::RowMatrixX3i cells;
};

/// Mesh from a list of points and a list of triangles (vertex indices into pts).
inline Mesh make_mesh(const std::vector<Eigen::Vector3d>& pts,
                      const std::vector<std::array<int, 3>>& tris) {
  Mesh m;
  m.x.resize(static_cast<Eigen::Index>(pts.size()), 3);
  for (std::size_t i = 0; i < pts.size(); ++i) m.x.row(i) = pts[i].transpose();
  m.cells.resize(static_cast<Eigen::Index>(tris.size()), 3);
  for (std::size_t c = 0; c < tris.size(); ++c)
    for (int k = 0; k < 3; ++k) m.cells(c, k) = tris[c][k];
  return m;
}

/// Icosahedron subdivided `levels` times (each triangle into four, new vertices projected
/// to the unit sphere), all vertices on the unit sphere, outward-oriented.
inline Mesh icosphere(int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Eigen::Vector3d> pts = {{-1, t, 0}, {1, t, 0}, {-1, -t, 0}, {1, -t, 0},
                                      {0, -1, t}, {0, 1, t}, {0, -1, -t}, {0, 1, -t},
                                      {t, 0, -1}, {t, 0, 1}, {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<int, 3>> tris = {
      {0, 11, 5},  {0, 5, 1},  {0, 1, 7},  {0, 7, 10}, {0, 10, 11}, {1, 5, 9}, {5, 11, 4},
      {11, 10, 2}, {10, 7, 6}, {7, 1, 8},  {3, 9, 4},  {3, 4, 2},   {3, 2, 6}, {3, 6, 8},
      {3, 8, 9},   {4, 9, 5},  {2, 4, 11}, {6, 2, 10}, {8, 6, 7},   {9, 8, 1}};
  for (auto& p : pts) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::make_pair(std::min(a, b), std::max(a, b));
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      pts.push_back((pts[a] + pts[b]).normalized());
      const int id = static_cast<int>(pts.size()) - 1;
      mid[key] = id;
      return id;
    };
    std::vector<std::array<int, 3>> next;
    for (const auto& c : tris) {
      const int a = midpoint(c[0], c[1]), b = midpoint(c[1], c[2]), d = midpoint(c[2], c[0]);
      next.push_back({c[0], a, d});
      next.push_back({c[1], b, a});
      next.push_back({c[2], d, b});
      next.push_back({a, b, d});
    }
    tris = std::move(next);
  }
  return make_mesh(pts, tris);
}

/// Regular tetrahedron with vertices (+-1, +-1, +-1) (even number of minus signs),
/// outward-oriented.
inline Mesh tetrahedron() {
  return make_mesh({{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}},
                   {{0, 1, 2}, {0, 3, 1}, {0, 2, 3}, {1, 3, 2}});
}

}  // namespace fluidsurf_test
