// fluidsurf geometry core: P1 kernels on closed oriented triangulated surfaces in R^3.
//
// Conventions (shared by every function below)
// --------------------------------------------
//  * x      : vertex coordinates, shape (n_vertices, 3), float64, row-major.
//  * cells  : triangles, shape (n_cells, 3), int32, row-major; vertex indices into x.
//             The vertex order of a cell fixes its orientation (right-hand rule):
//             n_T = (x1 - x0) x (x2 - x0) / |(x1 - x0) x (x2 - x0)|.
//  * Per-vertex fields: scalars shape (n_vertices,), vectors shape (n_vertices, 3),
//    3x3 tensors shape (n_vertices, 9), row-major, entry (i, j) at column 3 i + j.
//  * nu is the outward unit normal. Shape operator B = -grad_S nu (symmetric,
//    tangential), mean curvature H = tr B, Gauss curvature K = (H^2 - B:B) / 2,
//    ||B||^2 = B:B. Unit sphere with outward nu: B = -P (P = I - nu nu^T), H = -2,
//    K = 1; sphere of radius R: H = -2/R, K = 1/R^2.
//  * |T| is the area of the flat triangle T, grad_T the (constant, tangential) gradient
//    of the P1 interpolant on T.
//
// Distributed meshes (MPI)
// ------------------------
// Every vertex-recovery operation is split into
//   (a) an accumulate_* function that ADDS per-cell contributions of the given cells into
//       caller-provided, caller-zeroed vertex arrays. On a distributed mesh each rank
//       passes only the cells it owns and then sums the ghost-vertex entries across
//       ranks (e.g. a dolfinx scatter_reverse with add), and
//   (b) a per-vertex finish function (normalize_rows_inplace, update_normals_inplace,
//       curvature_from_gradient, fitted_normals_from_moments,
//       fitted_mean_curvatures_from_moments, or the division out_i / mass_i),
// so the result is independent of the partition. Serial conveniences do both.
// Reductions (measure_mesh) return sums / max / min over the given cells only, so that
// the caller can MPI-reduce them.
//
// Errors: size mismatches, cell indices outside [0, n_vertices), zero or non-finite
// norms and non-positive masses throw std::invalid_argument with a message naming the
// offending argument / row / cell.
//
// Formula sources: lumped mass and P1 gradients are the standard P1 surface FEM of
// Dziuk & Elliott, "Finite element methods for surface PDEs", Acta Numerica 22 (2013);
// the quadric (height-function, 2-jet) normal fit follows the osculating-jet fitting of
// Cazals & Pouget, "Estimating differential quantities using polynomial fitting of
// osculating jets", Comput. Aided Geom. Design 22 (2005) (a degree-2 least-squares jet
// gives the normal to O(h^2)), whereas weighted-average vertex normals are only O(h) on
// general meshes (Meek & Walton, Comput. Aided Geom. Design 17 (2000));
// the normal update and the curvature recovery nu -> B = -grad_S nu are the lumped-
// projection steps of the scheme of Reuther, Nitschke & Voigt, "A numerical approach
// for fluid deformable surfaces", J. Fluid Mech. (2020), Sec. 3.1: X^m = X^{m-1} + tau V nu,
// nu^m = nu^{m-1} - tau grad_S V^{m-1}, B^m = -grad_S nu^m.
// Vertex normal weightings: area (Gouraud-style) and angle (Thuermer & Wuethrich 1998),
// as in libigl per_vertex_normals.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <string>

