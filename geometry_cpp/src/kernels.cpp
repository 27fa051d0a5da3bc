// P1 kernels of the fluidsurf geometry core; conventions and formulas in geometry.h.
#include "fluidsurf/geometry.h"

#include "internal.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace fluidsurf {
namespace {

using namespace detail;  // fail, require_rows, require_valid_cells, Vec3 (internal.h)

void require_positive_mass(const Eigen::Ref<const VectorXd>& mass, Eigen::Index i) {
  const double m = mass[i];
  if (!(m > 0.0) || !std::isfinite(m)) {
    std::ostringstream os;
    os << "mass[" << i << "] = " << m
       << " is not positive and finite (vertex in no cell, or ghost sum missing?)";
    fail(os.str());
  }
}

/// Throws unless the row has a positive finite norm.
void require_normalisable(const Eigen::RowVector3d& row, Eigen::Index i) {
  const double norm = row.norm();
  if (!(norm > 0.0) || !std::isfinite(norm)) {
    std::ostringstream os;
    os << "row " << i << " = (" << row[0] << ", " << row[1] << ", " << row[2] << ") has norm "
       << norm << " and cannot be normalised";
    fail(os.str());
  }
}

/// Corner positions of cell c.
struct Tri {
  Vec3 p[3];
};

Tri corners(const Eigen::Ref<const RowMatrixX3d>& x, const Eigen::Ref<const RowMatrixX3i>& cells,
            Eigen::Index c) {
  Tri t;
  for (int k = 0; k < 3; ++k) t.p[k] = x.row(cells(c, k)).transpose();
  return t;
}

/// Gradients of the three P1 basis functions on the flat triangle, and its area.
/// grad phi_k = n_T x (p_{k+2} - p_{k+1}) / (2 |T|). Returns false if |T| == 0.
bool basis_gradients(const Tri& t, Vec3 grad[3], double& area) {
  const Vec3 n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
  const double twice_area = n.norm();
  area = 0.5 * twice_area;
  if (!(twice_area > 0.0)) return false;
  const Vec3 scaled = n / (twice_area * twice_area);  // n_T / (2|T|)
  for (int k = 0; k < 3; ++k) grad[k] = scaled.cross(t.p[(k + 2) % 3] - t.p[(k + 1) % 3]);
  return true;
}

double triangle_area(const Tri& t) { return 0.5 * (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]).norm(); }

double quality_of(const Tri& t) {
  const double s = (t.p[1] - t.p[0]).squaredNorm() + (t.p[2] - t.p[1]).squaredNorm() +
                   (t.p[0] - t.p[2]).squaredNorm();
  if (!(s > 0.0)) return 0.0;
  return 4.0 * std::sqrt(3.0) * triangle_area(t) / s;
}

}  // namespace

void move_vertices_inplace(Eigen::Ref<RowMatrixX3d> x,
                           const Eigen::Ref<const VectorXd>& normal_velocity,
                           const Eigen::Ref<const RowMatrixX3d>& normals, double tau) {
  require_rows(normal_velocity.size(), x.rows(), "normal_velocity", "(n_vertices,)");
  require_rows(normals.rows(), x.rows(), "normals", "(n_vertices, 3)");
  for (Eigen::Index i = 0; i < x.rows(); ++i)
    x.row(i) += (tau * normal_velocity[i]) * normals.row(i);
}

void update_normals_inplace(Eigen::Ref<RowMatrixX3d> normals,
                            const Eigen::Ref<const RowMatrixX3d>& gradient_sum,
                            const Eigen::Ref<const VectorXd>& mass, double tau) {
  require_rows(gradient_sum.rows(), normals.rows(), "gradient_sum", "(n_vertices, 3)");
  require_rows(mass.size(), normals.rows(), "mass", "(n_vertices,)");
  // Validate everything first so that a failure leaves `normals` untouched.
  for (Eigen::Index i = 0; i < normals.rows(); ++i) {
    require_positive_mass(mass, i);
    require_normalisable(normals.row(i) - (tau / mass[i]) * gradient_sum.row(i), i);
  }
  for (Eigen::Index i = 0; i < normals.rows(); ++i) {
    normals.row(i) -= (tau / mass[i]) * gradient_sum.row(i);
    normals.row(i).normalize();
  }
}

