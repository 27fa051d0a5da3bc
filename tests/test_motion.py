"""Mesh motion and the normal update against exact evolutions (paper steps 1-2)."""

import numpy as np
import pytest
from mpi4py import MPI

from conftest import observed_orders
from fluidsurf.solver.surfaces import SurfaceSpec, create_surface


def fresh_sphere(h=0.05, radius=1.0):
    # Motion writes into the mesh: never reuse a cached surface here.
    return create_surface(SurfaceSpec(kind="sphere", h=h, radius=radius, normals="exact"),
                          MPI.COMM_SELF)


def test_constant_normal_velocity_keeps_a_sphere():
    """V constant: the sphere of radius R becomes one of radius R + tau V, normals radial."""
    surface = fresh_sphere(h=0.1, radius=1.0)
    geometry, normals = surface.vertex_geometry, surface.normals.copy()
    speed, tau = 0.3, 0.1
    velocity = np.full(geometry.n_local, speed)
    geometry.move_vertices(velocity, normals, tau)
    geometry.update_normals_inplace(normals, velocity, tau)
    radii = np.linalg.norm(geometry.x, axis=1)
    assert np.max(np.abs(radii - (1.0 + tau * speed))) < 1e-13
    assert np.max(np.abs(normals - geometry.x / radii[:, None])) < 1e-13
    # The mesh the forms see has moved too: its area is that of the larger sphere.
    report = geometry.report()
    assert report.area == pytest.approx(4 * np.pi * 1.03**2, rel=0.01)


def translated_sphere_normal_errors(taus, h=0.05):
    """V = nu . e_z moves the unit sphere like a rigid translation along z at unit speed.

    d_t nu = -grad_S V; after one step of size tau the exact normal at a moved vertex X'
    is (X' - tau e_z)/|X' - tau e_z| up to O(tau^2). Returns max errors per tau, and the
    errors of (nu^1 - nu^0)/tau against -grad_S V = -(e_z - V nu).
    """
    update_errors, rate_errors = [], []
    for tau in taus:
        surface = fresh_sphere(h=h)
        geometry, normals = surface.vertex_geometry, surface.normals.copy()
        start = normals.copy()
        velocity = normals[:, 2].copy()
        exact_rate = -(np.array([0.0, 0.0, 1.0]) - velocity[:, None] * normals)
        # Step 2 uses grad_S V on S^(m-1), so update the normal before moving the mesh.
        geometry.update_normals_inplace(normals, velocity, tau)
        geometry.move_vertices(velocity, start, tau)
        centred = geometry.x - np.array([0.0, 0.0, tau])
        exact = centred / np.linalg.norm(centred, axis=1)[:, None]
        update_errors.append(np.max(np.linalg.norm(normals - exact, axis=1)))
        rate_errors.append(geometry.l2_norm((normals - start) / tau - exact_rate))
    return np.array(update_errors), np.array(rate_errors)


def test_normal_update_follows_minus_grad_v_to_first_order():
    taus = np.array([0.2, 0.1, 0.05])
    update_errors, rate_errors = translated_sphere_normal_errors(taus)
    print("normal errors", update_errors, "rate errors", rate_errors)
    # One explicit Euler step: the local error is O(tau^2), the rate error O(tau).
    assert np.all(observed_orders(taus, update_errors) > 1.8)
    assert np.all(observed_orders(taus, rate_errors) > 0.9)


def test_recovered_gradient_converges():
    """Lumped recovery of grad_S f for f = z on the unit sphere: grad_S z = e_z - z nu."""
    sizes, errors = [0.2, 0.1, 0.05], []
    for h in sizes:
        surface = fresh_sphere(h=h)
        geometry = surface.vertex_geometry
        x = geometry.x
        exact = np.array([0.0, 0.0, 1.0]) - x[:, 2:3] * surface.normals
        errors.append(geometry.l2_norm(geometry.recover_gradient(x[:, 2].copy()) - exact))
    orders = observed_orders(sizes, errors)
    print("gradient errors", errors, "orders", orders)
    assert np.all(orders > 1.7)
