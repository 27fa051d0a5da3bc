"""Geometry kernels on closed oriented triangle surfaces (the C++ module ``_geometry``).

Conventions (all functions):
    * ``x``: vertex coordinates, shape ``(n_vertices, 3)``, float64, row-major.
    * ``cells``: triangles, shape ``(n_cells, 3)``, int32; the vertex order fixes the
      orientation, unit cell normal ``n_T = (x1 - x0) x (x2 - x0) / |...|``.
    * Per-vertex fields: ``(n_vertices,)``, ``(n_vertices, 3)`` or ``(n_vertices, 9)``
      (a row-major 3x3 tensor per vertex, entry ``(i, j)`` at column ``3 i + j``).
    * ``nu`` is the outward unit normal; shape operator ``B = -grad_S nu``,
      ``H = tr B``, ``K = (H^2 - B:B) / 2``, ``||B||^2 = B:B``. On the unit sphere with
      outward ``nu``: ``B = -P``, ``H = -2``, ``K = 1``; radius ``R``: ``H = -2 / R``.

Distributed meshes: the ``accumulate_*`` functions ADD the contributions of the given
cells into caller-zeroed vertex arrays (pass the cells the rank owns, then sum ghost
vertices across ranks); the finish functions (``normalize_rows_inplace``,
``update_normals_inplace``, ``curvature_from_gradient``, or ``out / mass[:, None]``) then
act per vertex. The quadric fits (normals, mean curvatures) follow the same pattern
(:func:`accumulate_quadric_fit`, then :func:`fitted_normals_from_moments` or
:func:`fitted_mean_curvatures_from_moments`).
``lumped_mass``, ``recover_scalar_gradient``, ``vertex_normals``,
``fitted_vertex_normals`` and ``curvature`` do both on a serial mesh. ``measure_mesh``
returns per-call sums and extrema for the caller to reduce.

Inputs are coerced with ``np.ascontiguousarray`` to float64 / int32. Arrays written in
place (``*_inplace`` targets and ``out`` / ``mass`` of ``accumulate_*``) are NOT coerced:
they must already be writeable C-contiguous float64 arrays of the right shape, and are
modified without copying. Wrong shapes or dtypes raise ``ValueError`` naming the argument.
"""

from __future__ import annotations

from typing import Union

import numpy as np
import numpy.typing as npt

from fluidsurf import _geometry as _g

__all__ = [
    "Curvature",
    "MeshMeasures",
    "NormalWeighting",
    "SelfIntersections",
    "SurfaceCheck",
    "QUADRIC_FIT_RCOND",
    "QUADRIC_MOMENT_COLUMNS",
    "accumulate_lumped_mass",
    "accumulate_quadric_fit",
    "accumulate_scalar_gradient",
    "accumulate_vector_gradient",
    "accumulate_vertex_normals",
    "check_surface",
    "curvature",
    "curvature_from_gradient",
    "fitted_mean_curvatures_from_moments",
    "fitted_normals_from_moments",
    "fitted_vertex_normals",
    "lumped_mass",
    "measure_mesh",
    "move_vertices_inplace",
    "move_vertices_tangentially_inplace",
    "normalize_rows_inplace",
    "quadric_fit_frame",
    "recover_scalar_gradient",
    "self_intersections",
    "tangent_frames",
    "tangential_motion_element_systems",
    "triangle_qualities",
    "update_normals_ale_inplace",
    "update_normals_inplace",
    "vertex_normals",
]

Curvature = _g.Curvature
"""Per-vertex curvature: ``shape_operator`` (n_vertices, 9), ``mean``, ``gauss``,
``norm_squared`` (n_vertices,); read-only numpy arrays."""
MeshMeasures = _g.MeshMeasures
"""``area``, ``volume``, ``edge_length_sum``, ``edge_length_max``, ``min_quality``
(``inf`` for no cells), ``edge_count`` (3 n_cells), ``n_cells`` over the given cells."""
SurfaceCheck = _g.SurfaceCheck
"""Result of :func:`check_surface`."""
SelfIntersections = _g.SelfIntersections
"""Result of :func:`self_intersections`: ``pairs`` (k, 2) int32 cell pairs (sorted,
``c0 < c1``), ``points`` (k, 3) the centroid of each pair's intersection,
``n_degenerate`` (cells with collinear vertices, left out of the search) and
``complete`` (false: the search stopped at ``max_pairs``)."""
DEFAULT_MAX_INTERSECTION_PAIRS: int = _g.DEFAULT_MAX_INTERSECTION_PAIRS
NormalWeighting = _g.NormalWeighting
"""``NormalWeighting.area`` or ``NormalWeighting.angle``."""