namespace fluidsurf {

/// Vertex coordinates / vector fields: shape (n, 3), row-major.
using RowMatrixX3d = Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// Triangles: shape (n_cells, 3), int32, row-major.
using RowMatrixX3i = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 3, Eigen::RowMajor>;
/// Per-vertex 3x3 tensors: shape (n, 9), row-major, entry (i, j) at column 3 i + j.
using RowMatrixX9d = Eigen::Matrix<double, Eigen::Dynamic, 9, Eigen::RowMajor>;
/// Per-vertex quadric-fit moments: shape (n, 20), row-major; layout in accumulate_quadric_fit.
using RowMatrixX20d = Eigen::Matrix<double, Eigen::Dynamic, 20, Eigen::RowMajor>;
/// Per-vertex tangent frames [t1 | t2]: shape (n, 6), row-major.
using RowMatrixX6d = Eigen::Matrix<double, Eigen::Dynamic, 6, Eigen::RowMajor>;
/// Per-cell 6 x 6 element matrices, row-major: shape (n_cells, 36).
using RowMatrixX36d = Eigen::Matrix<double, Eigen::Dynamic, 36, Eigen::RowMajor>;
using Eigen::VectorXd;

// ---------------------------------------------------------------------------------------
// Mesh motion and normal update
// ---------------------------------------------------------------------------------------

/// Moves the vertices along the normal: X_i <- X_i + tau * V_i * nu_i (in place).
///
/// @param[in,out] x  vertex coordinates, shape (n_vertices, 3), row-major.
/// @param[in] normal_velocity  V, shape (n_vertices,).
/// @param[in] normals  nu (outward unit normals), shape (n_vertices, 3), row-major.
/// @param[in] tau  time step.
void move_vertices_inplace(Eigen::Ref<RowMatrixX3d> x,
                           const Eigen::Ref<const VectorXd>& normal_velocity,
                           const Eigen::Ref<const RowMatrixX3d>& normals, double tau);

/// Finish of the normal update (paper step 2, nu^m = nu^{m-1} - tau grad_S V^{m-1}):
/// nu_i <- normalise(nu_i - tau * gradient_sum_i / mass_i), in place.
///
/// @param[in,out] normals  nu, shape (n_vertices, 3), row-major.
/// @param[in] gradient_sum  summed output of accumulate_scalar_gradient for V,
///            shape (n_vertices, 3), row-major.
/// @param[in] mass  summed output of accumulate_lumped_mass, shape (n_vertices,), > 0.
/// @param[in] tau  time step.
/// @throws std::invalid_argument if a mass is <= 0 / non-finite or a row has zero norm;
///         `normals` is then left unchanged.
void update_normals_inplace(Eigen::Ref<RowMatrixX3d> normals,
                            const Eigen::Ref<const RowMatrixX3d>& gradient_sum,
                            const Eigen::Ref<const VectorXd>& mass, double tau);

/// Moves the vertices by a tangential mesh velocity: X_i <- X_i + tau * w_i (in place).
/// With move_vertices_inplace this is the ALE mesh motion X^m = X^{m-1} + tau (V nu + w).
///
/// @param[in,out] x  vertex coordinates, shape (n_vertices, 3), row-major.
/// @param[in] mesh_velocity  w, shape (n_vertices, 3), row-major.
/// @param[in] tau  time step.
void move_vertices_tangentially_inplace(Eigen::Ref<RowMatrixX3d> x,
                                        const Eigen::Ref<const RowMatrixX3d>& mesh_velocity,
                                        double tau);

/// Finish of the normal update on a mesh whose vertices also move tangentially with w:
/// nu_i <- normalise(nu_i - tau * (gradient_sum_i / mass_i + B_i w_i)), in place.
/// A vertex carries nu along X' = V nu + w, so d/dt nu_i = d_t^n nu + (grad_S nu) w
/// = -grad_S V - B w (B = -grad_S nu symmetric). w = 0 is update_normals_inplace.
///
/// @param[in,out] normals  nu, shape (n_vertices, 3), row-major.
/// @param[in] gradient_sum  summed accumulate_scalar_gradient of V, shape (n_vertices, 3).
/// @param[in] mass  summed accumulate_lumped_mass, shape (n_vertices,), > 0.
/// @param[in] shape_operator  B at the vertices (before the move), shape (n_vertices, 9).
/// @param[in] mesh_velocity  w, shape (n_vertices, 3), row-major.
/// @param[in] tau  time step.
/// @throws std::invalid_argument as update_normals_inplace; `normals` is then unchanged.
void update_normals_ale_inplace(Eigen::Ref<RowMatrixX3d> normals,
                                const Eigen::Ref<const RowMatrixX3d>& gradient_sum,
                                const Eigen::Ref<const VectorXd>& mass,
                                const Eigen::Ref<const RowMatrixX9d>& shape_operator,
                                const Eigen::Ref<const RowMatrixX3d>& mesh_velocity, double tau);

/// Tangent frames of the vertices: row i = [t1 | t2] of quadric_fit_frame(normals_i),
/// shape (n_vertices, 6), so that (t1, t2, normals_i / |normals_i|) is right-handed
/// orthonormal and every rank builds the same frame from the same normal.
///
/// @param[in] normals  shape (n_vertices, 3), non-zero finite rows.
/// @throws std::invalid_argument naming the first zero or non-finite row.
RowMatrixX6d tangent_frames(const Eigen::Ref<const RowMatrixX3d>& normals);

/// Element systems of the tangential mesh velocity (ALE), one per given cell T:
/// the vertices are to move from `targets` (the positions after the normal motion,
/// X + tau V nu) within their tangent planes, Y_i = targets_i + t1_i a_i1 + t2_i a_i2,
/// so that the energy
///     E(Y) = sum_T int_T |grad_T Y|^2  +  shape_weight * sum_T int_Q |grad_Q Y|^2
/// is least. The first sum is the Dirichlet energy of the step's map measured on the
/// current mesh x (the tangential condition of the parametric scheme of Barrett,
/// Garcke & Nuernberg, J. Comput. Phys. 222 (2007): each step's map is as close to
/// conformal as the normal motion allows). The second measures each triangle on an
/// equilateral reference triangle Q: int_Q |grad_Q Y|^2 >= 2 |Y_T|, with equality
/// exactly when Y_T is equilateral, whatever its size, so it pulls every triangle
/// towards an equilateral shape (the first sum alone keeps the shapes it is given, and
/// lets them drift when the surface is at rest). With K_ab = K^T_ab + shape_weight *
/// K^Q_ab, K^T_ab = |T| grad_T phi_a . grad_T phi_b, K^Q_ab = (3 delta_ab - 1) /
/// (2 sqrt 3), the minimiser solves
///     sum_j K_ij F_i^T F_j a_j = -sum_j K_ij F_i^T targets_j   for every vertex i,
/// F_i = [t1_i t2_i] (3 x 2).
///
/// Writes, for cell c with vertices (k0, k1, k2), the row-major 6 x 6 element matrix
/// E(2 a + alpha, 2 b + beta) = K_ab (t_alpha,ka . t_beta,kb) into matrices.row(c) and
/// the element right-hand side r(2 a + alpha) = -sum_b K_ab (t_alpha,ka . targets_kb)
/// into rhs.row(c). A zero-area cell gets the shape term only.
///
/// @param[in] x  shape (n_vertices, 3), row-major (the current mesh).
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
/// @param[in] frames  tangent_frames of the vertices, shape (n_vertices, 6).
/// @param[in] targets  shape (n_vertices, 3), row-major.
/// @param[in] shape_weight  weight of the equilateral-reference energy, >= 0.
/// @param[out] matrices  shape (n_cells, 36), row-major (overwritten).
/// @param[out] rhs  shape (n_cells, 6), row-major (overwritten).
/// @throws std::invalid_argument for a negative or non-finite shape_weight.
void tangential_motion_element_systems(const Eigen::Ref<const RowMatrixX3d>& x,
                                       const Eigen::Ref<const RowMatrixX3i>& cells,
                                       const Eigen::Ref<const RowMatrixX6d>& frames,
                                       const Eigen::Ref<const RowMatrixX3d>& targets,
                                       double shape_weight, Eigen::Ref<RowMatrixX36d> matrices,
                                       Eigen::Ref<RowMatrixX6d> rhs);

// ---------------------------------------------------------------------------------------
// Accumulation kernels (add contributions of the given cells; arrays zeroed by the caller)
// ---------------------------------------------------------------------------------------

/// Lumped P1 mass: adds |T| / 3 to mass_k for each vertex k of each cell T.
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major (the cells to accumulate).
/// @param[in,out] mass  shape (n_vertices,).
void accumulate_lumped_mass(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells, Eigen::Ref<VectorXd> mass);

/// Scalar gradient: adds (|T| / 3) * grad_T f to out_k for each vertex k of each cell T,
/// where grad_T f = sum_k f_k grad_T phi_k is the constant tangential gradient of the P1
/// interpolant of f on the flat triangle T (grad_T phi_k = n_T x e_k / (2 |T|), e_k the
/// edge opposite vertex k traversed in cell order). The lumped L2 projection of grad_S f
/// at vertex i is then out_i / mass_i (after the ghost sum on distributed meshes).
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
/// @param[in] f  shape (n_vertices,).
/// @param[in,out] out  shape (n_vertices, 3), row-major.
void accumulate_scalar_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                const Eigen::Ref<const RowMatrixX3i>& cells,
                                const Eigen::Ref<const VectorXd>& f, Eigen::Ref<RowMatrixX3d> out);

