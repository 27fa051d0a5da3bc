// Quadric (height-function) fitted vertex normals and mean curvatures; conventions and
// formulas in geometry.h.
#include "fluidsurf/geometry.h"

#include "internal.h"

#include <Eigen/Dense>

#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace fluidsurf {
namespace {

using namespace detail;  // fail, require_rows, require_valid_cells, Vec3 (internal.h)

/// Throws unless provisional_normals row i has a positive finite norm.
void require_normal(const Eigen::Ref<const RowMatrixX3d>& normals, Eigen::Index i) {
  const double norm = normals.row(i).norm();
  if (!(norm > 0.0) || !std::isfinite(norm)) {
    std::ostringstream os;
    os << "provisional_normals row " << i << " = (" << normals(i, 0) << ", " << normals(i, 1)
       << ", " << normals(i, 2) << ") has norm " << norm << " and cannot be normalised";
    fail(os.str());
  }
}

/// Column of entry (a, b), a <= b, of the packed upper triangle (row-major).
constexpr int packed(int a, int b) { return a * 5 - a * (a - 1) / 2 + (b - a); }
static_assert(packed(0, 4) == 4 && packed(1, 1) == 5 && packed(4, 4) == 14, "packing");

/// Solves the symmetric system m c = r after the diagonal equilibration S = diag(m)^(-1/2).
/// Returns false (c untouched) if a diagonal entry is not positive/finite or the
/// equilibrated matrix has lambda_min <= kQuadricFitRcond * lambda_max.
///
/// A Cholesky factor L of the equilibrated matrix a (unit diagonal) bounds that ratio
/// without its eigenvalues: 1 <= lambda_max <= trace(a) = N and, with
/// t = trace(a^-1) = ||L^-1||_F^2, 1/t <= lambda_min <= N/t. Where the bounds decide the
/// test (by a factor 2 to spare the rounding of both ways), the factor also solves; only
/// a system within a factor 2N^2 of the threshold, or one the factorisation refuses, is
/// decided and solved by the eigen-decomposition (counted in *eigen_count if given).
template <int N>
bool solve_equilibrated(const Eigen::Matrix<double, N, N>& m, const Eigen::Matrix<double, N, 1>& r,
                        Eigen::Matrix<double, N, 1>& c, Eigen::Index* eigen_count) {
  using Vec = Eigen::Matrix<double, N, 1>;
  using Mat = Eigen::Matrix<double, N, N>;
  Vec s;
  for (int k = 0; k < N; ++k) {
    const double d = m(k, k);
    if (!(d > 0.0) || !std::isfinite(d)) return false;
    s[k] = 1.0 / std::sqrt(d);
  }
  const Mat a = s.asDiagonal() * m * s.asDiagonal();
  const Eigen::LLT<Mat> llt(a);
  if (llt.info() == Eigen::Success) {
    const Mat l_inverse = llt.matrixL().solve(Mat::Identity());
    const double t = l_inverse.squaredNorm();  // trace(a^-1)
    if (std::isfinite(t) && t > 0.0) {
      if (N / t < 0.5 * kQuadricFitRcond) return false;  // lambda_min / lambda_max <= N / t
      if (1.0 / (N * t) > 2.0 * kQuadricFitRcond) {      // ... >= 1 / (N t)
        const Vec out = s.cwiseProduct(llt.solve(s.cwiseProduct(r)));
        if (!out.allFinite()) return false;
        c = out;
        return true;
      }
    }
  }
  if (eigen_count != nullptr) ++*eigen_count;
  const Eigen::SelfAdjointEigenSolver<Mat> eig(a);
  if (eig.info() != Eigen::Success) return false;
  const Vec lambda = eig.eigenvalues();  // ascending
  if (!(lambda[0] > kQuadricFitRcond * lambda[N - 1])) return false;
  const Vec y = eig.eigenvectors() *
                ((eig.eigenvectors().transpose() * s.cwiseProduct(r)).cwiseQuotient(lambda));
  const Vec out = s.cwiseProduct(y);
  if (!out.allFinite()) return false;
  c = out;
  return true;
}

using Mat5 = Eigen::Matrix<double, 5, 5>;
using Vec5 = Eigen::Matrix<double, 5, 1>;

/// The per-vertex solve of the quadric fit, shared by fitted_normals_from_moments and
/// fitted_mean_curvatures_from_moments so that both decide "determined" alike: unpacks row
/// i of the summed moments into the 5 x 5 system (m, r) (kept for the plane fallback) and
/// solves it by solve_equilibrated<5>. True with coef = [a, b, c, d, e] of
/// h = a u^2 + b u w + c w^2 + d u + e w if the fit is determined; false (coef untouched)
/// otherwise.
bool solve_quadric_fit(const Eigen::Ref<const RowMatrixX20d>& moments, Eigen::Index i, Mat5& m,
                       Vec5& r, Vec5& coef, Eigen::Index* eigen_count) {
  for (int a = 0; a < 5; ++a) {
    for (int b = a; b < 5; ++b) m(a, b) = m(b, a) = moments(i, packed(a, b));
    r[a] = moments(i, 15 + a);
  }
  return solve_equilibrated<5>(m, r, coef, eigen_count);
}

}  // namespace

