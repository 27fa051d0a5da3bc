"""Gradients of P1 fields at the vertices from local quadratic least-squares fits.

The lumped L2 projection of the triangle gradients (VertexGeometry.recover_gradient) is
O(h) on unstructured meshes, and only patches symmetric about their vertex lift it
towards O(h^2); on gmsh's spheres it converges at orders 1.2-1.5. Fitting quadratics
to the nodal values over each vertex's 1-ring instead (a polynomial-preserving
recovery, Zhang & Naga 2005, on the surface's tangent plane) reproduces quadratics
exactly, so the gradient of a smooth field is O(h^2) on any mesh:

    at vertex i with the frame (t1, t2, n) of a provisional normal n
    (geometry.tangent_frames), each neighbour j gives (u, w) = ((x_j - x_i).t1,
    (x_j - x_i).t2) and, for each component f_k of the field and for the height
    f_3 = (x_j - x_i).n of the surface over that plane, the least-squares problem

        min sum_j |c_0 u^2 + c_1 u w + c_2 w^2 + c_3 u + c_4 w - (f_jk - f_ik)|^2.

    The fitted height is a chart of the surface, X(u, w) = x_i + u t1 + w t2 + f_3 n,
    and the surface gradient of f_k in it is g^ab d_a f_k d_b X (metric g_ab =
    d_a X . d_b X), exact for quadratic data, so O(h^2) whatever the (smooth) field
    and whatever the provisional normal's error (the charts' slopes absorb it).

The 5 x 5 normal matrix and the right-hand sides are sums over directed edges (i, j),
taken over the cells a rank owns (a neighbour counts once per cell it shares with x_i,
twice on a closed surface): the columns are summed across ranks like every other vertex
sum, and the fit is the same on any number of ranks. The matrix and the height's
right-hand sides are exactly the moments of the quadric normal fit
(geometry.accumulate_quadric_fit, C++, for the same frames); only the field's
right-hand sides are summed here. A vertex of valence below 5 (4 on
gmsh meshes: 2-9 per sphere at h = 0.078-0.0213) has too few neighbours for the fit;
its gradient is then the mean of its fitted neighbours' chart gradients at x_i (their
quadratics continued to it, O(h^2) as well), and where no neighbour has a fit, the
linear least-squares fit of the same sums (O(h)).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse

from fluidsurf import geometry

#: (a, b), a <= b: the packed upper triangle of the 5 x 5 normal matrix.
UPPER = tuple((a, b) for a in range(5) for b in range(a, 5))
#: Fitted columns: the field's three components and the height of the surface.
FITTED = 4
#: Columns of geometry.accumulate_quadric_fit's moments: 15 packed matrix entries, then
#: the height's 5 right-hand sides (the same frames, phi and edges as here).
MOMENT_COLUMNS = geometry.QUADRIC_MOMENT_COLUMNS
#: Columns of the field's right-hand sides: 5 x 3, row-major (phi index, component).
FIELD_COLUMNS = 15
#: Columns of the neighbours' continued gradients: 9 (row-major 3 x 3), then the weight.
CONTINUATION_COLUMNS = 10
#: det of the equilibrated matrix (trace 5) above this guarantees lambda_min >
#: QUADRIC_FIT_RCOND lambda_max (lambda_min >= det / lambda_max^4, lambda_max <= 5);
#: only the matrices below it are decided by their eigenvalues.
_SURE_DETERMINANT = geometry.QUADRIC_FIT_RCOND * 5.0**5


class EdgePairs:
    """The directed edges (i, j) of a rank's owned cells, each weighted by the number of
    those cells it lies in; `sum_onto_i` adds edge rows onto their i."""

    def __init__(self, cells: np.ndarray, n_vertices: int):
        cells = np.asarray(cells, dtype=np.int64)
        starts = np.concatenate([cells[:, k] for k in range(3) for _ in (1, 2)])
        ends = np.concatenate([cells[:, (k + m) % 3] for k in range(3) for m in (1, 2)])
        keys, counts = np.unique(starts * n_vertices + ends, return_counts=True)
        self.i, self.j = np.divmod(keys, n_vertices)
        self.weight = counts.astype(np.float64)
        self._sum = scipy.sparse.csr_matrix(
            (self.weight, (self.i, np.arange(len(keys)))), shape=(n_vertices, len(keys)))

    def sum_onto_i(self, values: np.ndarray) -> np.ndarray:
        """(n_vertices, columns): per i the sum over its edges (i, j) of weight * values
        (rows in edge order)."""
        return self._sum @ values


def accumulate_field_sums(x: np.ndarray, pairs: EdgePairs, frames: np.ndarray,
                          field: np.ndarray, out: np.ndarray) -> None:
    """out (n_vertices, FIELD_COLUMNS) += the field's least-squares right-hand sides
    phi (f_j - f_i) of the edges in `pairs`. The normal matrix and the height's
    right-hand sides are geometry.accumulate_quadric_fit's moments over the same cells."""
    i, j = pairs.i, pairs.j
    d = x[j] - x[i]
    u = np.einsum("ea,ea->e", d, frames[i, :3])
    w = np.einsum("ea,ea->e", d, frames[i, 3:])
    phi = np.stack([u * u, u * w, w * w, u, w], axis=1)
    out += pairs.sum_onto_i(np.einsum("ea,ek->eak", phi, field[j] - field[i])
                            .reshape(len(i), FIELD_COLUMNS))


