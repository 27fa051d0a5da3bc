"""The C++ geometry kernels against short vectorised NumPy references (no dolfinx, no gmsh).

The references use independent formulas where possible (tangential gradients through the
pseudo-inverse of the cell Jacobian instead of the rotated-edge formula of the C++ code).
Agreement is required to 1e-12 relative to the size of the reference.
"""

from __future__ import annotations

import numpy as np
import pytest

from fluidsurf import _geometry, geometry

RTOL = 1e-12


# -- meshes --------------------------------------------------------------------------------


def icosphere(levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Subdivided icosahedron on the unit sphere, outward-oriented."""
    t = (1.0 + 5.0**0.5) / 2.0
    x = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t),
         (0, 1, -t), (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    x = [np.array(p, dtype=float) / np.linalg.norm(p) for p in x]
    cells = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
             (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
             (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    for _ in range(levels):
        mid: dict[tuple[int, int], int] = {}

        def midpoint(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in mid:
                p = x[a] + x[b]
                x.append(p / np.linalg.norm(p))
                mid[key] = len(x) - 1
            return mid[key]

        refined = []
        for a, b, c in cells:
            ab, bc, ca = midpoint(a, b), midpoint(b, c), midpoint(c, a)
            refined += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        cells = refined
    return np.array(x), np.array(cells, dtype=np.int32)


@pytest.fixture(scope="module")
def mesh():
    """A randomly perturbed level-3 icosphere (642 vertices) and smooth vertex fields."""
    rng = np.random.default_rng(12345)
    x, cells = icosphere(3)
    x = x * (1.0 + 0.05 * rng.standard_normal(len(x)))[:, None]
    x = x + 0.01 * rng.standard_normal(x.shape)
    normals = x / np.linalg.norm(x, axis=1)[:, None]
    normals = normals + 0.05 * rng.standard_normal(x.shape)
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    f = np.sin(2 * x[:, 0]) + x[:, 1] * x[:, 2]
    return np.ascontiguousarray(x), cells, np.ascontiguousarray(normals), f


def assert_close(actual, reference, rtol=RTOL):
    actual, reference = np.asarray(actual), np.asarray(reference)
    assert actual.shape == reference.shape
    scale = max(np.max(np.abs(reference)), 1e-300)
    err = np.max(np.abs(actual - reference))
    assert err <= rtol * scale, f"max error {err:.3e} > {rtol:g} * {scale:.3e}"


# -- NumPy references ----------------------------------------------------------------------


def ref_areas(x, cells):
    p = x[cells]
    return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)


def ref_mass(x, cells):
    mass = np.zeros(len(x))
    np.add.at(mass, cells, np.repeat(ref_areas(x, cells)[:, None] / 3.0, 3, axis=1))
    return mass


def ref_cell_gradients(x, cells, values):
    """Tangential gradient on each flat cell: G = D (J^T J)^{-1} J^T, J = [x1-x0, x2-x0].

    values: (n_vertices,) -> (n_cells, 3); (n_vertices, 3) -> (n_cells, 3, 3) with
    G[c, i, j] = d values_i / d x_j.
    """
    p = x[cells]
    jac = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=2)  # (c, 3, 2)
    pinv = np.linalg.inv(np.einsum("cki,ckj->cij", jac, jac)) @ jac.transpose(0, 2, 1)
    v = values[cells]  # (c, 3) or (c, 3, 3)
    if v.ndim == 2:
        d = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]], axis=1)  # (c, 2)
        return np.einsum("ck,ckj->cj", d, pinv)
    d = np.stack([v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]], axis=2)  # (c, 3 comps, 2)
    return np.einsum("cik,ckj->cij", d, pinv)


def ref_accumulate(x, cells, per_cell):
    """sum over cells of (|T|/3) * per_cell value, added to each of the cell's vertices."""
    weighted = per_cell.reshape(len(cells), -1) * (ref_areas(x, cells) / 3.0)[:, None]
    out = np.zeros((len(x), weighted.shape[1]))
    for k in range(3):
        np.add.at(out, cells[:, k], weighted)
    return out


def ref_curvature(normals, gradient_sum, mass):
    g = gradient_sum.reshape(-1, 3, 3) / mass[:, None, None]
    p = np.eye(3)[None] - normals[:, :, None] * normals[:, None, :]
    b = -p @ (0.5 * (g + g.transpose(0, 2, 1))) @ p
    h = np.trace(b, axis1=1, axis2=2)
    bb = np.sum(b * b, axis=(1, 2))
    return b.reshape(-1, 9), h, 0.5 * (h * h - bb), bb


def ref_vertex_normals(x, cells, weighting):
    p = x[cells]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    twice_area = np.linalg.norm(n, axis=1)
    unit = n / twice_area[:, None]
    out = np.zeros_like(x)
    for k in range(3):
        if weighting == "area":
            w = 0.5 * twice_area
        else:
            a = p[:, (k + 1) % 3] - p[:, k]
            b = p[:, (k + 2) % 3] - p[:, k]
            cos = np.sum(a * b, axis=1) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
            w = np.arccos(np.clip(cos, -1.0, 1.0))
        np.add.at(out, cells[:, k], w[:, None] * unit)
    return out


def ref_qualities(x, cells):
    p = x[cells]
    l2 = sum(np.sum((p[:, (k + 1) % 3] - p[:, k]) ** 2, axis=1) for k in range(3))
    return 4.0 * np.sqrt(3.0) * ref_areas(x, cells) / l2


# -- agreement with the references ---------------------------------------------------------


def test_lumped_mass(mesh):
    x, cells, _, _ = mesh
    assert_close(geometry.lumped_mass(x, cells), ref_mass(x, cells))
    mass = np.zeros(len(x))
    geometry.accumulate_lumped_mass(x, cells, mass)
    assert_close(mass, ref_mass(x, cells))


def test_scalar_gradient_recovery(mesh):
    x, cells, _, f = mesh
    reference = ref_accumulate(x, cells, ref_cell_gradients(x, cells, f))
    out = np.zeros((len(x), 3))
    geometry.accumulate_scalar_gradient(x, cells, f, out)
    assert_close(out, reference)
    assert_close(geometry.recover_scalar_gradient(x, cells, f),
                 reference / ref_mass(x, cells)[:, None])


def test_vector_gradient_and_curvature(mesh):
    x, cells, normals, _ = mesh
    gradient_sum = ref_accumulate(x, cells, ref_cell_gradients(x, cells, normals))
    out = np.zeros((len(x), 9))
    geometry.accumulate_vector_gradient(x, cells, normals, out)
    assert_close(out, gradient_sum)

    b, h, k, bb = ref_curvature(normals, gradient_sum, ref_mass(x, cells))
    for c in (geometry.curvature_from_gradient(normals, out, ref_mass(x, cells)),
              geometry.curvature(x, cells, normals)):
        assert isinstance(c, geometry.Curvature)
        assert c.shape_operator.shape == (len(x), 9) and c.mean.shape == (len(x),)
        assert_close(c.shape_operator, b)
        assert_close(c.mean, h)
        assert_close(c.gauss, k)
        assert_close(c.norm_squared, bb)


@pytest.mark.parametrize("weighting", ["area", "angle"])
def test_vertex_normals(mesh, weighting):
    x, cells, _, _ = mesh
    reference = ref_vertex_normals(x, cells, weighting)
    out = np.zeros_like(x)
    geometry.accumulate_vertex_normals(x, cells, weighting, out)
    assert_close(out, reference)
    assert_close(geometry.vertex_normals(x, cells, weighting),
                 reference / np.linalg.norm(reference, axis=1)[:, None])
    enum_value = getattr(geometry.NormalWeighting, weighting)
    assert_close(geometry.vertex_normals(x, cells, enum_value),
                 geometry.vertex_normals(x, cells, weighting))


def test_measure_mesh_and_qualities(mesh):
    x, cells, _, _ = mesh
    p = x[cells]
    lengths = np.stack([np.linalg.norm(p[:, (k + 1) % 3] - p[:, k], axis=1) for k in range(3)])
    m = geometry.measure_mesh(x, cells)
    assert isinstance(m, geometry.MeshMeasures)
    assert m.area == pytest.approx(ref_areas(x, cells).sum(), rel=RTOL)
    volume = np.sum(np.einsum("ci,ci->c", p[:, 0], np.cross(p[:, 1], p[:, 2]))) / 6.0
    assert m.volume == pytest.approx(volume, rel=RTOL)
    assert m.volume > 0
    assert m.edge_length_sum == pytest.approx(lengths.sum(), rel=RTOL)
    assert m.edge_length_max == pytest.approx(lengths.max(), rel=RTOL)
    assert m.edge_count == 3 * len(cells) and m.n_cells == len(cells)
    q = geometry.triangle_qualities(x, cells)
    assert_close(q, ref_qualities(x, cells))
    assert m.min_quality == pytest.approx(q.min(), rel=RTOL)
    assert 0 < q.min() and q.max() <= 1.0

    flipped = geometry.measure_mesh(x, cells[:, ::-1])
    assert flipped.volume == pytest.approx(-m.volume, rel=RTOL)


def test_update_normals(mesh):
    x, cells, normals, f = mesh
    mass = ref_mass(x, cells)
    gradient_sum = ref_accumulate(x, cells, ref_cell_gradients(x, cells, f))
    tau = 0.03
    expected = normals - tau * gradient_sum / mass[:, None]
    expected /= np.linalg.norm(expected, axis=1)[:, None]
    nu = normals.copy()
    geometry.update_normals_inplace(nu, gradient_sum, mass, tau)
    assert_close(nu, expected)


def test_move_vertices(mesh):
    x, _, normals, f = mesh
    moved = x.copy()
    geometry.move_vertices_inplace(moved, f, normals, 0.1)
    assert_close(moved, x + 0.1 * f[:, None] * normals)


def test_accumulation_is_partition_independent(mesh):
    """Two 'ranks' owning halves of the cells sum to the serial result."""
    x, cells, normals, f = mesh
    halves = (cells[: len(cells) // 3], cells[len(cells) // 3:])
    mass, grad, tensor = np.zeros(len(x)), np.zeros((len(x), 3)), np.zeros((len(x), 9))
    for part in halves:
        geometry.accumulate_lumped_mass(x, part, mass)
        geometry.accumulate_scalar_gradient(x, part, f, grad)
        geometry.accumulate_vector_gradient(x, part, normals, tensor)
    assert_close(mass, ref_mass(x, cells))
    assert_close(grad / mass[:, None], geometry.recover_scalar_gradient(x, cells, f))
    assert_close(geometry.curvature_from_gradient(normals, tensor, mass).mean,
                 geometry.curvature(x, cells, normals).mean)


def test_unit_sphere_curvature_is_close():
    x, cells = icosphere(4)
    c = geometry.curvature(x, cells, x)
    assert np.max(np.abs(c.mean + 2.0)) < 5e-3
    assert np.max(np.abs(c.gauss - 1.0)) < 5e-3


# -- in place means in place ---------------------------------------------------------------


def test_inplace_functions_modify_the_passed_array(mesh):
    x, cells, normals, f = mesh
    moved = x.copy()
    address = moved.__array_interface__["data"][0]
    geometry.move_vertices_inplace(moved, f, normals, 0.5)
    assert moved.__array_interface__["data"][0] == address
    assert not np.allclose(moved, x)

    # A contiguous view of a larger buffer: the base buffer changes.
    base = np.zeros(3 * len(x) + 6)
    view = base[3:-3].reshape(-1, 3)
    geometry.accumulate_vertex_normals(x, cells, "area", view)
    assert np.any(base[3:-3] != 0) and np.all(base[:3] == 0) and np.all(base[-3:] == 0)

    # Accumulation adds to what is there.
    mass = np.ones(len(x))
    geometry.accumulate_lumped_mass(x, cells, mass)
    assert_close(mass, 1.0 + ref_mass(x, cells))

    v = np.array([[3.0, 0.0, 4.0], [0.0, 2.0, 0.0]])
    geometry.normalize_rows_inplace(v)
    assert_close(v, [[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]])

    nu = normals.copy()
    geometry.update_normals_inplace(nu, np.ones_like(x), ref_mass(x, cells), 1e-3)
    assert not np.array_equal(nu, normals)


@pytest.mark.parametrize("bad, fragment", [
    (lambda x: x.astype(np.float32), "float32"),
    (lambda x: np.asfortranarray(x), "C-contiguous"),
    (lambda x: x[::2], "C-contiguous"),
    (lambda x: x.tolist(), "list"),
    (lambda x: x[:, :2].copy(), "(n_vertices, 3)"),
])
def test_inplace_arguments_are_not_coerced(mesh, bad, fragment):
    x, _, normals, f = mesh
    target = bad(x.copy())
    with pytest.raises(ValueError, match="x must be") as info:
        geometry.move_vertices_inplace(target, f, normals, 0.1)
    assert fragment in str(info.value)


def test_readonly_inplace_argument_is_refused(mesh):
    x, cells, _, _ = mesh
    mass = np.zeros(len(x))
    mass.setflags(write=False)
    with pytest.raises(ValueError, match="mass must be writeable"):
        geometry.accumulate_lumped_mass(x, cells, mass)


def test_wrong_dtype_or_shape_names_the_argument(mesh):
    x, cells, normals, f = mesh
    with pytest.raises(ValueError) as info:
        _geometry.lumped_mass(x, np.zeros((10, 4), dtype=np.int64))
    assert str(info.value) == ("cells must be an int32 array of shape (n_cells, 3), "
                               "got int64 (10, 4)")
    with pytest.raises(ValueError, match=r"^cells must be .*got int32 \(10, 4\)"):
        geometry.lumped_mass(x, np.zeros((10, 4), dtype=np.int64))
    with pytest.raises(ValueError, match="cells must be an integer array"):
        geometry.lumped_mass(x, cells.astype(float))
    with pytest.raises(ValueError, match="int32 range"):
        geometry.lumped_mass(x, cells.astype(np.int64) + 2**31)
    with pytest.raises(ValueError, match=r"^x must be .*\(n_vertices, 3\)"):
        geometry.lumped_mass(x[:, :2], cells)
    with pytest.raises(ValueError, match=rf"^f must be .* with {len(x)} rows"):
        geometry.recover_scalar_gradient(x, cells, f[:-1])
    with pytest.raises(ValueError, match=r"^normals must be"):
        geometry.curvature(x, cells, normals[:-1])
    with pytest.raises(ValueError, match=r"^out must be .*\(n_vertices, 9\)"):
        geometry.accumulate_vector_gradient(x, cells, normals, np.zeros((len(x), 3)))
    with pytest.raises(ValueError, match="weighting must be 'area' or 'angle'"):
        geometry.vertex_normals(x, cells, "uniform")
    bad_cells = cells.copy()
    bad_cells[5, 2] = len(x)
    with pytest.raises(ValueError, match=r"cells\[5, 2\]"):
        geometry.lumped_mass(x, bad_cells)
    rows = np.array([[2.0, 0, 0], [0, 0, 0]])
    with pytest.raises(ValueError, match="row 1"):
        geometry.normalize_rows_inplace(rows)
    assert rows[0, 0] == 2.0  # left unchanged on failure
    with pytest.raises(ValueError, match=r"mass\[0\]"):
        geometry.curvature_from_gradient(normals, np.zeros((len(x), 9)), np.zeros(len(x)))


# -- check_surface through Python ----------------------------------------------------------


def test_check_surface_from_python():
    x, cells = icosphere(2)
    ok = geometry.check_surface(x, cells)
    assert isinstance(ok, geometry.SurfaceCheck)
    assert ok.ok and ok.problem == "" and ok.euler_characteristic == 2
    assert ok.n_components == 1 and not ok.inward and ok.signed_volume > 0
    assert ok.n_edges == 3 * len(cells) // 2 and ok.n_vertices_used == len(x)

    inward = geometry.check_surface(x, cells[:, ::-1])
    assert inward.ok and inward.inward and inward.signed_volume < 0

    opened = geometry.check_surface(x, cells[1:])
    assert not opened.ok and opened.problem == "open_surface"
    assert "3 boundary edges" in opened.message

    flipped = cells.copy()
    flipped[7] = flipped[7, ::-1]
    bad = geometry.check_surface(x, flipped)
    assert bad.problem == "inconsistent_orientation" and " 7 " in bad.message

    assert geometry.check_surface(x, np.zeros((0, 3), np.int32)).problem == "empty"

    far = x.copy()
    far[17, 1] = -1e300  # finite, but its areas and volume are not
    bad = geometry.check_surface(far, cells)
    assert bad.problem == "coordinates_too_large"
    assert bad.message.startswith("vertex 17 has coordinate -1e+300: coordinates beyond 1e+100")
    assert _geometry.MAX_COORDINATE == 1e100


# -- self_intersections (CGAL) through Python ----------------------------------------------


def test_self_intersections_from_python():
    x, cells = icosphere(2)
    none = _geometry.self_intersections(x, cells)
    assert none.pairs.shape == (0, 2) and none.points.shape == (0, 3)
    assert none.complete and none.n_degenerate == 0

    pushed = x.copy()
    pushed[0] *= -1.5
    found = _geometry.self_intersections(pushed, cells)
    assert found.pairs.dtype == np.int32 and found.pairs.shape == (10, 2)
    assert found.points.shape == (10, 3) and found.complete
    assert np.all(found.pairs[:, 0] < found.pairs[:, 1])
    assert np.all(np.diff(found.pairs[:, 0]) >= 0)  # sorted
    # each pair: one stretched cell of vertex 0, one of its antipode's (vertex 3) fan
    touches = np.isin(cells[found.pairs], [0]).any(axis=2)
    assert np.all(touches.sum(axis=1) == 1)
    assert np.all(np.isin(cells[found.pairs][~touches].reshape(-1, 3), [3]).any(axis=1))

    capped = _geometry.self_intersections(pushed, cells, 3)
    assert capped.pairs.shape == (3, 2) and not capped.complete
    with pytest.raises(ValueError, match="max_pairs"):
        _geometry.self_intersections(pushed, cells, 0)
    with pytest.raises(ValueError, match="non-finite"):
        _geometry.self_intersections(np.where(pushed == pushed[5, 0], np.nan, pushed), cells)
    flipped = cells.copy()
    flipped[7] = flipped[7, ::-1]
    with pytest.raises(ValueError, match="cell 7 "):
        _geometry.self_intersections(x, flipped)


# -- quadric-fitted normals ----------------------------------------------------------------


def jittered_icosphere(levels: int, seed: int = 2024) -> tuple[np.ndarray, np.ndarray]:
    """Icosphere with vertices moved tangentially by 0.2 h (random direction), re-projected."""
    x, cells = icosphere(levels)
    p = x[cells]
    h = np.mean(np.linalg.norm(p[:, [1, 2, 0]] - p, axis=2))
    g = np.random.default_rng(seed).standard_normal(x.shape)
    g -= np.sum(g * x, axis=1)[:, None] * x
    x = x + 0.2 * h * g / np.linalg.norm(g, axis=1)[:, None]
    return np.ascontiguousarray(x / np.linalg.norm(x, axis=1)[:, None]), cells


def ref_frames(normals):
    """(t1, t2, n) rows per vertex: e_k = axis of smallest |n_k|, t1 = e_k x n / |...|."""
    n = normals / np.linalg.norm(normals, axis=1)[:, None]
    e = np.eye(3)[np.argmin(np.abs(n), axis=1)]
    t1 = np.cross(e, n)
    t1 /= np.linalg.norm(t1, axis=1)[:, None]
    return t1, np.cross(n, t1), n


def ref_quadric_moments(x, cells, provisional):
    t1, t2, n = ref_frames(provisional)
    mat, rhs = np.zeros((len(x), 5, 5)), np.zeros((len(x), 5))
    for k in range(3):
        for m in (1, 2):
            i, j = cells[:, k], cells[:, (k + m) % 3]
            d = x[j] - x[i]
            u, w, h = (np.sum(d * t[i], axis=1) for t in (t1, t2, n))
            phi = np.stack([u * u, u * w, w * w, u, w], axis=1)
            np.add.at(mat, i, phi[:, :, None] * phi[:, None, :])
            np.add.at(rhs, i, phi * h[:, None])
    upper = np.triu_indices(5)  # row-major order of the upper triangle
    return np.hstack([mat[:, upper[0], upper[1]], rhs])


def ref_solve_equilibrated(m, r, rcond):
    d = np.diag(m)
    if not np.all(d > 0):
        return None
    s = 1.0 / np.sqrt(d)
    lam = np.linalg.eigvalsh(s[:, None] * m * s[None, :])
    if not lam[0] > rcond * lam[-1]:
        return None
    return s * np.linalg.solve(s[:, None] * m * s[None, :], s * r)


def ref_fitted_normals(provisional, moments):
    t1, t2, n = ref_frames(provisional)
    upper = np.triu_indices(5)
    out = np.empty_like(n)
    for v in range(len(n)):
        m = np.zeros((5, 5))
        m[upper] = moments[v, :15]
        m = m + np.triu(m, 1).T
        r = moments[v, 15:]
        c = ref_solve_equilibrated(m, r, geometry.QUADRIC_FIT_RCOND)
        if c is not None:
            slope = c[3:]
        else:
            c2 = ref_solve_equilibrated(m[3:, 3:], r[3:], geometry.QUADRIC_FIT_RCOND)
            slope = c2 if c2 is not None else np.zeros(2)
        nu = n[v] - slope[0] * t1[v] - slope[1] * t2[v]
        out[v] = nu / np.linalg.norm(nu)
    return out


@pytest.fixture(scope="module")
def jittered():
    return jittered_icosphere(3)


def test_quadric_fit_frame_matches_reference(jittered):
    x, _ = jittered
    t1, t2, n = ref_frames(x)
    for v in range(0, len(x), 37):
        assert_close(geometry.quadric_fit_frame(x[v]), np.stack([t1[v], t2[v], n[v]]), 1e-15)


def test_quadric_fit_matches_numpy_reference(jittered):
    x, cells = jittered
    provisional = geometry.vertex_normals(x, cells, "angle")
    moments = np.zeros((len(x), geometry.QUADRIC_MOMENT_COLUMNS))
    geometry.accumulate_quadric_fit(x, cells, provisional, moments)
    reference = ref_quadric_moments(x, cells, provisional)
    assert_close(moments, reference, 1e-10)
    fitted = geometry.fitted_normals_from_moments(provisional, moments)
    assert_close(fitted, ref_fitted_normals(provisional, reference), 1e-10)
    # Pointwise much better than the provisional normal (exact normal of the sphere: x).
    err_fit = np.max(np.linalg.norm(fitted - x, axis=1))
    err_angle = np.max(np.linalg.norm(provisional - x, axis=1))
    assert err_fit < 0.05 * err_angle


def test_quadric_fit_fallback_matches_reference():
    """Tetrahedron (valence 3): plane-fit fallback, same as the reference."""
    x = np.array([[1.3, 1, 1], [1, -1, -1], [-1, 1, -1.2], [-1, -1, 1]], dtype=float)
    cells = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], dtype=np.int32)
    provisional = geometry.vertex_normals(x, cells)
    moments = np.zeros((4, 20))
    geometry.accumulate_quadric_fit(x, cells, provisional, moments)
    fitted = geometry.fitted_normals_from_moments(provisional, moments)
    assert np.all(np.isfinite(fitted))
    assert_close(np.linalg.norm(fitted, axis=1), np.ones(4))
    reference = ref_fitted_normals(provisional, ref_quadric_moments(x, cells, provisional))
    assert_close(fitted, reference, 1e-10)


def test_fitted_vertex_normals_is_accumulate_plus_finish(jittered):
    x, cells = jittered
    for passes in (0, 1, 2, 3):
        normals = geometry.vertex_normals(x, cells, "angle")
        for _ in range(passes):
            moments = np.zeros((len(x), 20))
            geometry.accumulate_quadric_fit(x, cells, normals, moments)
            normals = geometry.fitted_normals_from_moments(normals, moments)
        assert_close(geometry.fitted_vertex_normals(x, cells, passes), normals, 1e-14)
    assert_close(geometry.fitted_vertex_normals(x, cells),
                 geometry.fitted_vertex_normals(x, cells, passes=2), 0.0)


def test_quadric_fit_is_partition_independent(jittered):
    x, cells = jittered
    provisional = geometry.vertex_normals(x, cells)
    full, split = np.zeros((len(x), 20)), np.zeros((len(x), 20))
    geometry.accumulate_quadric_fit(x, cells, provisional, full)
    for part in (cells[::2], cells[1::2]):
        geometry.accumulate_quadric_fit(x, part, provisional, split)
    assert_close(split, full, 1e-14)
    assert_close(geometry.fitted_normals_from_moments(provisional, split),
                 geometry.fitted_normals_from_moments(provisional, full), 1e-12)


def test_quadric_fit_argument_checks(jittered):
    x, cells = jittered
    with pytest.raises(ValueError, match=r"^moments must be .*\(n_vertices, 20\)"):
        geometry.accumulate_quadric_fit(x, cells, x, np.zeros((len(x), 9)))
    with pytest.raises(ValueError, match=r"^moments must be a writeable"):
        geometry.accumulate_quadric_fit(x, cells, x, np.zeros((len(x), 20), dtype=np.float32))
    with pytest.raises(ValueError, match=rf"^moments must be .* with {len(x) - 1} rows"):
        geometry.fitted_normals_from_moments(x[:-1], np.zeros((len(x), 20)))
    with pytest.raises(ValueError, match=r"^provisional_normals must be .* rows"):
        geometry.accumulate_quadric_fit(x, cells, x[:-1], np.zeros((len(x), 20)))
    bad = x.copy()
    bad[4] = 0.0
    moments = np.zeros((len(x), 20))
    with pytest.raises(ValueError, match="provisional_normals row 4"):
        geometry.accumulate_quadric_fit(x, cells, bad, moments)
    assert not moments.any()
    with pytest.raises(ValueError, match="passes must be >= 0"):
        geometry.fitted_vertex_normals(x, cells, -1)
    with pytest.raises(ValueError, match="passes must be a non-negative integer"):
        geometry.fitted_vertex_normals(x, cells, 1.5)


def ref_fitted_mean_curvatures(moments):
    """H = tr B at the vertex of each determined 5x5 fit (NaN elsewhere), and the mask."""
    upper = np.triu_indices(5)
    mean, fitted = np.full(len(moments), np.nan), np.zeros(len(moments), dtype=bool)
    for v in range(len(moments)):
        m = np.zeros((5, 5))
        m[upper] = moments[v, :15]
        m = m + np.triu(m, 1).T
        c = ref_solve_equilibrated(m, moments[v, 15:], geometry.QUADRIC_FIT_RCOND)
        if c is not None:
            a, b, cc, d, e = c
            mean[v] = ((1 + e * e) * 2 * a - 2 * d * e * b + (1 + d * d) * 2 * cc) / (
                1 + d * d + e * e) ** 1.5
            fitted[v] = True
    return mean, fitted


def test_fitted_mean_curvatures_match_numpy_reference(jittered):
    """On the jittered sphere (every vertex fitted, H near -2) and on the tetrahedron
    (valence 3: none), with a zero row (a vertex in no cell) appended."""
    x, cells = jittered
    provisional = geometry.vertex_normals(x, cells, "angle")
    moments = np.zeros((len(x) + 1, geometry.QUADRIC_MOMENT_COLUMNS))
    geometry.accumulate_quadric_fit(x, cells, provisional, moments[:-1])
    mean, fitted = geometry.fitted_mean_curvatures_from_moments(moments)
    assert mean.dtype == np.float64 and fitted.dtype == np.bool_
    reference, reference_fitted = ref_fitted_mean_curvatures(moments)
    assert np.array_equal(fitted, reference_fitted)
    assert fitted[:-1].all() and not fitted[-1] and np.isnan(mean[-1])
    assert_close(mean[:-1], reference[:-1], 1e-10)
    assert np.max(np.abs(mean[:-1] + 2.0)) < 0.1
    tx = np.array([[1.3, 1, 1], [1, -1, -1], [-1, 1, -1.2], [-1, -1, 1]], dtype=float)
    tcells = np.array([[0, 1, 2], [0, 3, 1], [0, 2, 3], [1, 3, 2]], dtype=np.int32)
    tmoments = np.zeros((4, 20))
    geometry.accumulate_quadric_fit(tx, tcells, tx, tmoments)
    tmean, tfitted = geometry.fitted_mean_curvatures_from_moments(tmoments)
    assert not tfitted.any() and np.isnan(tmean).all()
    with pytest.raises(ValueError, match=r"^moments must be .*\(n_vertices, 20\)"):
        geometry.fitted_mean_curvatures_from_moments(np.zeros((len(x), 15)))
