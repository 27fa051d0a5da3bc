// self_intersections: the intersecting cell pairs of a triangle surface (see geometry.h),
// by CGAL::Polygon_mesh_processing::self_intersections on a CGAL::Surface_mesh.
//
// The only translation unit that includes CGAL: it is compiled as its own library
// (geometry_cpp/CMakeLists.txt), so CGAL's -frounding-math stays out of the kernels.
#include "fluidsurf/geometry.h"

#include "internal.h"

#include <CGAL/Cartesian_converter.h>
#include <CGAL/Exact_predicates_exact_constructions_kernel.h>
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/intersections.h>

#include <algorithm>
#include <array>
#include <iterator>
#include <limits>
#include <sstream>
#include <utility>
#include <vector>

namespace fluidsurf {
namespace {

using Kernel = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = Kernel::Point_3;
using Triangle = Kernel::Triangle_3;
using CgalMesh = CGAL::Surface_mesh<Point>;
using Face = CgalMesh::Face_index;

Point point(const Eigen::Ref<const RowMatrixX3d>& x, std::int32_t v) {
  return Point(x(v, 0), x(v, 1), x(v, 2));
}

/// The corners of the intersection of two triangles of kernel K (a point, a segment, a
/// triangle or a polygon), as doubles; empty if the construction finds none.
template <class K>
std::vector<Eigen::Vector3d> intersection_corners(const typename K::Triangle_3& a,
                                                  const typename K::Triangle_3& b) {
  using P = typename K::Point_3;
  std::vector<P> corners;
  if (const auto result = CGAL::intersection(a, b)) {
    if (const P* p = boost::get<P>(&*result)) {
      corners = {*p};
    } else if (const auto* s = boost::get<typename K::Segment_3>(&*result)) {
      corners = {s->source(), s->target()};
    } else if (const auto* t = boost::get<typename K::Triangle_3>(&*result)) {
      corners = {t->vertex(0), t->vertex(1), t->vertex(2)};
    } else if (const auto* polygon = boost::get<std::vector<P>>(&*result)) {
      corners = *polygon;
    }
  }
  std::vector<Eigen::Vector3d> out;
  for (const P& p : corners)
    out.emplace_back(CGAL::to_double(p.x()), CGAL::to_double(p.y()), CGAL::to_double(p.z()));
  return out;
}

/// The centroid of the intersection of two intersecting triangles. The rounded
/// construction misses touching configurations (a vertex on the other cell's edge) that
/// the exact predicates count; those are constructed exactly (Epeck), which is slower
/// but only done for the few pairs reported.
Eigen::Vector3d intersection_centroid(const Triangle& a, const Triangle& b) {
  std::vector<Eigen::Vector3d> corners = intersection_corners<Kernel>(a, b);
  if (corners.empty()) {
    using Exact = CGAL::Exact_predicates_exact_constructions_kernel;
    const CGAL::Cartesian_converter<Kernel, Exact> to_exact;
    corners = intersection_corners<Exact>(to_exact(a), to_exact(b));
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  if (corners.empty()) {  // not expected: the exact predicate said they intersect
    for (int k = 0; k < 3; ++k)
      for (const Triangle* t : {&a, &b})
        sum += Eigen::Vector3d(t->vertex(k).x(), t->vertex(k).y(), t->vertex(k).z());
    return sum / 6.0;
  }
  for (const Eigen::Vector3d& p : corners) sum += p;
  return sum / static_cast<double>(corners.size());
}

}  // namespace

SelfIntersections self_intersections(const Eigen::Ref<const RowMatrixX3d>& x,
                                     const Eigen::Ref<const RowMatrixX3i>& cells,
                                     std::int64_t max_pairs) {
  if (max_pairs < 1 || max_pairs >= std::numeric_limits<unsigned int>::max()) {
    std::ostringstream os;
    os << "max_pairs must be >= 1 (and below 2^32 - 1), got " << max_pairs;
    detail::fail(os.str());
  }
  const Eigen::Index nv = x.rows(), nc = cells.rows();
  detail::require_valid_cells(cells, nv);
  for (Eigen::Index c = 0; c < nc; ++c)
    for (int k = 0; k < 3; ++k)
      if (!x.row(cells(c, k)).allFinite()) {
        std::ostringstream os;
        os << "vertex " << cells(c, k) << " of cell " << c << " has a non-finite coordinate";
        detail::fail(os.str());
      }

  CgalMesh mesh;
  mesh.reserve(static_cast<CgalMesh::size_type>(nv), static_cast<CgalMesh::size_type>(3 * nc / 2),
               static_cast<CgalMesh::size_type>(nc));
  std::vector<CgalMesh::Vertex_index> vertex(static_cast<std::size_t>(nv));
  for (Eigen::Index v = 0; v < nv; ++v)
    vertex[v] = mesh.add_vertex(Point(x(v, 0), x(v, 1), x(v, 2)));

  SelfIntersections result;
  // The faces to search (the non-degenerate cells); face f of the mesh is cell
  // cell_of_face[f].
  std::vector<Face> searched;
  std::vector<std::int32_t> cell_of_face;
  searched.reserve(static_cast<std::size_t>(nc));
  cell_of_face.reserve(static_cast<std::size_t>(nc));
  for (Eigen::Index c = 0; c < nc; ++c) {
    const std::int32_t a = cells(c, 0), b = cells(c, 1), d = cells(c, 2);
    const Face f = (a == b || b == d || a == d) ? CgalMesh::null_face()
                                                : mesh.add_face(vertex[a], vertex[b], vertex[d]);
    if (f == CgalMesh::null_face()) {
      std::ostringstream os;
      os << "cell " << c << " = (" << a << ", " << b << ", " << d
         << ") does not fit a halfedge structure with the cells before it (a repeated "
            "vertex, a non-manifold edge or vertex, or an orientation flip; check_surface "
            "names the problem)";
      detail::fail(os.str());
    }
    cell_of_face.push_back(static_cast<std::int32_t>(c));
    if (CGAL::collinear(point(x, a), point(x, b), point(x, d)))
      ++result.n_degenerate;
    else
      searched.push_back(f);
  }

  // One pair more than the cap: tells whether the cap cut the search short.
  std::vector<std::pair<Face, Face>> found;
  CGAL::Polygon_mesh_processing::self_intersections(
      searched, mesh, std::back_inserter(found),
      CGAL::parameters::maximum_number(static_cast<unsigned int>(max_pairs + 1)));
  if (static_cast<std::int64_t>(found.size()) > max_pairs) {
    result.complete = false;
    found.resize(static_cast<std::size_t>(max_pairs));
  }

  std::vector<std::array<std::int32_t, 2>> pairs;
  pairs.reserve(found.size());
  for (const auto& [f, g] : found) {
    const std::int32_t c0 = cell_of_face[static_cast<std::size_t>(f)];
    const std::int32_t c1 = cell_of_face[static_cast<std::size_t>(g)];
    pairs.push_back({std::min(c0, c1), std::max(c0, c1)});
  }
  std::sort(pairs.begin(), pairs.end());
  const auto n = static_cast<Eigen::Index>(pairs.size());
  result.pairs.resize(n, 2);
  result.points.resize(n, 3);
  auto triangle = [&](std::int32_t c) {
    return Triangle(point(x, cells(c, 0)), point(x, cells(c, 1)), point(x, cells(c, 2)));
  };
  for (Eigen::Index r = 0; r < n; ++r) {
    result.pairs(r, 0) = pairs[r][0];
    result.pairs(r, 1) = pairs[r][1];
    result.points.row(r) = intersection_centroid(triangle(pairs[r][0]), triangle(pairs[r][1]));
  }
  return result;
}

}  // namespace fluidsurf