/// Vector gradient: adds (|T| / 3) * G_T to out_k for each vertex k of each cell T, where
/// G_T(i, j) = d field_i / d x_j along T (row i = grad_T of component i), stored at
/// column 3 i + j. The lumped projection is out_k / mass_k.
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
/// @param[in] field  shape (n_vertices, 3), row-major.
/// @param[in,out] out  shape (n_vertices, 9), row-major.
void accumulate_vector_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                const Eigen::Ref<const RowMatrixX3i>& cells,
                                const Eigen::Ref<const RowMatrixX3d>& field,
                                Eigen::Ref<RowMatrixX9d> out);

/// Weighting of the unit triangle normals in accumulate_vertex_normals.
enum class NormalWeighting {
  area,  ///< weight |T|
  angle  ///< weight = interior angle of T at the vertex (Thuermer & Wuethrich 1998)
};

/// Vertex normals: adds weight * n_T to out_k for each vertex k of each cell T, with the
/// unit triangle normal n_T = (x1 - x0) x (x2 - x0) / |...| from the cell's vertex order.
/// Finish with normalize_rows_inplace. Degenerate cells (zero area) add nothing.
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
/// @param[in] weighting  NormalWeighting::area or NormalWeighting::angle.
/// @param[in,out] out  shape (n_vertices, 3), row-major.
void accumulate_vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                               const Eigen::Ref<const RowMatrixX3i>& cells,
                               NormalWeighting weighting, Eigen::Ref<RowMatrixX3d> out);

