"""The closed forms the curvature tests compare against, checked against textbook formulas."""

import numpy as np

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
        return rr[:, None] * np.column_stack([np.sin(t) * np.cos(p), np.sin(t) * np.sin(p), np.cos(t)])

    area_element = np.linalg.norm(np.cross(
        (position(P, T + step) - position(P, T - step)) / (2 * step),
        (position(P + step, T) - position(P - step, T)) / (2 * step)), axis=1)
    integral = np.sum(gauss * area_element) * (np.pi / n_theta) * (2 * np.pi / n_phi)
    assert abs(integral - 4 * np.pi) < 1e-3