void move_vertices_tangentially_inplace(Eigen::Ref<RowMatrixX3d> x,
                                        const Eigen::Ref<const RowMatrixX3d>& mesh_velocity,
                                        double tau) {
  require_rows(mesh_velocity.rows(), x.rows(), "mesh_velocity", "(n_vertices, 3)");
  x += tau * mesh_velocity;
}

void update_normals_ale_inplace(Eigen::Ref<RowMatrixX3d> normals,
                                const Eigen::Ref<const RowMatrixX3d>& gradient_sum,
                                const Eigen::Ref<const VectorXd>& mass,
                                const Eigen::Ref<const RowMatrixX9d>& shape_operator,
                                const Eigen::Ref<const RowMatrixX3d>& mesh_velocity, double tau) {
  const Eigen::Index n = normals.rows();
  require_rows(gradient_sum.rows(), n, "gradient_sum", "(n_vertices, 3)");
  require_rows(mass.size(), n, "mass", "(n_vertices,)");
  require_rows(shape_operator.rows(), n, "shape_operator", "(n_vertices, 9)");
  require_rows(mesh_velocity.rows(), n, "mesh_velocity", "(n_vertices, 3)");
  auto rate = [&](Eigen::Index i) -> Eigen::RowVector3d {
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> B(
        shape_operator.row(i).data());
    return gradient_sum.row(i) / mass[i] + (B * mesh_velocity.row(i).transpose()).transpose();
  };
  for (Eigen::Index i = 0; i < n; ++i) {
    require_positive_mass(mass, i);
    require_normalisable(normals.row(i) - tau * rate(i), i);
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    normals.row(i) -= tau * rate(i);
    normals.row(i).normalize();
  }
}

RowMatrixX6d tangent_frames(const Eigen::Ref<const RowMatrixX3d>& normals) {
  RowMatrixX6d frames(normals.rows(), 6);
  Vec3 t1, t2, n;
  for (Eigen::Index i = 0; i < normals.rows(); ++i) {
    const Eigen::RowVector3d row = normals.row(i);
    require_normalisable(row, i);
    quadric_fit_frame(row.transpose(), t1, t2, n);
    frames.row(i) << t1.transpose(), t2.transpose();
  }
  return frames;
}

void tangential_motion_element_systems(const Eigen::Ref<const RowMatrixX3d>& x,
                                       const Eigen::Ref<const RowMatrixX3i>& cells,
                                       const Eigen::Ref<const RowMatrixX6d>& frames,
                                       const Eigen::Ref<const RowMatrixX3d>& targets,
                                       double shape_weight, Eigen::Ref<RowMatrixX36d> matrices,
                                       Eigen::Ref<RowMatrixX6d> rhs) {
  require_rows(frames.rows(), x.rows(), "frames", "(n_vertices, 6)");
  require_rows(targets.rows(), x.rows(), "targets", "(n_vertices, 3)");
  require_rows(matrices.rows(), cells.rows(), "matrices", "(n_cells, 36)");
  require_rows(rhs.rows(), cells.rows(), "rhs", "(n_cells, 6)");
  require_valid_cells(cells, x.rows());
  if (!(shape_weight >= 0.0) || !std::isfinite(shape_weight)) {
    std::ostringstream os;
    os << "shape_weight = " << shape_weight << " must be finite and >= 0";
    fail(os.str());
  }
  // Stiffness of the equilateral reference triangle: |Q| grad phi_a . grad phi_b.
  const double equilateral_diagonal = 1.0 / std::sqrt(3.0);
  const double equilateral_off_diagonal = -0.5 / std::sqrt(3.0);
  Vec3 grad[3];
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    double area = 0.0;
    const bool flat = !basis_gradients(corners(x, cells, c), grad, area);
    Eigen::Matrix<double, 3, 2> F[3];
    for (int a = 0; a < 3; ++a) {
      const auto f = frames.row(cells(c, a));
      F[a].col(0) = f.head<3>().transpose();
      F[a].col(1) = f.tail<3>().transpose();
    }
    rhs.row(c).setZero();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        const double k = (flat ? 0.0 : area * grad[a].dot(grad[b])) +
                         shape_weight * (a == b ? equilateral_diagonal : equilateral_off_diagonal);
        const Eigen::Matrix2d block = k * F[a].transpose() * F[b];
        const Eigen::Vector2d load = -k * F[a].transpose() * targets.row(cells(c, b)).transpose();
        for (int alpha = 0; alpha < 2; ++alpha) {
          rhs(c, 2 * a + alpha) += load[alpha];
          for (int beta = 0; beta < 2; ++beta)
            matrices(c, 6 * (2 * a + alpha) + 2 * b + beta) = block(alpha, beta);
        }
      }
  }
}