// ---------------------------------------------------------------------------------------
// Per-vertex finish functions
// ---------------------------------------------------------------------------------------

/// Normalises every row of v to unit Euclidean length, in place.
///
/// @param[in,out] v  shape (n, 3), row-major.
/// @throws std::invalid_argument naming the first row with zero or non-finite norm;
///         `v` is then left unchanged.
void normalize_rows_inplace(Eigen::Ref<RowMatrixX3d> v);

/// Per-vertex curvature quantities, all of length n_vertices.
struct Curvature {
  RowMatrixX9d shape_operator;  ///< B, shape (n_vertices, 9), entry (i, j) at 3 i + j
  VectorXd mean;                ///< H = tr B, shape (n_vertices,)
  VectorXd gauss;               ///< K = (H^2 - B:B) / 2, shape (n_vertices,)
  VectorXd norm_squared;        ///< ||B||^2 = B:B, shape (n_vertices,)
};

/// Finish of the curvature recovery (B = -grad_S nu): per vertex
/// G = gradient_sum_i / mass_i, P = I - nu nu^T, B = -P sym(G) P, H = tr B,
/// K = (H^2 - B:B) / 2, ||B||^2 = B:B.
///
/// @param[in] normals  nu (unit), shape (n_vertices, 3), row-major.
/// @param[in] gradient_sum  summed accumulate_vector_gradient of nu, shape (n_vertices, 9).
/// @param[in] mass  summed accumulate_lumped_mass, shape (n_vertices,), > 0.
/// @throws std::invalid_argument if a mass is <= 0 or non-finite.
Curvature curvature_from_gradient(const Eigen::Ref<const RowMatrixX3d>& normals,
                                  const Eigen::Ref<const RowMatrixX9d>& gradient_sum,
                                  const Eigen::Ref<const VectorXd>& mass);

// ---------------------------------------------------------------------------------------
// Fitted (quadric / height-function) vertex normals, O(h^2) on irregular meshes, and the
// mean curvatures of the same fits
// ---------------------------------------------------------------------------------------