QUADRIC_MOMENT_COLUMNS: int = _g.QUADRIC_MOMENT_COLUMNS
"""Columns of the quadric-fit moment array (20: 15 packed matrix entries + 5 rhs)."""
QUADRIC_FIT_RCOND: float = _g.QUADRIC_FIT_RCOND
"""Rank threshold of :func:`fitted_normals_from_moments` (``lambda_min <= rcond lambda_max``
of the equilibrated system counts as rank-deficient)."""

Weighting = Union[str, "NormalWeighting"]

_INT32 = np.iinfo(np.int32)


def _coords(a: npt.ArrayLike) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _cells(cells: npt.ArrayLike) -> np.ndarray:
    """int32 C-contiguous cells; refuses non-integer dtypes and values that overflow int32."""
    arr = np.asarray(cells)
    if arr.dtype == np.int32:
        return np.ascontiguousarray(arr)
    if arr.size == 0 and arr.dtype.kind not in "iu":
        arr = arr.astype(np.int32)
    if arr.dtype.kind not in "iu":
        raise ValueError(f"cells must be an integer array of shape (n_cells, 3), "
                         f"got {arr.dtype} {arr.shape}")
    if arr.size and (arr.max() > _INT32.max or arr.min() < _INT32.min):
        raise ValueError(f"cells has values outside the int32 range: min {arr.min()}, "
                         f"max {arr.max()}")
    return np.ascontiguousarray(arr, dtype=np.int32)


def _weighting(weighting: Weighting) -> NormalWeighting:
    if isinstance(weighting, NormalWeighting):
        return weighting
    if isinstance(weighting, str) and weighting in ("area", "angle"):
        return getattr(NormalWeighting, weighting)
    raise ValueError(f"weighting must be 'area' or 'angle', got {weighting!r}")


# -- mesh motion and normal update ---------------------------------------------------------


def move_vertices_inplace(x: np.ndarray, normal_velocity: npt.ArrayLike,
                          normals: npt.ArrayLike, tau: float) -> None:
    """Moves the vertices along the normal, ``X <- X + tau V nu``, in place.

    Args:
        x: vertex coordinates, writeable C-contiguous float64 ``(n_vertices, 3)``;
            modified in place (e.g. a dolfinx ``mesh.geometry.x``).
        normal_velocity: ``V``, shape ``(n_vertices,)``.
        normals: ``nu``, shape ``(n_vertices, 3)``.
        tau: time step.
    """
    _g.move_vertices_inplace(x, _coords(normal_velocity), _coords(normals), float(tau))


def update_normals_inplace(normals: np.ndarray, gradient_sum: npt.ArrayLike,
                           mass: npt.ArrayLike, tau: float) -> None:
    """Normal update ``nu <- normalise(nu - tau gradient_sum_i / mass_i)``, in place.

    This is ``nu^m = nu^{m-1} - tau grad_S V^{m-1}`` with ``grad_S V`` by lumped L2
    projection.

    Args:
        normals: ``nu``, writeable C-contiguous float64 ``(n_vertices, 3)``; modified.
        gradient_sum: summed :func:`accumulate_scalar_gradient` of ``V``,
            ``(n_vertices, 3)``.
        mass: summed :func:`accumulate_lumped_mass`, ``(n_vertices,)``, positive.
        tau: time step.

    Raises:
        ValueError: for a non-positive mass or a row that normalises to zero.
    """
    _g.update_normals_inplace(normals, _coords(gradient_sum), _coords(mass), float(tau))


def move_vertices_tangentially_inplace(x: np.ndarray, mesh_velocity: npt.ArrayLike,
                                       tau: float) -> None:
    """Moves the vertices by a tangential mesh velocity, ``X <- X + tau w``, in place.

    With :func:`move_vertices_inplace` this is the ALE motion ``X + tau (V nu + w)``.

    Args:
        x: vertex coordinates, writeable C-contiguous float64 ``(n_vertices, 3)``.
        mesh_velocity: ``w``, shape ``(n_vertices, 3)``.
        tau: time step.
    """
    _g.move_vertices_tangentially_inplace(x, _coords(mesh_velocity), float(tau))


