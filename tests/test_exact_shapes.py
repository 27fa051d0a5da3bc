"""The closed forms the curvature tests compare against, checked against textbook formulas."""

import numpy as np
import pytest

from fluidsurf.solver import exact

rng = np.random.default_rng(1)


def unit_vectors(n):
    u = rng.normal(size=(n, 3))
    return u / np.linalg.norm(u, axis=1)[:, None]


def test_sphere_sign_convention():
    x = 2.5 * unit_vectors(20)
    normal, mean, gauss = exact.Sphere(2.5).curvature(x)
    assert np.allclose(normal, x / 2.5)
    assert np.allclose(mean, -2 / 2.5) and np.allclose(gauss, 1 / 2.5**2)


def test_ellipsoid_against_textbook_formulas():
    a, b, c = 1.0, 0.8, 0.6
    x = unit_vectors(50) * [a, b, c]
    _, mean, gauss = exact.Ellipsoid(a, b, c).curvature(x)
    s = np.sum(x**2 / np.array([a, b, c]) ** 4, axis=1)
    assert np.allclose(gauss, 1 / ((a * b * c) ** 2 * s**2), rtol=1e-12)
    assert np.allclose(mean, (np.sum(x**2, axis=1) - a * a - b * b - c * c)
                       / ((a * b * c) ** 2 * s**1.5), rtol=1e-12)


def test_torus_principal_curvatures():
    R, r = 1.0, 0.4
    tube, around = rng.uniform(0, 2 * np.pi, (2, 50))
    rho = R + r * np.cos(tube)
    x = np.column_stack([rho * np.cos(around), rho * np.sin(around), r * np.sin(tube)])
    normal, mean, gauss = exact.Torus(R, r).curvature(x)
    assert np.allclose(mean, -(1 / r + np.cos(tube) / rho), atol=1e-12)
    assert np.allclose(gauss, np.cos(tube) / (r * rho), atol=1e-12)
    assert np.all(np.sum(normal * (x - R * np.column_stack(
        [np.cos(around), np.sin(around), 0 * around])), axis=1) > 0)


def test_perturbed_sphere_normal_from_parametrisation():
    """Against X(phi, theta) = r X_S with normal X_theta x X_phi, by finite differences."""
    r0 = 0.4
    shape = exact.PerturbedSphere(r0)
    phi, theta = rng.uniform(0, 2 * np.pi, 30), rng.uniform(0.2, np.pi - 0.2, 30)

    def position(phi, theta):
        radius = 1 + r0 * np.cos(phi) * np.sin(3 * theta)
        return radius[:, None] * np.column_stack(
            [np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])

    step = 1e-6
    d_theta = (position(phi, theta + step) - position(phi, theta - step)) / (2 * step)
    d_phi = (position(phi + step, theta) - position(phi - step, theta)) / (2 * step)
    expected = np.cross(d_theta, d_phi)
    expected /= np.linalg.norm(expected, axis=1)[:, None]
    x = position(phi, theta)
    assert np.allclose(shape.normal(x), expected, atol=1e-8)
    # r0 = 0 is the unit sphere.
    _, mean, gauss = exact.PerturbedSphere(0.0).curvature(x / np.linalg.norm(x, axis=1)[:, None])
    assert np.allclose(mean, -2, atol=1e-9) and np.allclose(gauss, 1, atol=1e-9)


def test_perturbed_sphere_gauss_bonnet_by_quadrature():
    """int K dS = 4 pi on the exact perturbed sphere (quadrature in phi, theta)."""
    r0 = 0.4
    shape = exact.PerturbedSphere(r0)
    n_theta, n_phi = 400, 400
    theta = (np.arange(n_theta) + 0.5) * np.pi / n_theta
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    T, P = np.meshgrid(theta, phi, indexing="ij")
    T, P = T.ravel(), P.ravel()
    radius = 1 + r0 * np.cos(P) * np.sin(3 * T)
    x = radius[:, None] * np.column_stack([np.sin(T) * np.cos(P), np.sin(T) * np.sin(P), np.cos(T)])
    _, _, gauss = shape.curvature(x)
    # dS = |X_theta x X_phi| dtheta dphi, the tangents by central differences.
    step = 1e-6

    def position(p, t):
        rr = 1 + r0 * np.cos(p) * np.sin(3 * t)
        return rr[:, None] * np.column_stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p),
                                              np.cos(t)])

    area_element = np.linalg.norm(np.cross(
        (position(P, T + step) - position(P, T - step)) / (2 * step),
        (position(P + step, T) - position(P - step, T)) / (2 * step)), axis=1)
    integral = np.sum(gauss * area_element) * (np.pi / n_theta) * (2 * np.pi / n_phi)
    assert abs(integral - 4 * np.pi) < 1e-3


def harmonic_surface_of_revolution(degree, amplitude, theta, phi):
    """Points, outward normals, H and K of r = 1 + A P_l(cos theta) from the textbook
    formulas of a surface of revolution (the meridian a polar curve r(theta)), with
    r', r'' from the Legendre series: independent of HarmonicSphere's Hessian."""
    series = np.polynomial.legendre.Legendre.basis(degree)
    c, s = np.cos(theta), np.sin(theta)
    r = 1 + amplitude * series(c)
    dr = -amplitude * s * series.deriv(1)(c)
    ddr = -amplitude * c * series.deriv(1)(c) + amplitude * s**2 * series.deriv(2)(c)
    speed = np.sqrt(r**2 + dr**2)
    meridian = (r**2 + 2 * dr**2 - r * ddr) / speed**3
    parallel = (r * s - dr * c) / (speed * r * s)
    n_rho, n_z = (r * s - dr * c) / speed, (r * c + dr * s) / speed
    x = r[:, None] * np.column_stack([s * np.cos(phi), s * np.sin(phi), c])
    normal = np.column_stack([n_rho * np.cos(phi), n_rho * np.sin(phi), n_z])
    return x, normal, -(meridian + parallel), meridian * parallel