/// Number of columns of the quadric-fit moment array (15 + 5).
constexpr int kQuadricMomentColumns = 20;

/// Deterministic tangent frame (t1, t2, n) of a vertex, from its provisional normal alone
/// (so every MPI rank builds the same frame): n = normals_i / |normals_i|, e_k the
/// coordinate axis least aligned with n (smallest |n_k|, first such k on ties),
/// t1 = normalise(e_k x n), t2 = n x t1. (t1, t2, n) is right-handed orthonormal.
///
/// @param[in] provisional_normal  any non-zero finite 3-vector (normalised internally).
/// @param[out] t1, t2, n  the frame.
/// @throws std::invalid_argument for a zero or non-finite vector.
void quadric_fit_frame(const Eigen::Vector3d& provisional_normal, Eigen::Vector3d& t1,
                       Eigen::Vector3d& t2, Eigen::Vector3d& n);

/// Moments of the least-squares quadric (height-function) fit at every vertex: ADDS, for
/// each given cell T, each vertex i of T and each of the two other vertices j of T,
///     phi phi^T  and  phi h
/// into row i of `moments`, where (u, w, h) = ((x_j - x_i).t1, (x_j - x_i).t2,
/// (x_j - x_i).n) in the frame quadric_fit_frame(provisional_normals_i) and
/// phi = [u^2, u w, w^2, u, w] (the graph h = a u^2 + b u w + c w^2 + d u + e w through
/// x_i, no constant term). Weight 1 per (cell, neighbour) pair: on a closed manifold each
/// 1-ring neighbour is seen through its two cells, i.e. an unweighted least-squares fit
/// over the 1-ring (boundary-edge neighbours of an open patch count once). No scaling is
/// applied here (so that the sum over cells, and over ranks, is exact); the finish
/// equilibrates the system.
///
/// Layout of a row (20 doubles): columns 0..14 the upper triangle of the symmetric 5x5
/// matrix M = sum phi phi^T, row-major ((0,0), (0,1), ..., (0,4), (1,1), ..., (1,4),
/// (2,2), ..., (4,4)); columns 15..19 the right-hand side r = sum phi h.
///
/// Distributed use: `provisional_normals` must hold the same (e.g. ghost-updated) value
/// of every vertex of the given cells on every rank; pass the owned cells, sum the ghost
/// rows of `moments` across ranks, then call fitted_normals_from_moments.
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
/// @param[in] provisional_normals  shape (n_vertices, 3); rows of the vertices of the
///            given cells must be non-zero and finite (they are normalised internally).
/// @param[in,out] moments  shape (n_vertices, 20), row-major, zeroed by the caller.
/// @throws std::invalid_argument for size mismatches, bad cell indices or a zero /
///         non-finite provisional normal of a vertex of a given cell (checked before
///         anything is added, so `moments` is then unchanged).
void accumulate_quadric_fit(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells,
                            const Eigen::Ref<const RowMatrixX3d>& provisional_normals,
                            Eigen::Ref<RowMatrixX20d> moments);

/// Relative eigenvalue threshold of the equilibrated fit systems in
/// fitted_normals_from_moments: a system counts as rank-deficient if
/// lambda_min <= kQuadricFitRcond * lambda_max (or a diagonal entry is not positive).
constexpr double kQuadricFitRcond = 1e-8;

