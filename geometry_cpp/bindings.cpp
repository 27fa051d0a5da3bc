// pybind11 module fluidsurf._geometry: thin bindings of fluidsurf/geometry.h, and in its
// submodule fluidsurf._geometry.assembly those of fluidsurf/cell_matrices.h (one section
// each, below).
// Arrays are checked here (dtype, shape, C-contiguity, writeability) and mapped onto the
// numpy buffers without copying; shape/dtype errors and C++ exceptions become ValueError.
// Docs, defaults and coercion live in fluidsurf/geometry.py and fluidsurf/assembly.py.
#include "fluidsurf/cell_matrices.h"
#include "fluidsurf/geometry.h"

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <new>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace py = pybind11;
using namespace fluidsurf;

namespace {

std::string describe(const py::handle& h) {
  if (!py::isinstance<py::array>(h))
    return "an object of type " + py::str(py::type::of(h).attr("__name__")).cast<std::string>();
  const auto a = py::reinterpret_borrow<py::array>(h);
  std::ostringstream os;
  os << py::str(a.dtype()).cast<std::string>() << " (";
  for (py::ssize_t d = 0; d < a.ndim(); ++d) os << (d ? ", " : "") << a.shape(d);
  os << (a.ndim() == 1 ? ",)" : ")");
  return os.str();
}

/// Checks that h is a numpy array of dtype T and shape (rows, cols) (cols = 0: 1-D;
/// rows < 0: any), C-contiguous and, if writeable, writeable. Returns it as py::array.
template <typename T>
py::array check(const py::handle& h, const char* name, const char* dtype, const char* shape,
                py::ssize_t rows, py::ssize_t cols, bool writeable) {
  bool ok = py::isinstance<py::array_t<T>>(h);
  if (ok) {
    const auto a = py::reinterpret_borrow<py::array>(h);
    ok = (cols == 0 ? a.ndim() == 1 : a.ndim() == 2 && a.shape(1) == cols) &&
         (rows < 0 || a.shape(0) == rows);
  }
  if (!ok) {
    std::ostringstream os;
    const bool vowel = dtype[0] == 'i' || dtype[0] == 'u';  // "an int32", "a float64"
    os << name << " must be "
       << (writeable ? "a writeable C-contiguous "
           : vowel   ? "an "
                     : "a ")
       << dtype << " array of shape " << shape;
    if (rows >= 0) os << " with " << rows << " rows";
    os << ", got " << describe(h);
    throw py::value_error(os.str());
  }
  auto a = py::reinterpret_borrow<py::array>(h);
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(name) + " must be C-contiguous, got a strided " +
                          describe(a) + " array");
  if (writeable && !a.writeable())
    throw py::value_error(std::string(name) + " must be writeable (it is modified in place)");
  return a;
}

template <typename M>
Eigen::Map<const M> cmap(const py::array& a) {
  return Eigen::Map<const M>(static_cast<const typename M::Scalar*>(a.data()), a.shape(0),
                             M::ColsAtCompileTime == 1 ? 1 : M::ColsAtCompileTime);
}

template <typename M>
Eigen::Map<M> wmap(py::array& a) {
  return Eigen::Map<M>(static_cast<typename M::Scalar*>(a.mutable_data()), a.shape(0),
                       M::ColsAtCompileTime == 1 ? 1 : M::ColsAtCompileTime);
}

/// A C-contiguous 2-D array of dtype T and any width (0 included), as a row-major map.
template <typename T>
Eigen::Map<const Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>> in_table(
    const py::object& o, const char* name, const char* dtype, const char* shape) {
  if (!py::isinstance<py::array_t<T>>(o) || py::reinterpret_borrow<py::array>(o).ndim() != 2)
    throw py::value_error(std::string(name) + " must be a " + dtype + " array of shape " + shape +
                          ", got " + describe(o));
  const auto a = py::reinterpret_borrow<py::array>(o);
  if (!(a.flags() & py::array::c_style))
    throw py::value_error(std::string(name) + " must be C-contiguous, got a strided " +
                          describe(a) + " array");
  return {static_cast<const T*>(a.data()), a.shape(0), a.shape(1)};
}