@pytest.mark.parametrize("degree, amplitude",
                         [(2, 0.02), (2, -0.3), (3, 0.3), (5, 0.15), (8, 0.05)])
def test_harmonic_sphere_against_the_surface_of_revolution(degree, amplitude):
    shape = exact.HarmonicSphere(degree, amplitude)
    theta, phi = rng.uniform(0.05, np.pi - 0.05, 60), rng.uniform(0, 2 * np.pi, 60)
    x, normal, mean, gauss = harmonic_surface_of_revolution(degree, amplitude, theta, phi)
    # The points are on the zero level set, r(x/|x|) = |x|.
    length = np.linalg.norm(x, axis=1)
    assert np.allclose(shape.radius(x / length[:, None]), length, atol=1e-14)
    got_normal, got_mean, got_gauss = shape.curvature(x)
    assert np.allclose(got_normal, normal, atol=1e-12)
    assert np.allclose(got_mean, mean, atol=1e-10)
    assert np.allclose(got_gauss, gauss, atol=1e-10)


def test_harmonic_sphere_hessian_is_the_derivative_of_its_gradient():
    """The analytic Hessian against 4th-order central differences of the gradient, off the
    surface too (F is defined everywhere but the origin)."""
    shape = exact.HarmonicSphere(4, 0.3)
    x = unit_vectors(40) * rng.uniform(0.5, 1.5, 40)[:, None]
    step = 1e-3
    columns = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = step
        columns.append((-shape.gradient(x + 2 * e) + 8 * shape.gradient(x + e)
                        - 8 * shape.gradient(x - e) + shape.gradient(x - 2 * e)) / (12 * step))
    assert np.allclose(shape.hessian(x), np.stack(columns, axis=2), atol=1e-9)


def test_harmonic_sphere_at_zero_amplitude_and_at_the_poles():
    x = unit_vectors(30)
    normal, mean, gauss = exact.HarmonicSphere(3, 0.0).curvature(x)
    assert np.allclose(normal, x) and np.allclose(mean, -2) and np.allclose(gauss, 1)
    # At the poles the surface is umbilic: both curvatures are the limit of the meridian's.
    shape = exact.HarmonicSphere(2, 0.2)
    poles = np.array([[0, 0, 1.2], [0, 0, -1.2]])
    normal, mean, gauss = shape.curvature(poles)
    theta = np.array([1e-4, np.pi - 1e-4])
    _, _, near_mean, near_gauss = harmonic_surface_of_revolution(2, 0.2, theta, np.zeros(2))
    assert np.allclose(normal, [[0, 0, 1], [0, 0, -1]])
    assert np.allclose(mean, near_mean, atol=1e-6) and np.allclose(gauss, near_gauss, atol=1e-6)
    assert np.allclose(gauss, mean**2 / 4)


def test_harmonic_sphere_gauss_bonnet_by_quadrature():
    """int K dA = 4 pi, in theta only: dA = 2 pi r sin(theta) sqrt(r^2 + r'^2) dtheta."""
    degree, amplitude = 3, 0.3
    n = 4000
    theta = (np.arange(n) + 0.5) * np.pi / n
    x, _, _, _ = harmonic_surface_of_revolution(degree, amplitude, theta, np.zeros(n))
    _, _, gauss = exact.HarmonicSphere(degree, amplitude).curvature(x)
    series = np.polynomial.legendre.Legendre.basis(degree)
    r = 1 + amplitude * series(np.cos(theta))
    dr = -amplitude * np.sin(theta) * series.deriv(1)(np.cos(theta))
    area_element = 2 * np.pi * r * np.sin(theta) * np.sqrt(r**2 + dr**2)
    assert abs(np.sum(gauss * area_element) * np.pi / n - 4 * np.pi) < 1e-5


def test_sphere_mode_formula():
    """The issue's numbers (Re = 1, Be = 2), the roots solve the ODE, and which of the
    demo's cases are overdamped."""
    mode = exact.SphereMode(2, 1.0, 2.0)
    assert (mode.M, mode.C, mode.K) == pytest.approx((5 / 3, 8 / 3, 12.0))
    assert mode.decay_rate == pytest.approx(0.80) and round(mode.period, 2) == 2.45
    assert round(exact.SphereMode(3, 1.0, 2.0).period, 3) == 0.953
    t = np.linspace(0, 3, 3001)
    u = mode.solution(t, u0=0.02)
    du, ddu = np.gradient(u, t), np.gradient(np.gradient(u, t), t)
    residual = mode.M * ddu + mode.C * du + mode.K * u
    assert u[0] == pytest.approx(0.02) and np.max(np.abs(residual[5:-5])) < 1e-4
    overdamped = {(degree, Re, Be) for degree in (2, 3) for Re in (0.1, 1, 10)
                  for Be in (0.25, 2) if exact.SphereMode(degree, Re, Be).overdamped}
    assert overdamped == {(2, 0.1, 0.25), (2, 0.1, 2), (3, 0.1, 2)}
    slow, fast = exact.SphereMode(2, 0.1, 2).rates
    assert slow * fast == pytest.approx(mode.K / mode.M)
    assert slow + fast == pytest.approx(10 * mode.C / mode.M)