/// Finish of the quadric fit, per vertex i: with the frame (t1, t2, n) of
/// quadric_fit_frame(provisional_normals_i) and the summed moments (M, r) of
/// accumulate_quadric_fit,
///   1. equilibrate S = diag(M)^(-1/2), solve (S M S) y = S r for c = S y = [a,b,c,d,e]
///      (Cholesky; the symmetric eigen-decomposition near the threshold), unless
///      rank-deficient (valence < 5 or a degenerate 1-ring; threshold kQuadricFitRcond);
///   2. otherwise fall back to the plane fit h = d u + e w from the same moments (the
///      lower-right 2x2 block of M and r[3..4]), equilibrated likewise;
///   3. if that is rank-deficient too (e.g. a vertex in no cell: zero moments), d = e = 0.
/// The fitted normal is normalise(n - d t1 - e t2), the normal at x_i of the fitted graph.
/// It is O(h^2)-accurate on smooth surfaces (exact if the surface is a quadric graph over
/// the tangent plane of the frame) when step 1 applies, O(h) for the plane fallback.
/// Iterating (calling accumulate_quadric_fit + this again with the fitted normals as the
/// provisional ones) reduces the dependence on the provisional normal; see
/// fitted_vertex_normals.
///
/// @param[in] provisional_normals  shape (n_vertices, 3), non-zero finite rows; the same
///            array that was passed to accumulate_quadric_fit.
/// @param[in] moments  summed moments, shape (n_vertices, 20).
/// @param[out] eigen_decompositions  if not null: how many systems (5 x 5 and 2 x 2) were
///             decided by the eigen-decomposition, not by the Cholesky bounds.
/// @return unit normals, shape (n_vertices, 3).
/// @throws std::invalid_argument for a size mismatch or a zero / non-finite row.
RowMatrixX3d fitted_normals_from_moments(const Eigen::Ref<const RowMatrixX3d>& provisional_normals,
                                         const Eigen::Ref<const RowMatrixX20d>& moments,
                                         Eigen::Index* eigen_decompositions = nullptr);

/// Result of fitted_mean_curvatures_from_moments, both of shape (n_vertices,).
struct FittedMeanCurvatures {
  VectorXd mean;                                  ///< H of the fitted graph at x_i; NaN if !fitted
  Eigen::Matrix<bool, Eigen::Dynamic, 1> fitted;  ///< the 5 x 5 fit is determined
};

/// Mean curvature of each vertex's quadric fit, from the summed moments of
/// accumulate_quadric_fit alone: per vertex i, the coefficients [a, b, c, d, e] of step 1
/// of fitted_normals_from_moments (the same solve, so `fitted` is exactly where that
/// function uses the quadric and not the plane fallback), and
///     H = ((1 + e^2) 2a - 2 d e b + (1 + d^2) 2c) / (1 + d^2 + e^2)^(3/2),
/// tr B at u = w = 0 of the graph h = a u^2 + b u w + c w^2 + d u + e w over the tangent
/// plane of the frame, with the normal on the side of the provisional normal (outward
/// provisional normals: unit sphere H = -2). H is invariant under rotations of (u, w), so
/// the frames are not needed. Exact if the surface is a quadric graph over the frame's
/// tangent plane. Where the fit is not determined (valence < 5, a degenerate 1-ring,
/// zero or non-finite moments), fitted = false and mean = NaN; there is no plane fallback
/// (a plane has no curvature to offer).
///
/// @param[in] moments  summed moments, shape (n_vertices, 20).
/// @param[out] eigen_decompositions  if not null: how many 5 x 5 systems were decided by
///             the eigen-decomposition, not by the Cholesky bounds.
/// @return H and the mask, shape (n_vertices,) each. Never throws on the values of
///         `moments` (its shape is fixed by its type).
FittedMeanCurvatures fitted_mean_curvatures_from_moments(
    const Eigen::Ref<const RowMatrixX20d>& moments, Eigen::Index* eigen_decompositions = nullptr);

// ---------------------------------------------------------------------------------------
// Serial conveniences (accumulate over all cells, then finish)
// ---------------------------------------------------------------------------------------

/// Lumped P1 mass of every vertex (sum of |T| / 3 over adjacent cells), shape (n_vertices,).
VectorXd lumped_mass(const Eigen::Ref<const RowMatrixX3d>& x,
                     const Eigen::Ref<const RowMatrixX3i>& cells);

/// Lumped L2 projection of grad_S f: (sum_T |T|/3 grad_T f) / mass_i, shape (n_vertices, 3).
/// @throws std::invalid_argument if a vertex has zero mass (unreferenced vertex).
RowMatrixX3d recover_scalar_gradient(const Eigen::Ref<const RowMatrixX3d>& x,
                                     const Eigen::Ref<const RowMatrixX3i>& cells,
                                     const Eigen::Ref<const VectorXd>& f);