// Argument readers: (object, name, rows or -1). The Map views the numpy buffer, which the
// argument keeps alive for the duration of the call.
Eigen::Map<const RowMatrixX3d> in_x3(const py::object& o, const char* name, py::ssize_t rows,
                                     const char* shape = "(n_vertices, 3)") {
  return cmap<RowMatrixX3d>(check<double>(o, name, "float64", shape, rows, 3, false));
}
Eigen::Map<RowMatrixX3d> out_x3(const py::object& o, const char* name, py::ssize_t rows,
                                const char* shape = "(n_vertices, 3)") {
  auto a = check<double>(o, name, "float64", shape, rows, 3, true);
  return wmap<RowMatrixX3d>(a);
}
Eigen::Map<const RowMatrixX9d> in_x9(const py::object& o, const char* name, py::ssize_t rows) {
  return cmap<RowMatrixX9d>(check<double>(o, name, "float64", "(n_vertices, 9)", rows, 9, false));
}
Eigen::Map<RowMatrixX9d> out_x9(const py::object& o, const char* name, py::ssize_t rows) {
  auto a = check<double>(o, name, "float64", "(n_vertices, 9)", rows, 9, true);
  return wmap<RowMatrixX9d>(a);
}
Eigen::Map<const RowMatrixX20d> in_x20(const py::object& o, const char* name, py::ssize_t rows) {
  return cmap<RowMatrixX20d>(
      check<double>(o, name, "float64", "(n_vertices, 20)", rows, 20, false));
}
Eigen::Map<RowMatrixX20d> out_x20(const py::object& o, const char* name, py::ssize_t rows) {
  auto a = check<double>(o, name, "float64", "(n_vertices, 20)", rows, 20, true);
  return wmap<RowMatrixX20d>(a);
}
Eigen::Map<const VectorXd> in_vec(const py::object& o, const char* name, py::ssize_t rows) {
  return cmap<VectorXd>(check<double>(o, name, "float64", "(n_vertices,)", rows, 0, false));
}
Eigen::Map<VectorXd> out_vec(const py::object& o, const char* name, py::ssize_t rows) {
  auto a = check<double>(o, name, "float64", "(n_vertices,)", rows, 0, true);
  return wmap<VectorXd>(a);
}
Eigen::Map<const RowMatrixX3i> in_cells(const py::object& o) {
  return cmap<RowMatrixX3i>(check<std::int32_t>(o, "cells", "int32", "(n_cells, 3)", -1, 3, false));
}

}  // namespace

// -- fluidsurf._geometry.assembly: the cell loop of the fast assembly -----------------------

static void bind_assembly(py::module_ assembly) {
  assembly.def(
      "add_cell_matrices",
      [](const std::vector<std::uintptr_t>& kernels,
         const std::vector<std::vector<std::pair<py::object, int>>>& coefficients,
         const std::vector<py::object>& constants, const std::vector<py::object>& positions,
         const py::object& x, const py::object& cell_nodes, const py::object& cell_dofs,
         const py::object& values) {
        if (coefficients.size() != kernels.size() || constants.size() != kernels.size() ||
            positions.size() != kernels.size())
          throw py::value_error(
              "kernels, coefficients, constants and positions must be "
              "lists of the same length (one entry per block)");
        auto xm = in_x3(x, "x", -1, "(n_nodes, 3)");
        auto target = check<double>(values, "values", "float64", "(nnz,)", -1, 0, true);
        std::vector<CellBlock> blocks;
        for (std::size_t b = 0; b < kernels.size(); ++b) {
          std::vector<NodalCoefficient> nodal;
          for (const auto& [array, block_size] : coefficients[b])
            nodal.push_back(NodalCoefficient{in_vec(array, "coefficient values", -1), block_size});
          blocks.push_back(CellBlock{
              reinterpret_cast<CellKernel>(kernels[b]), std::move(nodal),
              in_vec(constants[b], "constants", -1),
              in_table<std::int32_t>(positions[b], "positions", "int32", "(n_cells, entries)")});
        }
        add_cell_matrices(blocks, xm, in_cells(cell_nodes), in_cells(cell_dofs),
                          wmap<VectorXd>(target));
      },
      py::arg("kernels"), py::arg("coefficients"), py::arg("constants"), py::arg("positions"),
      py::arg("x"), py::arg("cell_nodes"), py::arg("cell_dofs"), py::arg("values"),
      "values[positions_b[c, k]] += A_bc[k] for every block b and cell c (UFCx kernel "
      "addresses; coefficients: per block a list of (P1 value array, block size))");
}