void quadric_fit_frame(const Eigen::Vector3d& provisional_normal, Eigen::Vector3d& t1,
                       Eigen::Vector3d& t2, Eigen::Vector3d& n) {
  const double norm = provisional_normal.norm();
  if (!(norm > 0.0) || !std::isfinite(norm)) {
    std::ostringstream os;
    os << "provisional normal (" << provisional_normal[0] << ", " << provisional_normal[1] << ", "
       << provisional_normal[2] << ") has norm " << norm << " and cannot be normalised";
    fail(os.str());
  }
  n = provisional_normal / norm;
  int k = 0;
  for (int a = 1; a < 3; ++a)
    if (std::abs(n[a]) < std::abs(n[k])) k = a;
  t1 = Vec3::Unit(k).cross(n).normalized();  // |e_k x n| >= sqrt(2/3)
  t2 = n.cross(t1);
}

void accumulate_quadric_fit(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells,
                            const Eigen::Ref<const RowMatrixX3d>& provisional_normals,
                            Eigen::Ref<RowMatrixX20d> moments) {
  const Eigen::Index n_vertices = x.rows();
  require_rows(provisional_normals.rows(), n_vertices, "provisional_normals", "(n_vertices, 3)");
  require_rows(moments.rows(), n_vertices, "moments", "(n_vertices, 20)");
  require_valid_cells(cells, n_vertices);
  // Frames of the vertices of the given cells; all validated before anything is added.
  std::vector<Vec3> t1(static_cast<std::size_t>(n_vertices)), t2(t1.size()), nn(t1.size());
  std::vector<char> have(t1.size(), 0);
  for (Eigen::Index c = 0; c < cells.rows(); ++c)
    for (int k = 0; k < 3; ++k) {
      const auto i = static_cast<std::size_t>(cells(c, k));
      if (have[i]) continue;
      require_normal(provisional_normals, cells(c, k));
      quadric_fit_frame(provisional_normals.row(cells(c, k)).transpose(), t1[i], t2[i], nn[i]);
      have[i] = 1;
    }
  for (Eigen::Index c = 0; c < cells.rows(); ++c)
    for (int k = 0; k < 3; ++k) {
      const std::int32_t vi = cells(c, k);
      const auto i = static_cast<std::size_t>(vi);
      for (int m = 1; m < 3; ++m) {
        const Vec3 d = (x.row(cells(c, (k + m) % 3)) - x.row(vi)).transpose();
        const double u = d.dot(t1[i]), w = d.dot(t2[i]), h = d.dot(nn[i]);
        const double phi[5] = {u * u, u * w, w * w, u, w};
        for (int a = 0; a < 5; ++a) {
          for (int b = a; b < 5; ++b) moments(vi, packed(a, b)) += phi[a] * phi[b];
          moments(vi, 15 + a) += phi[a] * h;
        }
      }
    }
}