/// Unit vertex normals (weighted sum of unit cell normals, normalised), shape (n_vertices, 3).
/// @throws std::invalid_argument if a vertex has a zero normal sum (e.g. unreferenced).
RowMatrixX3d vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells, NormalWeighting weighting);

/// Fitted vertex normals on a serial mesh: starts from the angle-weighted vertex_normals,
/// then `passes` times accumulate_quadric_fit over all cells + fitted_normals_from_moments,
/// each pass using the previous result as the provisional normals. passes = 0 returns the
/// angle-weighted normals. Shape (n_vertices, 3).
/// @throws std::invalid_argument if passes < 0 or a vertex is in no cell.
RowMatrixX3d fitted_vertex_normals(const Eigen::Ref<const RowMatrixX3d>& x,
                                   const Eigen::Ref<const RowMatrixX3i>& cells, int passes = 2);

/// Curvature from the lumped projection of grad_S nu for the given unit normals
/// (shape (n_vertices, 3)); see curvature_from_gradient.
Curvature curvature(const Eigen::Ref<const RowMatrixX3d>& x,
                    const Eigen::Ref<const RowMatrixX3i>& cells,
                    const Eigen::Ref<const RowMatrixX3d>& normals);

// ---------------------------------------------------------------------------------------
// Mesh measures and validation
// ---------------------------------------------------------------------------------------

/// Sums / extrema over the given cells (MPI-reduce them: sum, sum, sum, max, min, sum, sum).
struct MeshMeasures {
  double area = 0.0;             ///< sum |T|
  double volume = 0.0;           ///< sum x0 . (x1 x x2) / 6 (> 0 for outward orientation)
  double edge_length_sum = 0.0;  ///< sum over cells of the 3 edge lengths
  double edge_length_max = 0.0;  ///< max edge length (0 for no cells)
  double min_quality = 0.0;      ///< min triangle quality (+inf for no cells)
  std::int64_t edge_count = 0;   ///< 3 * n_cells (each interior edge counted twice)
  std::int64_t n_cells = 0;      ///< number of cells given
};

/// Area, signed enclosed volume, edge statistics and minimum quality over the given cells.
/// On a closed surface every edge is counted twice, so edge_length_sum / edge_count is
/// exactly the mean edge length. Quality as in triangle_qualities.
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
MeshMeasures measure_mesh(const Eigen::Ref<const RowMatrixX3d>& x,
                          const Eigen::Ref<const RowMatrixX3i>& cells);

/// Triangle quality q = 4 sqrt(3) |T| / (l0^2 + l1^2 + l2^2): 1 for an equilateral
/// triangle, 0 for a degenerate one (0 if all edges have zero length). Shape (n_cells,).
VectorXd triangle_qualities(const Eigen::Ref<const RowMatrixX3d>& x,
                            const Eigen::Ref<const RowMatrixX3i>& cells);

/// Largest coordinate magnitude check_surface accepts. The signed volume sums
/// x0 . (x1 x x2), cubes of the coordinates: 1e100^3 = 1e300 is still below the largest
/// double (1.8e308), 1e103^3 is not, and areas (squares) overflow beyond 1e154.
constexpr double kMaxCoordinate = 1e100;

/// Result of check_surface.
struct SurfaceCheck {
  bool ok = false;                           ///< all checks passed
  std::string problem;                       ///< "" or the code of the first failed check
  std::string message;                       ///< human-readable, names indices and values
  std::int64_t n_vertices_used = 0;          ///< vertices referenced by a cell
  std::int64_t n_unreferenced_vertices = 0;  ///< n_vertices - n_vertices_used
  std::int64_t n_edges = 0;                  ///< distinct undirected edges
  std::int64_t n_cells = 0;
  std::int64_t euler_characteristic = 0;  ///< V_used - E + F
  std::int64_t n_components = 0;          ///< edge-connected components of cells
  double signed_volume = 0.0;             ///< sum x0 . (x1 x x2) / 6
  bool inward = false;                    ///< signed_volume < 0
};