def update_normals_ale_inplace(normals: np.ndarray, gradient_sum: npt.ArrayLike,
                               mass: npt.ArrayLike, shape_operator: npt.ArrayLike,
                               mesh_velocity: npt.ArrayLike, tau: float) -> None:
    """Normal update of vertices that also slide with ``w``, in place:
    ``nu <- normalise(nu - tau (gradient_sum_i / mass_i + B_i w_i))``.

    A vertex moving with ``V nu + w`` carries ``nu`` along; its rate of change is the
    normal time derivative ``-grad_S V`` plus the derivative along ``w``,
    ``(grad_S nu) w = -B w``.

    Args:
        normals: ``nu``, writeable C-contiguous float64 ``(n_vertices, 3)``; modified.
        gradient_sum: summed :func:`accumulate_scalar_gradient` of ``V``.
        mass: summed :func:`accumulate_lumped_mass`, positive.
        shape_operator: ``B`` before the move, ``(n_vertices, 9)`` row-major.
        mesh_velocity: ``w``, ``(n_vertices, 3)``.
        tau: time step.

    Raises:
        ValueError: for a non-positive mass or a row that normalises to zero.
    """
    _g.update_normals_ale_inplace(normals, _coords(gradient_sum), _coords(mass),
                                  _coords(shape_operator), _coords(mesh_velocity), float(tau))


def tangent_frames(normals: npt.ArrayLike) -> np.ndarray:
    """``[t1 | t2]`` per vertex, ``(n_vertices, 6)``: the tangent vectors of
    :func:`quadric_fit_frame` of each normal (the same on every rank for the same normal).
    """
    return _g.tangent_frames(_coords(normals))


def tangential_motion_element_systems(x: npt.ArrayLike, cells: npt.ArrayLike,
                                      frames: npt.ArrayLike, targets: npt.ArrayLike,
                                      shape_weight: float, matrices: np.ndarray,
                                      rhs: np.ndarray) -> None:
    """Element systems of the tangential mesh motion (ALE), written into ``matrices``
    ``(n_cells, 36)`` and ``rhs`` ``(n_cells, 6)`` (C-contiguous float64).

    The vertices move from ``targets`` (after the normal motion) within their tangent
    planes, ``Y_i = targets_i + t1_i a_i1 + t2_i a_i2`` (``frames`` from
    :func:`tangent_frames`), so that ``sum_T int_T |grad_T Y|^2 + shape_weight sum_T
    int_Q |grad_Q Y|^2`` is least: the Dirichlet energy of the step's map on the mesh
    ``x`` (Barrett, Garcke and Nuernberg's tangential condition: the step's map as
    conformal as it can be) plus that of each triangle measured on an equilateral
    reference ``Q``, which is ``>= 2 |Y_T|`` with equality exactly for an equilateral
    ``Y_T``. The minimiser solves ``sum_j K_ij F_i^T F_j a_j = -sum_j K_ij F_i^T
    targets_j``, ``F_i = [t1_i t2_i]``; cell ``c``'s 6 x 6 block (unknowns
    ``2 k + alpha`` of its vertices ``k``, row-major) and its load are written to row
    ``c``, and summing them over the cells gives that system.
    """
    _g.tangential_motion_element_systems(_coords(x), _cells(cells), _coords(frames),
                                         _coords(targets), float(shape_weight), matrices, rhs)


# -- accumulation kernels ------------------------------------------------------------------


def accumulate_lumped_mass(x: npt.ArrayLike, cells: npt.ArrayLike, mass: np.ndarray) -> None:
    """Adds ``|T| / 3`` to ``mass[k]`` for each vertex ``k`` of each given cell ``T``.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``, the cells to accumulate (e.g. those the rank owns).
        mass: writeable C-contiguous float64 ``(n_vertices,)``, zeroed by the caller;
            added to in place.
    """
    _g.accumulate_lumped_mass(_coords(x), _cells(cells), mass)


