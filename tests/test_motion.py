"""Mesh motion and the normal update against exact evolutions (paper steps 1-2)."""

import numpy as np
import pytest
from mpi4py import MPI

from conftest import observed_orders
from fluidsurf.solver.mesh.surfaces import create_surface
from fluidsurf.solver.scene.surface_spec import SurfaceSpec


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
    """(nu^1 - nu^0)/tau -> -grad_S V at first order in tau."""
    taus = np.array([0.2, 0.1, 0.05])
    _, rate_errors = translated_sphere_normal_errors(taus)
    print("rate errors", rate_errors)
    assert np.all(observed_orders(taus, rate_errors) > 0.9)


def test_normal_update_error_is_tau_times_the_recovery_error():
    """Against the translated sphere the Taylor terms of the normalised update cancel, so
    what is left is tau times the vertex recovery error of grad_S V. In the max norm that
    error is first order in h on gmsh meshes (measured: 3.07e-3 -> 1.41e-3 for h = 0.1 ->
    0.05 at tau = 0.1); see test_recovered_gradient_converges for the L2 norm."""
    tau = 0.1
    errors = [translated_sphere_normal_errors([tau], h=h)[0][0] for h in (0.1, 0.05)]
    print("normal update errors", errors)
    assert errors[1] < errors[0] / 1.8
    assert errors[1] < 0.02 * tau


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
    # Measured: 5.75e-2, 1.78e-2, 6.72e-3 (orders 1.69, 1.41): the lumped average of
    # triangle gradients is superconvergent in L2 only where the mesh is locally regular.
    assert np.all(orders > 1.3) and np.mean(orders) > 1.5


@pytest.mark.parametrize("source, weighting", [("mesh-angle", "angle"), ("mesh-area", "area")])
def test_normals_of_the_moved_mesh_follow_the_named_source(source, weighting):
    """[numerics] normal takes the names of [surface] normals: after a step the normals
    are the moved mesh's own, weighted as named (not the evolved ones)."""
    from fluidsurf.solver.scene.scene import scene_from_dict
    from fluidsurf.solver.stepping.simulation import Simulation

    simulation = Simulation(scene_from_dict({
        "surface": {"kind": "perturbed-sphere", "h": 0.3, "r0": 0.4},
        "numerics": {"normal": source}, "time": {"tau": 0.01}}), MPI.COMM_SELF)
    simulation.step()
    geometry = simulation.geometry
    assert np.allclose(simulation.normals, geometry.vertex_normals(weighting), rtol=0,
                       atol=1e-14)
    other = "area" if weighting == "angle" else "angle"
    assert not np.allclose(simulation.normals, geometry.vertex_normals(other), rtol=0,
                           atol=1e-6)