void accumulate_lumped_mass(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells,
                            Eigen::Ref<VectorXd> mass) {
  require_rows(mass.size(), x.rows(), "mass", "(n_vertices,)");
  require_valid_cells(cells, x.rows());
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    const double third = triangle_area(corners(x, cells, c)) / 3.0;
    for (int k = 0; k < 3; ++k) mass[cells(c, k)] += third;
  }
}

void accumulate_scalar_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                const Eigen::Ref<const RowMatrixX3i>& cells,
                                const Eigen::Ref<const VectorXd>& f, Eigen::Ref<RowMatrixX3d> out) {
  require_rows(f.size(), x.rows(), "f", "(n_vertices,)");
  require_rows(out.rows(), x.rows(), "out", "(n_vertices, 3)");
  require_valid_cells(cells, x.rows());
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    Vec3 grad[3];
    double area = 0.0;
    if (!basis_gradients(corners(x, cells, c), grad, area)) continue;
    Vec3 g = Vec3::Zero();
    for (int k = 0; k < 3; ++k) g += f[cells(c, k)] * grad[k];
    g *= area / 3.0;
    for (int k = 0; k < 3; ++k) out.row(cells(c, k)) += g.transpose();
  }
}

void accumulate_vector_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                const Eigen::Ref<const RowMatrixX3i>& cells,
                                const Eigen::Ref<const RowMatrixX3d>& field,
                                Eigen::Ref<RowMatrixX9d> out) {
  require_rows(field.rows(), x.rows(), "field", "(n_vertices, 3)");
  require_rows(out.rows(), x.rows(), "out", "(n_vertices, 9)");
  require_valid_cells(cells, x.rows());
  using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    Vec3 grad[3];
    double area = 0.0;
    if (!basis_gradients(corners(x, cells, c), grad, area)) continue;
    RowMat3 g = RowMat3::Zero();  // g(i, j) = sum_k field_k,i * dphi_k/dx_j
    for (int k = 0; k < 3; ++k) g += field.row(cells(c, k)).transpose() * grad[k].transpose();
    g *= area / 3.0;
    const Eigen::Map<const Eigen::Matrix<double, 1, 9>> flat(g.data());
    for (int k = 0; k < 3; ++k) out.row(cells(c, k)) += flat;
  }
}

void accumulate_vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                               const Eigen::Ref<const RowMatrixX3i>& cells,
                               NormalWeighting weighting, Eigen::Ref<RowMatrixX3d> out) {
  require_rows(out.rows(), x.rows(), "out", "(n_vertices, 3)");
  require_valid_cells(cells, x.rows());
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    const Tri t = corners(x, cells, c);
    const Vec3 n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
    const double twice_area = n.norm();
    if (!(twice_area > 0.0)) continue;
    const Vec3 unit = n / twice_area;
    for (int k = 0; k < 3; ++k) {
      double w;
      if (weighting == NormalWeighting::area) {
        w = 0.5 * twice_area;
      } else {
        const Vec3 a = t.p[(k + 1) % 3] - t.p[k];
        const Vec3 b = t.p[(k + 2) % 3] - t.p[k];
        w = std::atan2(a.cross(b).norm(), a.dot(b));  // interior angle in [0, pi]
      }
      out.row(cells(c, k)) += w * unit.transpose();
    }
  }
}

void normalize_rows_inplace(Eigen::Ref<RowMatrixX3d> v) {
  // Validate every row first so that a failure leaves `v` untouched.
  for (Eigen::Index i = 0; i < v.rows(); ++i) require_normalisable(v.row(i), i);
  for (Eigen::Index i = 0; i < v.rows(); ++i) v.row(i).normalize();
}