def accumulate_scalar_gradient(x: npt.ArrayLike, cells: npt.ArrayLike, f: npt.ArrayLike,
                               out: np.ndarray) -> None:
    """Adds ``(|T| / 3) grad_T f`` to ``out[k]`` for each vertex ``k`` of each cell ``T``.

    ``grad_T f`` is the constant tangential gradient of the P1 interpolant of ``f`` on the
    flat triangle. The lumped L2 projection of ``grad_S f`` is ``out / mass[:, None]``.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        f: ``(n_vertices,)``.
        out: writeable C-contiguous float64 ``(n_vertices, 3)``; added to in place.
    """
    _g.accumulate_scalar_gradient(_coords(x), _cells(cells), _coords(f), out)


def accumulate_vector_gradient(x: npt.ArrayLike, cells: npt.ArrayLike, field: npt.ArrayLike,
                               out: np.ndarray) -> None:
    """Adds ``(|T| / 3) G_T`` to ``out[k]``, ``G_T(i, j) = d field_i / d x_j`` along ``T``.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        field: ``(n_vertices, 3)``.
        out: writeable C-contiguous float64 ``(n_vertices, 9)`` (entry ``(i, j)`` at
            column ``3 i + j``); added to in place.
    """
    _g.accumulate_vector_gradient(_coords(x), _cells(cells), _coords(field), out)


def accumulate_vertex_normals(x: npt.ArrayLike, cells: npt.ArrayLike, weighting: Weighting,
                              out: np.ndarray) -> None:
    """Adds ``w n_T`` to ``out[k]`` for each vertex ``k`` of each cell ``T``.

    ``n_T = (x1 - x0) x (x2 - x0) / |...|``; ``w`` is ``|T|`` (``"area"``) or the interior
    angle of ``T`` at ``k`` (``"angle"``). Finish with :func:`normalize_rows_inplace`.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        weighting: ``"area"`` or ``"angle"`` (or a :class:`NormalWeighting`).
        out: writeable C-contiguous float64 ``(n_vertices, 3)``; added to in place.
    """
    _g.accumulate_vertex_normals(_coords(x), _cells(cells), _weighting(weighting), out)


def accumulate_quadric_fit(x: npt.ArrayLike, cells: npt.ArrayLike,
                           provisional_normals: npt.ArrayLike, moments: np.ndarray) -> None:
    """Adds the 1-ring least-squares moments of the quadric (height-function) fit.

    For each given cell ``T``, each vertex ``i`` of ``T`` and each other vertex ``j`` of
    ``T``: with the frame ``(t1, t2, n) = quadric_fit_frame(provisional_normals[i])`` and
    ``(u, w, h)`` the coordinates of ``x[j] - x[i]`` in it, ``phi = [u^2, u w, w^2, u, w]``,
    adds ``phi phi^T`` (upper triangle, row-major, columns 0..14) and ``phi h`` (columns
    15..19) to ``moments[i]``. Weight 1 per (cell, neighbour) pair, i.e. an unweighted fit
    of ``h = a u^2 + b u w + c w^2 + d u + e w`` over the 1-ring (each neighbour counted
    through its two cells on a closed surface). Unscaled, so sums over cells and ranks are
    exact; :func:`fitted_normals_from_moments` equilibrates.

    Distributed use: ``provisional_normals`` must agree on every rank for every vertex of
    the given cells (ghost-updated); pass the owned cells, sum ghost rows of ``moments``
    across ranks, then finish.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        provisional_normals: ``(n_vertices, 3)``, e.g. angle-weighted normals; normalised
            internally, rows of the cells' vertices must be non-zero and finite.
        moments: writeable C-contiguous float64 ``(n_vertices, 20)``, zeroed by the
            caller; added to in place.

    Raises:
        ValueError: for wrong shapes, bad cell indices or a zero / non-finite provisional
            normal (``moments`` is then unchanged).
    """
    _g.accumulate_quadric_fit(_coords(x), _cells(cells), _coords(provisional_normals),
                              moments)


# -- per-vertex finish ---------------------------------------------------------------------


def normalize_rows_inplace(v: np.ndarray) -> None:
    """Normalises every row of ``v`` (writeable C-contiguous float64 ``(n, 3)``) in place.

    Raises:
        ValueError: naming the first row with zero or non-finite norm.
    """
    _g.normalize_rows_inplace(v)