RowMatrixX3d fitted_normals_from_moments(const Eigen::Ref<const RowMatrixX3d>& provisional_normals,
                                         const Eigen::Ref<const RowMatrixX20d>& moments,
                                         Eigen::Index* eigen_decompositions) {
  const Eigen::Index n_vertices = provisional_normals.rows();
  require_rows(moments.rows(), n_vertices, "moments", "(n_vertices, 20)");
  using Mat2 = Eigen::Matrix2d;
  using Vec2 = Eigen::Vector2d;
  RowMatrixX3d out(n_vertices, 3);
  if (eigen_decompositions != nullptr) *eigen_decompositions = 0;
  for (Eigen::Index i = 0; i < n_vertices; ++i) {
    require_normal(provisional_normals, i);
    Vec3 t1, t2, n;
    quadric_fit_frame(provisional_normals.row(i).transpose(), t1, t2, n);
    Mat5 m;
    Vec5 r, coef;
    double slope_u = 0.0, slope_w = 0.0;
    if (solve_quadric_fit(moments, i, m, r, coef, eigen_decompositions)) {
      slope_u = coef[3];
      slope_w = coef[4];
    } else {
      const Mat2 m2 = m.bottomRightCorner<2, 2>();
      const Vec2 r2 = r.tail<2>();
      Vec2 c2;
      if (solve_equilibrated<2>(m2, r2, c2, eigen_decompositions)) {
        slope_u = c2[0];
        slope_w = c2[1];
      }
    }
    Vec3 nu = n - slope_u * t1 - slope_w * t2;  // |nu| >= 1: never zero
    out.row(i) = nu.normalized().transpose();
  }
  return out;
}

FittedMeanCurvatures fitted_mean_curvatures_from_moments(
    const Eigen::Ref<const RowMatrixX20d>& moments, Eigen::Index* eigen_decompositions) {
  const Eigen::Index n_vertices = moments.rows();
  FittedMeanCurvatures out;
  out.mean.resize(n_vertices);
  out.fitted.resize(n_vertices);
  if (eigen_decompositions != nullptr) *eigen_decompositions = 0;
  for (Eigen::Index i = 0; i < n_vertices; ++i) {
    Mat5 m;
    Vec5 r, c;
    out.fitted[i] = solve_quadric_fit(moments, i, m, r, c, eigen_decompositions);
    if (!out.fitted[i]) {
      out.mean[i] = std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    // tr B at u = w = 0 of the graph h: h_uu = 2a, h_uw = b, h_ww = 2c, h_u = d, h_w = e.
    const double d = c[3], e = c[4], g = 1.0 + d * d + e * e;
    out.mean[i] = ((1.0 + e * e) * 2.0 * c[0] - 2.0 * d * e * c[1] + (1.0 + d * d) * 2.0 * c[2]) /
                  (g * std::sqrt(g));
  }
  return out;
}

RowMatrixX3d fitted_vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                                   const Eigen::Ref<const RowMatrixX3i>& cells, int passes) {
  if (passes < 0) {
    std::ostringstream os;
    os << "passes must be >= 0, got " << passes;
    fail(os.str());
  }
  RowMatrixX3d normals = vertex_normals(x, cells, NormalWeighting::angle);
  RowMatrixX20d moments(x.rows(), kQuadricMomentColumns);
  for (int p = 0; p < passes; ++p) {
    moments.setZero();
    accumulate_quadric_fit(x, cells, normals, moments);
    normals = fitted_normals_from_moments(normals, moments);
  }
  return normals;
}

}  // namespace fluidsurf