// -- fluidsurf._geometry: the geometry kernels ----------------------------------------------

PYBIND11_MODULE(_geometry, m) {
  m.doc() = "fluidsurf geometry core (C++); use fluidsurf.geometry";

  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const py::builtin_exception&) {
      throw;
    } catch (const py::error_already_set&) {
      throw;
    } catch (const std::bad_alloc&) {
      throw;
    } catch (const std::exception& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::enum_<NormalWeighting>(m, "NormalWeighting", "Weighting of cell normals at a vertex")
      .value("area", NormalWeighting::area)
      .value("angle", NormalWeighting::angle);

  py::class_<Curvature>(m, "Curvature", "Per-vertex B (n, 9), H, K, ||B||^2")
      .def_readonly("shape_operator", &Curvature::shape_operator)
      .def_readonly("mean", &Curvature::mean)
      .def_readonly("gauss", &Curvature::gauss)
      .def_readonly("norm_squared", &Curvature::norm_squared);

  py::class_<MeshMeasures>(m, "MeshMeasures", "Sums/extrema over the given cells")
      .def_readonly("area", &MeshMeasures::area)
      .def_readonly("volume", &MeshMeasures::volume)
      .def_readonly("edge_length_sum", &MeshMeasures::edge_length_sum)
      .def_readonly("edge_length_max", &MeshMeasures::edge_length_max)
      .def_readonly("min_quality", &MeshMeasures::min_quality)
      .def_readonly("edge_count", &MeshMeasures::edge_count)
      .def_readonly("n_cells", &MeshMeasures::n_cells)
      .def("__repr__", [](const MeshMeasures& s) {
        std::ostringstream os;
        os << "MeshMeasures(area=" << s.area << ", volume=" << s.volume
           << ", edge_length_sum=" << s.edge_length_sum << ", edge_length_max=" << s.edge_length_max
           << ", min_quality=" << s.min_quality << ", edge_count=" << s.edge_count
           << ", n_cells=" << s.n_cells << ")";
        return os.str();
      });

  py::class_<SurfaceCheck>(m, "SurfaceCheck", "Result of check_surface")
      .def_readonly("ok", &SurfaceCheck::ok)
      .def_readonly("problem", &SurfaceCheck::problem)
      .def_readonly("message", &SurfaceCheck::message)
      .def_readonly("n_vertices_used", &SurfaceCheck::n_vertices_used)
      .def_readonly("n_unreferenced_vertices", &SurfaceCheck::n_unreferenced_vertices)
      .def_readonly("n_edges", &SurfaceCheck::n_edges)
      .def_readonly("n_cells", &SurfaceCheck::n_cells)
      .def_readonly("euler_characteristic", &SurfaceCheck::euler_characteristic)
      .def_readonly("n_components", &SurfaceCheck::n_components)
      .def_readonly("signed_volume", &SurfaceCheck::signed_volume)
      .def_readonly("inward", &SurfaceCheck::inward)
      .def("__repr__", [](const SurfaceCheck& s) {
        return "SurfaceCheck(ok=" + std::string(s.ok ? "True" : "False") + ", problem='" +
               s.problem + "', message='" + s.message + "')";
      });

  py::class_<SelfIntersections>(m, "SelfIntersections", "Result of self_intersections")
      .def_readonly("pairs", &SelfIntersections::pairs)
      .def_readonly("points", &SelfIntersections::points)
      .def_readonly("n_degenerate", &SelfIntersections::n_degenerate)
      .def_readonly("complete", &SelfIntersections::complete)
      .def("__repr__", [](const SelfIntersections& s) {
        std::ostringstream os;
        os << "SelfIntersections(" << s.pairs.rows() << " pair(s)"
           << (s.complete ? "" : ", incomplete") << ", n_degenerate=" << s.n_degenerate << ")";
        return os.str();
      });

  m.attr("MAX_COORDINATE") = kMaxCoordinate;
  m.attr("DEFAULT_MAX_INTERSECTION_PAIRS") = kDefaultMaxIntersectionPairs;

  m.def(
      "move_vertices_inplace",
      [](const py::object& x, const py::object& normal_velocity, const py::object& normals,
         double tau) {
        auto xm = out_x3(x, "x", -1);
        move_vertices_inplace(xm, in_vec(normal_velocity, "normal_velocity", xm.rows()),
                              in_x3(normals, "normals", xm.rows()), tau);
      },
      py::arg("x"), py::arg("normal_velocity"), py::arg("normals"), py::arg("tau"),
      "X <- X + tau V nu, in place");

  m.def(
      "update_normals_inplace",
      [](const py::object& normals, const py::object& gradient_sum, const py::object& mass,
         double tau) {
        auto nm = out_x3(normals, "normals", -1);
        update_normals_inplace(nm, in_x3(gradient_sum, "gradient_sum", nm.rows()),
                               in_vec(mass, "mass", nm.rows()), tau);
      },
      py::arg("normals"), py::arg("gradient_sum"), py::arg("mass"), py::arg("tau"),
      "nu <- normalise(nu - tau gradient_sum / mass), in place");

  m.def(
      "move_vertices_tangentially_inplace",
      [](const py::object& x, const py::object& mesh_velocity, double tau) {
        auto xm = out_x3(x, "x", -1);
        move_vertices_tangentially_inplace(xm, in_x3(mesh_velocity, "mesh_velocity", xm.rows()),
                                           tau);
      },
      py::arg("x"), py::arg("mesh_velocity"), py::arg("tau"), "X <- X + tau w, in place");

  m.def(
      "update_normals_ale_inplace",
      [](const py::object& normals, const py::object& gradient_sum, const py::object& mass,
         const py::object& shape_operator, const py::object& mesh_velocity, double tau) {
        auto nm = out_x3(normals, "normals", -1);
        update_normals_ale_inplace(nm, in_x3(gradient_sum, "gradient_sum", nm.rows()),
                                   in_vec(mass, "mass", nm.rows()),
                                   in_x9(shape_operator, "shape_operator", nm.rows()),
                                   in_x3(mesh_velocity, "mesh_velocity", nm.rows()), tau);
      },
      py::arg("normals"), py::arg("gradient_sum"), py::arg("mass"), py::arg("shape_operator"),
      py::arg("mesh_velocity"), py::arg("tau"),
      "nu <- normalise(nu - tau (gradient_sum / mass + B w)), in place");

  m.def(
      "tangent_frames",
      [](const py::object& normals) { return tangent_frames(in_x3(normals, "normals", -1)); },
      py::arg("normals"), "[t1 | t2] of quadric_fit_frame per vertex, (n, 6)");

  m.def(
      "tangential_motion_element_systems",
      [](const py::object& x, const py::object& cells, const py::object& frames,
         const py::object& targets, double shape_weight, const py::object& matrices,
         const py::object& rhs) {
        auto xm = in_x3(x, "x", -1);
        auto cm = in_cells(cells);
        auto fm = cmap<RowMatrixX6d>(
            check<double>(frames, "frames", "float64", "(n_vertices, 6)", xm.rows(), 6, false));
        auto matrices_array =
            check<double>(matrices, "matrices", "float64", "(n_cells, 36)", cm.rows(), 36, true);
        auto rhs_array = check<double>(rhs, "rhs", "float64", "(n_cells, 6)", cm.rows(), 6, true);
        auto mm = wmap<RowMatrixX36d>(matrices_array);
        auto rm = wmap<RowMatrixX6d>(rhs_array);
        tangential_motion_element_systems(xm, cm, fm, in_x3(targets, "targets", xm.rows()),
                                          shape_weight, mm, rm);
      },
      py::arg("x"), py::arg("cells"), py::arg("frames"), py::arg("targets"),
      py::arg("shape_weight"), py::arg("matrices"), py::arg("rhs"),
      "6 x 6 element matrices and right-hand sides of the tangential mesh motion");

  m.def(
      "accumulate_lumped_mass",
      [](const py::object& x, const py::object& cells, const py::object& mass) {
        auto xm = in_x3(x, "x", -1);
        accumulate_lumped_mass(xm, in_cells(cells), out_vec(mass, "mass", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("mass"), "mass_k += |T|/3");

  m.def(
      "accumulate_scalar_gradient",
      [](const py::object& x, const py::object& cells, const py::object& f, const py::object& out) {
        auto xm = in_x3(x, "x", -1);
        accumulate_scalar_gradient(xm, in_cells(cells), in_vec(f, "f", xm.rows()),
                                   out_x3(out, "out", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("f"), py::arg("out"), "out_k += |T|/3 grad_T f");

  m.def(
      "accumulate_vector_gradient",
      [](const py::object& x, const py::object& cells, const py::object& field,
         const py::object& out) {
        auto xm = in_x3(x, "x", -1);
        accumulate_vector_gradient(xm, in_cells(cells), in_x3(field, "field", xm.rows()),
                                   out_x9(out, "out", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("field"), py::arg("out"),
      "out_k += |T|/3 G_T (row-major 3x3 in 9 columns)");

  m.def(
      "accumulate_vertex_normals",
      [](const py::object& x, const py::object& cells, NormalWeighting w, const py::object& out) {
        auto xm = in_x3(x, "x", -1);
        accumulate_vertex_normals(xm, in_cells(cells), w, out_x3(out, "out", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("weighting"), py::arg("out"), "out_k += w n_T");

  m.attr("QUADRIC_MOMENT_COLUMNS") = kQuadricMomentColumns;
  m.attr("QUADRIC_FIT_RCOND") = kQuadricFitRcond;

  m.def(
      "accumulate_quadric_fit",
      [](const py::object& x, const py::object& cells, const py::object& provisional_normals,
         const py::object& moments) {
        auto xm = in_x3(x, "x", -1);
        accumulate_quadric_fit(xm, in_cells(cells),
                               in_x3(provisional_normals, "provisional_normals", xm.rows()),
                               out_x20(moments, "moments", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("provisional_normals"), py::arg("moments"),
      "moments_i += [upper(phi phi^T), phi h] of the 1-ring quadric fit");

  m.def(
      "fitted_normals_from_moments",
      [](const py::object& provisional_normals, const py::object& moments) {
        auto nm = in_x3(provisional_normals, "provisional_normals", -1);
        return fitted_normals_from_moments(nm, in_x20(moments, "moments", nm.rows()));
      },
      py::arg("provisional_normals"), py::arg("moments"),
      "normals of the fitted quadric graphs (plane-fit fallback)");

  m.def(
      "fitted_mean_curvatures_from_moments",
      [](const py::object& moments) {
        FittedMeanCurvatures r =
            fitted_mean_curvatures_from_moments(in_x20(moments, "moments", -1));
        return py::make_tuple(std::move(r.mean), std::move(r.fitted));
      },
      py::arg("moments"), "(H, fitted) of the fitted quadric graphs (H NaN where not fitted)");

  m.def(
      "quadric_fit_frame",
      [](const py::object& provisional_normal) {
        const auto a =
            check<double>(provisional_normal, "provisional_normal", "float64", "(3,)", 3, 0, false);
        const Eigen::Vector3d v = cmap<VectorXd>(a);
        Eigen::Vector3d t1, t2, n;
        quadric_fit_frame(v, t1, t2, n);
        RowMatrixX3d frame(3, 3);
        frame << t1.transpose(), t2.transpose(), n.transpose();
        return frame;
      },
      py::arg("provisional_normal"), "rows t1, t2, n of the deterministic frame");

  m.def(
      "normalize_rows_inplace",
      [](const py::object& v) { normalize_rows_inplace(out_x3(v, "v", -1, "(n, 3)")); },
      py::arg("v"), "normalise every row, in place");

  m.def(
      "curvature_from_gradient",
      [](const py::object& normals, const py::object& gradient_sum, const py::object& mass) {
        auto nm = in_x3(normals, "normals", -1);
        return curvature_from_gradient(nm, in_x9(gradient_sum, "gradient_sum", nm.rows()),
                                       in_vec(mass, "mass", nm.rows()));
      },
      py::arg("normals"), py::arg("gradient_sum"), py::arg("mass"),
      "B = -P sym(gradient_sum/mass) P, H, K, ||B||^2");

  m.def(
      "lumped_mass",
      [](const py::object& x, const py::object& cells) {
        return lumped_mass(in_x3(x, "x", -1), in_cells(cells));
      },
      py::arg("x"), py::arg("cells"), "lumped P1 mass per vertex");

  m.def(
      "recover_scalar_gradient",
      [](const py::object& x, const py::object& cells, const py::object& f) {
        auto xm = in_x3(x, "x", -1);
        return recover_scalar_gradient(xm, in_cells(cells), in_vec(f, "f", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("f"), "lumped L2 projection of grad_S f");

  m.def(
      "vertex_normals",
      [](const py::object& x, const py::object& cells, NormalWeighting w) {
        return vertex_normals(in_x3(x, "x", -1), in_cells(cells), w);
      },
      py::arg("x"), py::arg("cells"), py::arg("weighting"), "unit vertex normals");

  m.def(
      "fitted_vertex_normals",
      [](const py::object& x, const py::object& cells, int passes) {
        return fitted_vertex_normals(in_x3(x, "x", -1), in_cells(cells), passes);
      },
      py::arg("x"), py::arg("cells"), py::arg("passes"),
      "angle-weighted start, then `passes` quadric-fit passes");

  m.def(
      "curvature",
      [](const py::object& x, const py::object& cells, const py::object& normals) {
        auto xm = in_x3(x, "x", -1);
        return curvature(xm, in_cells(cells), in_x3(normals, "normals", xm.rows()));
      },
      py::arg("x"), py::arg("cells"), py::arg("normals"), "curvature from B = -grad_S nu");

  m.def(
      "measure_mesh",
      [](const py::object& x, const py::object& cells) {
        return measure_mesh(in_x3(x, "x", -1), in_cells(cells));
      },
      py::arg("x"), py::arg("cells"), "area, volume, edge and quality statistics");

  m.def(
      "triangle_qualities",
      [](const py::object& x, const py::object& cells) {
        return triangle_qualities(in_x3(x, "x", -1), in_cells(cells));
      },
      py::arg("x"), py::arg("cells"), "4 sqrt(3) |T| / sum l^2 per cell");

  m.def(
      "check_surface",
      [](const py::object& x, const py::object& cells) {
        return check_surface(in_x3(x, "x", -1), in_cells(cells));
      },
      py::arg("x"), py::arg("cells"), "validate a closed oriented surface");

  m.def(
      "self_intersections",
      [](const py::object& x, const py::object& cells, std::int64_t max_pairs) {
        return self_intersections(in_x3(x, "x", -1), in_cells(cells), max_pairs);
      },
      py::arg("x"), py::arg("cells"), py::arg("max_pairs") = kDefaultMaxIntersectionPairs,
      "intersecting cell pairs (CGAL), at most max_pairs of them");

  // The FE assembly's cell loop (fluidsurf/cell_matrices.h): a section and a submodule of
  // its own, fluidsurf._geometry.assembly, wrapped by fluidsurf/assembly.py.
  bind_assembly(m.def_submodule(
      "assembly", "fluidsurf assembly core (C++): the cell loop; use fluidsurf.assembly"));
}