def curvature_from_gradient(normals: npt.ArrayLike, gradient_sum: npt.ArrayLike,
                            mass: npt.ArrayLike) -> Curvature:
    """Curvature from the summed gradient of the normal field, per vertex.

    ``G = gradient_sum_i / mass_i``, ``P = I - nu nu^T``, ``B = -P sym(G) P``,
    ``H = tr B``, ``K = (H^2 - B:B) / 2``, ``||B||^2 = B:B``.

    Args:
        normals: unit ``nu``, ``(n_vertices, 3)``.
        gradient_sum: summed :func:`accumulate_vector_gradient` of ``nu``,
            ``(n_vertices, 9)``.
        mass: summed :func:`accumulate_lumped_mass`, ``(n_vertices,)``, positive.
    """
    return _g.curvature_from_gradient(_coords(normals), _coords(gradient_sum), _coords(mass))


def quadric_fit_frame(provisional_normal: npt.ArrayLike) -> np.ndarray:
    """Deterministic tangent frame of a vertex, rows ``t1, t2, n``, shape ``(3, 3)``.

    ``n = v / |v|``; ``e_k`` the axis with the smallest ``|n_k|`` (first on ties);
    ``t1 = normalise(e_k x n)``, ``t2 = n x t1``. Depends on ``v`` only, so all ranks agree.
    """
    return _g.quadric_fit_frame(_coords(provisional_normal))


def fitted_normals_from_moments(provisional_normals: npt.ArrayLike,
                                moments: npt.ArrayLike) -> np.ndarray:
    """Unit normals of the fitted quadric graphs, ``(n_vertices, 3)``, per vertex.

    From the summed moments ``(M, r)`` of :func:`accumulate_quadric_fit`: equilibrate with
    ``S = diag(M)^(-1/2)`` and solve ``(S M S) y = S r``, ``[a, b, c, d, e] = S y``; if
    that is rank-deficient (valence < 5, degenerate 1-ring; threshold
    :data:`QUADRIC_FIT_RCOND`), use the plane fit ``h = d u + e w`` from the lower-right
    2x2 block and ``r[3:5]``; if that fails too (zero moments), ``d = e = 0``. Result
    ``normalise(n - d t1 - e t2)`` in the frame of :func:`quadric_fit_frame`: O(h^2)
    accurate on smooth surfaces (O(h) where the plane fallback is used).

    Args:
        provisional_normals: the ``(n_vertices, 3)`` array given to the accumulation.
        moments: summed moments, ``(n_vertices, 20)``.
    """
    return _g.fitted_normals_from_moments(_coords(provisional_normals), _coords(moments))


