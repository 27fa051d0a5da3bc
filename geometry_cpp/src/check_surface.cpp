// check_surface: validation of a serial closed oriented triangle surface (see geometry.h).
//
// Edges are handled as half-edges h = 3 c + k (cell c, from cells(c, k) to
// cells(c, (k + 1) % 3)), sorted by their undirected key; all passes are O(n log n).
#include "fluidsurf/geometry.h"

#include <Eigen/Dense>

#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <sstream>
#include <utility>
#include <vector>

namespace fluidsurf {
namespace {

SurfaceCheck failed(SurfaceCheck s, const char* problem, const std::string& message) {
  s.ok = false;
  s.problem = problem;
  s.message = message;
  return s;
}

struct UnionFind {
  std::vector<std::int64_t> parent;
  explicit UnionFind(std::int64_t n) : parent(static_cast<std::size_t>(n)) {
    std::iota(parent.begin(), parent.end(), std::int64_t{0});
  }
  std::int64_t find(std::int64_t a) {
    while (parent[a] != a) {
      parent[a] = parent[parent[a]];
      a = parent[a];
    }
    return a;
  }
  bool unite(std::int64_t a, std::int64_t b) {
    a = find(a);
    b = find(b);
    if (a == b) return false;
    parent[std::max(a, b)] = std::min(a, b);
    return true;
  }
};

}  // namespace

SurfaceCheck check_surface(const Eigen::Ref<const RowMatrixX3d>& x,
                           const Eigen::Ref<const RowMatrixX3i>& cells) {
  SurfaceCheck s;
  const std::int64_t nv = x.rows();
  const std::int64_t nc = cells.rows();
  s.n_cells = nc;

  if (nc == 0) {
    std::ostringstream os;
    os << "the surface has no cells (" << nv << " vertices)";
    s.n_unreferenced_vertices = nv;
    return failed(s, "empty", os.str());
  }

  // index_out_of_range
  for (std::int64_t c = 0; c < nc; ++c)
    for (int k = 0; k < 3; ++k) {
      const std::int64_t v = cells(c, k);
      if (v < 0 || v >= nv) {
        std::ostringstream os;
        os << "cell " << c << " = (" << cells(c, 0) << ", " << cells(c, 1) << ", " << cells(c, 2)
           << ") has vertex index " << v << " at position " << k << "; allowed range is [0, "
           << nv - 1 << "] (" << nv << " vertices)";
        return failed(s, "index_out_of_range", os.str());
      }
    }

  std::vector<char> used(static_cast<std::size_t>(nv), 0);
  for (std::int64_t c = 0; c < nc; ++c)
    for (int k = 0; k < 3; ++k) used[cells(c, k)] = 1;
  s.n_vertices_used = std::count(used.begin(), used.end(), char{1});
  s.n_unreferenced_vertices = nv - s.n_vertices_used;

  // non_finite_coordinates (only vertices used by a cell)
  for (std::int64_t v = 0; v < nv; ++v) {
    if (!used[v] || x.row(v).allFinite()) continue;
    std::ostringstream os;
    os << "vertex " << v << " = (" << x(v, 0) << ", " << x(v, 1) << ", " << x(v, 2)
       << ") has a non-finite coordinate";
    return failed(s, "non_finite_coordinates", os.str());
  }

  // coordinates_too_large (only vertices used by a cell)
  for (std::int64_t v = 0; v < nv; ++v) {
    if (!used[v]) continue;
    Eigen::Index k = 0;
    const double largest = x.row(v).cwiseAbs().maxCoeff(&k);
    if (largest <= kMaxCoordinate) continue;
    std::ostringstream os;
    os << "vertex " << v << " has coordinate " << x(v, k) << ": coordinates beyond "
       << kMaxCoordinate << " in magnitude overflow areas and volumes";
    return failed(s, "coordinates_too_large", os.str());
  }

  // degenerate_triangle
  for (std::int64_t c = 0; c < nc; ++c) {
    const std::int32_t a = cells(c, 0), b = cells(c, 1), d = cells(c, 2);
    std::ostringstream os;
    os << "cell " << c << " = (" << a << ", " << b << ", " << d << ")";
    if (a == b || b == d || a == d) {
      os << " repeats a vertex index";
      return failed(s, "degenerate_triangle", os.str());
    }
    const Eigen::Vector3d p0 = x.row(a), p1 = x.row(b), p2 = x.row(d);
    const double area = 0.5 * (p1 - p0).cross(p2 - p0).norm();
    const double lmax2 =
        std::max({(p1 - p0).squaredNorm(), (p2 - p1).squaredNorm(), (p0 - p2).squaredNorm()});
    if (!(area > 1e-12 * lmax2)) {
      os << " has area " << area << " <= 1e-12 * (longest edge " << std::sqrt(lmax2) << ")^2";
      return failed(s, "degenerate_triangle", os.str());
    }
  }

  // duplicate_triangle: sort the sorted vertex triples
  {
    std::vector<std::array<std::int32_t, 4>> keys(static_cast<std::size_t>(nc));
    std::vector<std::int64_t> order(static_cast<std::size_t>(nc));
    std::vector<std::array<std::int32_t, 3>> sorted(static_cast<std::size_t>(nc));
    for (std::int64_t c = 0; c < nc; ++c) {
      sorted[c] = {cells(c, 0), cells(c, 1), cells(c, 2)};
      std::sort(sorted[c].begin(), sorted[c].end());
    }
    std::iota(order.begin(), order.end(), std::int64_t{0});
    std::sort(order.begin(), order.end(), [&](std::int64_t i, std::int64_t j) {
      return sorted[i] != sorted[j] ? sorted[i] < sorted[j] : i < j;
    });
    for (std::int64_t r = 1; r < nc; ++r) {
      const std::int64_t i = order[r - 1], j = order[r];
      if (sorted[i] == sorted[j]) {
        std::ostringstream os;
        os << "cells " << i << " = (" << cells(i, 0) << ", " << cells(i, 1) << ", " << cells(i, 2)
           << ") and " << j << " = (" << cells(j, 0) << ", " << cells(j, 1) << ", " << cells(j, 2)
           << ") have the same vertices";
        return failed(s, "duplicate_triangle", os.str());
      }
    }
  }

  // Half-edges sorted by undirected key.
  const std::int64_t nh = 3 * nc;
  auto tail = [&](std::int64_t h) -> std::int32_t { return cells(h / 3, h % 3); };
  auto head = [&](std::int64_t h) -> std::int32_t { return cells(h / 3, (h % 3 + 1) % 3); };
  auto key = [&](std::int64_t h) {
    const std::int32_t a = tail(h), b = head(h);
    return std::make_pair(std::min(a, b), std::max(a, b));
  };
  // (packed undirected key, half-edge) pairs, sorted.
  std::vector<std::pair<std::uint64_t, std::int64_t>> sorted_edges(static_cast<std::size_t>(nh));
  for (std::int64_t h = 0; h < nh; ++h) {
    const auto k = key(h);
    sorted_edges[h] = {(static_cast<std::uint64_t>(k.first) << 32) |
                           static_cast<std::uint64_t>(static_cast<std::uint32_t>(k.second)),
                       h};
  }
  std::sort(sorted_edges.begin(), sorted_edges.end());
  std::vector<std::int64_t> hs(static_cast<std::size_t>(nh));
  for (std::int64_t r = 0; r < nh; ++r) hs[r] = sorted_edges[r].second;
  // Group boundaries: edge e spans hs[start[e] .. start[e + 1]).
  std::vector<std::int64_t> start;
  start.reserve(static_cast<std::size_t>(nh / 2 + 2));
  for (std::int64_t r = 0; r < nh; ++r)
    if (r == 0 || sorted_edges[r].first != sorted_edges[r - 1].first) start.push_back(r);
  start.push_back(nh);
  sorted_edges.clear();
  sorted_edges.shrink_to_fit();
  const std::int64_t ne = static_cast<std::int64_t>(start.size()) - 1;
  s.n_edges = ne;

  // open_surface
  {
    std::int64_t n_boundary = 0, first = -1;
    for (std::int64_t e = 0; e < ne; ++e)
      if (start[e + 1] - start[e] == 1) {
        if (first < 0) first = e;
        ++n_boundary;
      }
    if (n_boundary > 0) {
      const std::int64_t h = hs[start[first]];
      std::ostringstream os;
      os << "edge (" << key(h).first << ", " << key(h).second << ") is used only by cell " << h / 3
         << "; the surface has " << n_boundary << " boundary edge" << (n_boundary == 1 ? "" : "s");
      return failed(s, "open_surface", os.str());
    }
  }

  // non_manifold_edge
  for (std::int64_t e = 0; e < ne; ++e) {
    const std::int64_t count = start[e + 1] - start[e];
    if (count > 2) {
      const std::int64_t h = hs[start[e]];
      std::ostringstream os;
      os << "edge (" << key(h).first << ", " << key(h).second << ") is shared by " << count
         << " cells:";
      for (std::int64_t r = start[e]; r < start[e + 1]; ++r) os << ' ' << hs[r] / 3;
      return failed(s, "non_manifold_edge", os.str());
    }
  }

  // inconsistent_orientation; twin[h] = the other half-edge of h's edge.
  std::vector<std::int64_t> twin(static_cast<std::size_t>(nh));
  for (std::int64_t e = 0; e < ne; ++e) {
    const std::int64_t h0 = hs[start[e]], h1 = hs[start[e] + 1];
    if (tail(h0) == tail(h1)) {
      std::ostringstream os;
      os << "cells " << h0 / 3 << " and " << h1 / 3 << " both traverse edge (" << tail(h0) << " -> "
         << head(h0) << ") in the same direction";
      return failed(s, "inconsistent_orientation", os.str());
    }
    twin[h0] = h1;
    twin[h1] = h0;
  }

  // non_manifold_vertex: rotate around each vertex through the corners (corner 3c + k is
  // the half-edge leaving cells(c, k)); next corner = twin of the incoming half-edge.
  {
    std::vector<char> visited(static_cast<std::size_t>(nh), 0);
    std::vector<std::int64_t> first_fan(static_cast<std::size_t>(nv), -1);
    for (std::int64_t h = 0; h < nh; ++h) {
      if (visited[h]) continue;
      const std::int32_t v = tail(h);
      if (first_fan[v] >= 0) {
        std::ostringstream os;
        os << "the cells around vertex " << v << " form more than one fan (e.g. cell "
           << first_fan[v] / 3 << " and cell " << h / 3
           << " are not connected through edges at this vertex)";
        return failed(s, "non_manifold_vertex", os.str());
      }
      first_fan[v] = h;
      std::int64_t g = h;
      do {
        visited[g] = 1;
        const std::int64_t incoming = 3 * (g / 3) + (g % 3 + 2) % 3;
        g = twin[incoming];
      } while (g != h);
    }
  }

  // Passed: topology and volume.
  UnionFind uf(nc);
  std::int64_t components = nc;
  for (std::int64_t h = 0; h < nh; ++h)
    if (uf.unite(h / 3, twin[h] / 3)) --components;
  s.n_components = components;
  s.euler_characteristic = s.n_vertices_used - s.n_edges + nc;
  double volume = 0.0;
  for (std::int64_t c = 0; c < nc; ++c) {
    const Eigen::Vector3d p0 = x.row(cells(c, 0)), p1 = x.row(cells(c, 1)), p2 = x.row(cells(c, 2));
    volume += p0.dot(p1.cross(p2)) / 6.0;
  }
  s.signed_volume = volume;
  s.inward = volume < 0.0;
  s.ok = true;
  s.problem.clear();
  std::ostringstream os;
  os << "closed oriented surface: " << s.n_vertices_used << " vertices, " << s.n_edges << " edges, "
     << nc << " cells, Euler characteristic " << s.euler_characteristic << ", " << components
     << " component" << (components == 1 ? "" : "s") << ", signed volume " << volume
     << (s.inward ? " (inward-oriented)" : "");
  s.message = os.str();
  return s;
}

}  // namespace fluidsurf