Curvature curvature_from_gradient(const Eigen::Ref<const RowMatrixX3d>& normals,
                                  const Eigen::Ref<const RowMatrixX9d>& gradient_sum,
                                  const Eigen::Ref<const VectorXd>& mass) {
  const Eigen::Index n = normals.rows();
  require_rows(gradient_sum.rows(), n, "gradient_sum", "(n_vertices, 9)");
  require_rows(mass.size(), n, "mass", "(n_vertices,)");
  using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  Curvature out;
  out.shape_operator.resize(n, 9);
  out.mean.resize(n);
  out.gauss.resize(n);
  out.norm_squared.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    require_positive_mass(mass, i);
    const Eigen::Map<const RowMat3> gsum(gradient_sum.row(i).data());
    const RowMat3 g = gsum / mass[i];
    const Vec3 nu = normals.row(i).transpose();
    const RowMat3 p = RowMat3::Identity() - nu * nu.transpose();
    const RowMat3 b = -p * (0.5 * (g + g.transpose())) * p;
    const double h = b.trace();
    const double bb = b.squaredNorm();
    Eigen::Map<RowMat3>(out.shape_operator.row(i).data()) = b;
    out.mean[i] = h;
    out.norm_squared[i] = bb;
    out.gauss[i] = 0.5 * (h * h - bb);
  }
  return out;
}

VectorXd lumped_mass(const Eigen::Ref<const RowMatrixX3d>& x,
                     const Eigen::Ref<const RowMatrixX3i>& cells) {
  VectorXd mass = VectorXd::Zero(x.rows());
  accumulate_lumped_mass(x, cells, mass);
  return mass;
}

RowMatrixX3d recover_scalar_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                     const Eigen::Ref<const RowMatrixX3i>& cells,
                                     const Eigen::Ref<const VectorXd>& f) {
  const VectorXd mass = lumped_mass(x, cells);
  RowMatrixX3d out = RowMatrixX3d::Zero(x.rows(), 3);
  accumulate_scalar_gradient(x, cells, f, out);
  for (Eigen::Index i = 0; i < x.rows(); ++i) {
    require_positive_mass(mass, i);
    out.row(i) /= mass[i];
  }
  return out;
}

RowMatrixX3d vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells,
                            NormalWeighting weighting) {
  RowMatrixX3d out = RowMatrixX3d::Zero(x.rows(), 3);
  accumulate_vertex_normals(x, cells, weighting, out);
  normalize_rows_inplace(out);
  return out;
}

Curvature curvature(const Eigen::Ref<const RowMatrixX3d>& x,
                    const Eigen::Ref<const RowMatrixX3i>& cells,
                    const Eigen::Ref<const RowMatrixX3d>& normals) {
  require_rows(normals.rows(), x.rows(), "normals", "(n_vertices, 3)");
  const VectorXd mass = lumped_mass(x, cells);
  RowMatrixX9d gsum = RowMatrixX9d::Zero(x.rows(), 9);
  accumulate_vector_gradient(x, cells, normals, gsum);
  return curvature_from_gradient(normals, gsum, mass);
}

MeshMeasures measure_mesh(const Eigen::Ref<const RowMatrixX3d>& x,
                          const Eigen::Ref<const RowMatrixX3i>& cells) {
  require_valid_cells(cells, x.rows());
  MeshMeasures m;
  m.min_quality = std::numeric_limits<double>::infinity();
  m.n_cells = cells.rows();
  m.edge_count = 3 * m.n_cells;
  for (Eigen::Index c = 0; c < cells.rows(); ++c) {
    const Tri t = corners(x, cells, c);
    m.area += triangle_area(t);
    m.volume += t.p[0].dot(t.p[1].cross(t.p[2])) / 6.0;
    for (int k = 0; k < 3; ++k) {
      const double l = (t.p[(k + 1) % 3] - t.p[k]).norm();
      m.edge_length_sum += l;
      m.edge_length_max = std::max(m.edge_length_max, l);
    }
    m.min_quality = std::min(m.min_quality, quality_of(t));
  }
  return m;
}

VectorXd triangle_qualities(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells) {
  require_valid_cells(cells, x.rows());
  VectorXd q(cells.rows());
  for (Eigen::Index c = 0; c < cells.rows(); ++c) q[c] = quality_of(corners(x, cells, c));
  return q;
}

}  // namespace fluidsurf