def fitted_mean_curvatures_from_moments(
        moments: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Mean curvature of each vertex's fitted quadric graph, and where the fit exists.

    From the summed moments of :func:`accumulate_quadric_fit`, per vertex the coefficients
    ``[a, b, c, d, e]`` of the same equilibrated 5x5 solve as
    :func:`fitted_normals_from_moments` (so ``fitted`` is exactly where that function uses
    the quadric, not its plane fallback), and ``H = tr B`` of the graph
    ``h = a u^2 + b u w + c w^2 + d u + e w`` at ``u = w = 0``::

        H = ((1 + e^2) 2a - 2 d e b + (1 + d^2) 2c) / (1 + d^2 + e^2)^(3/2)

    with the normal on the side of the provisional normals (outward: unit sphere ``-2``).
    Frame-invariant, so the frames are not needed; exact on a quadric graph over the
    frame's tangent plane.

    Args:
        moments: summed moments, ``(n_vertices, 20)``.

    Returns:
        ``(mean, fitted)``: float64 ``(n_vertices,)``, ``NaN`` where not fitted (valence
        < 5, degenerate 1-ring, zero moments; threshold :data:`QUADRIC_FIT_RCOND`), and
        bool ``(n_vertices,)``.
    """
    return _g.fitted_mean_curvatures_from_moments(_coords(moments))


# -- serial conveniences -------------------------------------------------------------------


def lumped_mass(x: npt.ArrayLike, cells: npt.ArrayLike) -> np.ndarray:
    """Lumped P1 mass per vertex, ``(n_vertices,)`` (sum of ``|T| / 3``)."""
    return _g.lumped_mass(_coords(x), _cells(cells))


def recover_scalar_gradient(x: npt.ArrayLike, cells: npt.ArrayLike,
                            f: npt.ArrayLike) -> np.ndarray:
    """Lumped L2 projection of ``grad_S f`` onto P1 vectors, ``(n_vertices, 3)``.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        f: ``(n_vertices,)``.
    """
    return _g.recover_scalar_gradient(_coords(x), _cells(cells), _coords(f))


def vertex_normals(x: npt.ArrayLike, cells: npt.ArrayLike,
                   weighting: Weighting = "angle") -> np.ndarray:
    """Unit vertex normals, ``(n_vertices, 3)``: normalised weighted sum of cell normals.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``; outward orientation gives outward normals.
        weighting: ``"angle"`` (default, interior angle) or ``"area"`` (``|T|``).
    """
    return _g.vertex_normals(_coords(x), _cells(cells), _weighting(weighting))


def fitted_vertex_normals(x: npt.ArrayLike, cells: npt.ArrayLike, passes: int = 2) -> np.ndarray:
    """Quadric-fitted unit vertex normals on a serial mesh, ``(n_vertices, 3)``.

    Starts from the angle-weighted :func:`vertex_normals`, then ``passes`` times
    :func:`accumulate_quadric_fit` over all cells + :func:`fitted_normals_from_moments`,
    each pass using the previous normals as the provisional ones (the second pass removes
    most of the dependence of the frame on the O(h) starting normal). Pointwise O(h^2) on
    smooth surfaces with 1-ring valence >= 5, against O(h) for averaged cell normals.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``; outward orientation gives outward normals.
        passes: number of fit passes, >= 0 (0 returns the angle-weighted normals).
    """
    if isinstance(passes, bool) or int(passes) != passes:
        raise ValueError(f"passes must be a non-negative integer, got {passes!r}")
    return _g.fitted_vertex_normals(_coords(x), _cells(cells), int(passes))


def curvature(x: npt.ArrayLike, cells: npt.ArrayLike, normals: npt.ArrayLike) -> Curvature:
    """Curvature from ``B = -grad_S nu`` (lumped projection) for unit ``normals``.

    Args:
        x: ``(n_vertices, 3)``.
        cells: ``(n_cells, 3)``.
        normals: unit outward ``nu``, ``(n_vertices, 3)``.
    """
    return _g.curvature(_coords(x), _cells(cells), _coords(normals))


# -- measures and validation ---------------------------------------------------------------


def measure_mesh(x: npt.ArrayLike, cells: npt.ArrayLike) -> MeshMeasures:
    """Area, signed volume ``sum x0.(x1 x x2) / 6``, edge statistics, min quality.

    Over the given cells only; edges are counted per cell (twice on a closed surface),
    so ``edge_length_sum / edge_count`` is the mean edge length.
    """
    return _g.measure_mesh(_coords(x), _cells(cells))


def triangle_qualities(x: npt.ArrayLike, cells: npt.ArrayLike) -> np.ndarray:
    """``q = 4 sqrt(3) |T| / (l0^2 + l1^2 + l2^2)`` per cell, ``(n_cells,)``; 1 = equilateral."""
    return _g.triangle_qualities(_coords(x), _cells(cells))


def check_surface(x: npt.ArrayLike, cells: npt.ArrayLike) -> SurfaceCheck:
    """Validates a whole serial closed oriented surface.

    Checks, stopping at the first failure (``problem`` code): ``"empty"``,
    ``"index_out_of_range"``, ``"non_finite_coordinates"``, ``"degenerate_triangle"``,
    ``"duplicate_triangle"``, ``"open_surface"``, ``"non_manifold_edge"``,
    ``"inconsistent_orientation"``, ``"non_manifold_vertex"``. ``message`` names the
    offending indices. If all pass, ``ok`` is true and the counts,
    ``euler_characteristic``, ``n_components``, ``signed_volume`` and ``inward`` are set
    (inward surfaces are not rejected).
    """
    return _g.check_surface(_coords(x), _cells(cells))


def self_intersections(x: npt.ArrayLike, cells: npt.ArrayLike,
                       max_pairs: int = DEFAULT_MAX_INTERSECTION_PAIRS) -> SelfIntersections:
    """The pairs of triangles of a serial surface that intersect (CGAL's
    Polygon_mesh_processing::self_intersections), at most ``max_pairs``.

    Neighbours that only share their vertex or edge do not count. A mesh with a few
    pairs costs about what one without does, and the cap keeps a badly broken one cheap
    (its cost: docs/performance.md, "Figures behind the code's choices").
    """
    return _g.self_intersections(_coords(x), _cells(cells), max_pairs)