/// Validates a whole (serial) closed oriented surface before it is handed to a mesh
/// library. Checks, in this order, stopping at the first failure (problem codes):
///   "empty" (no cells), "index_out_of_range" (cell index < 0 or >= n_vertices),
///   "non_finite_coordinates" (NaN/inf in a vertex used by a cell),
///   "coordinates_too_large" (|coordinate| > kMaxCoordinate in a vertex used by a cell:
///   areas and volumes would overflow to inf / NaN),
///   "degenerate_triangle" (repeated vertex index, or |T| <= 1e-12 * (longest edge)^2),
///   "duplicate_triangle" (two cells with the same vertex set in any order),
///   "open_surface" (an undirected edge used by exactly one cell),
///   "non_manifold_edge" (an edge in more than two cells),
///   "inconsistent_orientation" (the two cells of an edge traverse it in the same
///   direction), "non_manifold_vertex" (the cells around a vertex are not a single
///   edge-connected fan).
/// ("empty" is listed first here; with no cells no other check can fail, so the order is
/// immaterial.) If all pass: ok = true, problem = "", and the counts, Euler
/// characteristic, number of components, signed volume and `inward` are set. An inward
/// (signed_volume < 0) surface is not rejected; the caller flips it. O(n log n).
///
/// @param[in] x  shape (n_vertices, 3), row-major.
/// @param[in] cells  shape (n_cells, 3), int32, row-major.
SurfaceCheck check_surface(const Eigen::Ref<const RowMatrixX3d>& x,
                           const Eigen::Ref<const RowMatrixX3i>& cells);

// ---------------------------------------------------------------------------------------
// Self-intersections (CGAL)
// ---------------------------------------------------------------------------------------

/// Cell pairs: shape (n_pairs, 2), int32, row-major.
using RowMatrixX2i = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 2, Eigen::RowMajor>;

/// Default cap of self_intersections: enough to name and count a local fold, small enough
/// that a badly broken mesh costs no more than a healthy one.
constexpr std::int64_t kDefaultMaxIntersectionPairs = 1000;

/// Result of self_intersections.
struct SelfIntersections {
  RowMatrixX2i pairs;             ///< (n_pairs, 2) cells c0 < c1 that intersect, sorted
  RowMatrixX3d points;            ///< (n_pairs, 3) centroid of each pair's intersection
  std::int64_t n_degenerate = 0;  ///< cells with collinear vertices (not tested, see below)
  bool complete = true;           ///< false: stopped after max_pairs pairs, there are more
};

/// Pairs of triangles of a triangulated surface that intersect each other, other than
/// neighbours meeting only in their shared vertex or edge, found by
/// CGAL::Polygon_mesh_processing::self_intersections (CGAL 5.5) on a CGAL::Surface_mesh
/// with the Exact_predicates_inexact_constructions_kernel: the yes/no decision of each pair
/// is exact for the given doubles (no tolerance); only `points` are rounded. Two cells
/// sharing a vertex intersect if one's opposite edge meets the other; two sharing an edge
/// if they are coplanar and overlap (folded onto each other).
///
/// The search (axis-aligned boxes of the cells, then exact triangle tests of the
/// overlapping boxes) stops once max_pairs pairs are found: `complete` is then false and
/// `pairs` holds max_pairs of them, so a badly broken mesh costs about as much as a good
/// one. Cells with collinear vertices (zero area) are counted in n_degenerate and left out
/// of the search (check_surface refuses them first).
///
/// @param[in] x  shape (n_vertices, 3), row-major; vertices used by a cell must be finite.
/// @param[in] cells  shape (n_cells, 3), int32, row-major. Any triangle mesh whose cells a
///            halfedge structure can hold (edge-manifold, consistently oriented, no
///            repeated vertex in a cell: what check_surface accepts); it may be open or
///            have several components.
/// @param[in] max_pairs  the cap, >= 1.
/// @throws std::invalid_argument for bad cell indices, a non-finite coordinate of a used
///         vertex, max_pairs < 1, or a cell the halfedge structure cannot hold (naming it).
SelfIntersections self_intersections(const Eigen::Ref<const RowMatrixX3d>& x,
                                     const Eigen::Ref<const RowMatrixX3i>& cells,
                                     std::int64_t max_pairs = kDefaultMaxIntersectionPairs);

}  // namespace fluidsurf