def _cholesky_solve(matrix: np.ndarray, rhs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Batched Cholesky solve of symmetric 5 x 5 systems, vectorised over the batch:
    matrix (5, 5, n) and rhs (5, m, n), entries in the leading axes so that every
    operation runs over contiguous rows of n. Returns the solution (5, m, n) and the
    determinants (n,), 0 where a pivot is not positive (the solution then meaningless)."""
    size = matrix.shape[0]
    lower = [[None] * size for _ in range(size)]
    determinant = np.ones(matrix.shape[-1])
    for k in range(size):
        pivot = matrix[k, k] - sum(lower[k][m] ** 2 for m in range(k))
        positive = pivot > 0.0
        determinant *= np.where(positive, pivot, 0.0)
        root = np.sqrt(np.where(positive, pivot, 1.0))
        lower[k][k] = root
        for r in range(k + 1, size):
            lower[r][k] = (matrix[r, k] - sum(lower[r][m] * lower[k][m] for m in range(k))) / root
    y = [None] * size
    for k in range(size):
        y[k] = (rhs[k] - sum(lower[k][m] * y[m] for m in range(k))) / lower[k][k]
    c = [None] * size
    for k in reversed(range(size)):
        c[k] = (y[k] - sum(lower[m][k] * c[m] for m in range(k + 1, size))) / lower[k][k]
    return np.stack(c), determinant


def _matrices(sums: np.ndarray) -> np.ndarray:
    """(n, 5, 5) normal matrices from their packed columns."""
    matrix = np.empty((len(sums), 5, 5))
    for column, (a, b) in enumerate(UPPER):
        matrix[:, a, b] = matrix[:, b, a] = sums[:, column]
    return matrix


def solve_fits(moments: np.ndarray, field_sums: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """From the quadric fit's moments (n, MOMENT_COLUMNS) and the field's right-hand
    sides (n, FIELD_COLUMNS), per vertex the coefficients c (n, 5, FITTED) of the
    quadratic fits (columns: the field's components, then the height), and whether
    the fit was determined (n,): the equilibrated matrix's smallest eigenvalue above
    geometry.QUADRIC_FIT_RCOND times its largest (the rule of the fitted normals).
    Undetermined rows hold the linear fit (c[:, :3] = 0), or zero where even that is
    singular."""
    n = len(moments)
    sums = np.concatenate([moments[:, :len(UPPER)], np.concatenate(
        [field_sums.reshape(n, 5, 3), moments[:, len(UPPER):, None]], axis=2).reshape(n, 20)],
        axis=1)
    columns = sums.T  # (15 + 5 FITTED, n): the batched arithmetic runs along n
    diagonal = np.stack([columns[UPPER.index((a, a))] for a in range(5)])
    fitted = np.all(np.isfinite(diagonal) & (diagonal > 0.0), axis=0)
    scale = 1.0 / np.sqrt(np.where(fitted, diagonal, 1.0))  # (5, n)
    equilibrated = np.empty((5, 5, n))
    for column, (a, b) in enumerate(UPPER):
        equilibrated[a, b] = equilibrated[b, a] = columns[column] * scale[a] * scale[b]
    scaled_rhs = columns[len(UPPER):].reshape(5, FITTED, n) * scale[:, None, :]
    solution, determinant = _cholesky_solve(equilibrated, scaled_rhs)
    determined = fitted & (determinant > _SURE_DETERMINANT)
    doubtful = np.flatnonzero(fitted & ~determined)
    if len(doubtful):
        matrices = equilibrated[:, :, doubtful].transpose(2, 0, 1)
        eigenvalues = np.linalg.eigvalsh(matrices)
        again = eigenvalues[:, 0] > geometry.QUADRIC_FIT_RCOND * eigenvalues[:, -1]
        if again.any():  # determined, but not by the screen: solved again with LAPACK
            solution[:, :, doubtful[again]] = np.linalg.solve(
                matrices[again], scaled_rhs[:, :, doubtful[again]].transpose(2, 0, 1)
            ).transpose(1, 2, 0)
            determined[doubtful[again]] = True
    coefficients = np.zeros((n, 5, FITTED))
    coefficients[determined] = (scale[:, None, :] * solution)[:, :, determined].transpose(2, 0, 1)
    linear = np.flatnonzero(~determined)
    if len(linear):
        corner = _matrices(sums[linear])[:, 3:, 3:]
        rhs = sums[linear, len(UPPER):].reshape(-1, 5, FITTED)[:, 3:, :]
        corner_determinant = corner[:, 0, 0] * corner[:, 1, 1] - corner[:, 0, 1] ** 2
        ok = corner_determinant > geometry.QUADRIC_FIT_RCOND * np.einsum("nii->n", corner) ** 2
        coefficients[linear[ok], 3:, :] = np.linalg.solve(corner[ok], rhs[ok])
    return coefficients, determined


def chart_gradients(coefficients: np.ndarray, frames: np.ndarray, u=0.0, w=0.0) -> np.ndarray:
    """(n, 3, 3): row k the surface gradient of field component k at the point (u, w) of
    each fit's chart X = x_i + u t1 + w t2 + height(u, w) n: g^ab d_a f_k d_b X."""
    c = coefficients
    u = np.asarray(u, dtype=float).reshape(-1, 1)
    w = np.asarray(w, dtype=float).reshape(-1, 1)
    d_u = c[:, 3] + 2.0 * c[:, 0] * u + c[:, 1] * w  # (n, FITTED)
    d_w = c[:, 4] + c[:, 1] * u + 2.0 * c[:, 2] * w
    t1, t2 = frames[:, :3], frames[:, 3:]
    normal = np.cross(t1, t2)
    h_u, h_w = d_u[:, 3:4], d_w[:, 3:4]
    X_u = t1 + h_u * normal
    X_w = t2 + h_w * normal
    determinant = 1.0 + h_u**2 + h_w**2
    # The inverse metric applied to (d_u f, d_w f), per component.
    a = ((1.0 + h_w**2) * d_u[:, :3] - h_u * h_w * d_w[:, :3]) / determinant
    b = ((1.0 + h_u**2) * d_w[:, :3] - h_u * h_w * d_u[:, :3]) / determinant
    return a[:, :, None] * X_u[:, None, :] + b[:, :, None] * X_w[:, None, :]


def accumulate_continued_gradients(x: np.ndarray, pairs: EdgePairs, frames: np.ndarray,
                                   coefficients: np.ndarray, fitted: np.ndarray,
                                   out: np.ndarray) -> None:
    """out (n_vertices, CONTINUATION_COLUMNS) += for every edge (i, j) with i not fitted
    and j fitted, the chart gradient of j's fit at x_i (row-major 3 x 3) and 1, both
    times the edge's weight."""
    edges = np.flatnonzero(~fitted[pairs.i] & fitted[pairs.j])
    if len(edges) == 0:
        return
    i, j = pairs.i[edges], pairs.j[edges]
    d = x[i] - x[j]
    u = np.einsum("ea,ea->e", d, frames[j, :3])
    w = np.einsum("ea,ea->e", d, frames[j, 3:])
    values = np.empty((len(edges), CONTINUATION_COLUMNS))
    values[:, :9] = chart_gradients(coefficients[j], frames[j], u, w).reshape(-1, 9)
    values[:, 9] = 1.0
    np.add.at(out, i, values * pairs.weight[edges, None])


def finish_continued_gradients(gradients: np.ndarray, fitted: np.ndarray,
                               continued: np.ndarray) -> None:
    """Replace, in place, the gradients of the vertices without a fit but with a fitted
    neighbour by the mean of their neighbours' continued gradients."""
    replace = ~fitted & (continued[:, 9] > 0.0)
    gradients[replace] = (continued[replace, :9].reshape(-1, 3, 3)
                          / continued[replace, 9][:, None, None])
