"""The Helfrich force with spontaneous curvature is minus the variation of the energy.

E = 1/(2 Be) int (H - H0)^2 dA, force f = (1/Be)(-Lap H + h(H, K, H0)) with
h = -H^3/2 + 2 H K - 2 H0 K + H0^2 H/2 (derivation: forms/normal_velocity.py).

After Mem3DG's conservative-forcing test: on an ellipsoid mesh, move the vertices by
eps phi nu for a smooth phi, give the moved mesh its normals (exact to first order in
eps: nu - eps grad_S phi, normalised), reconstruct H with the C++ geometry module and
reassemble the energy form the solver measures. The central difference
(E_h(eps) - E_h(-eps)) / (2 eps) is compared with -(f, phi) assembled from the form
the normal equation uses, on three refinements.
"""

import math

import numpy as np
import pytest
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from conftest import cached_surface, observed_orders
from fluidsurf.forms.measures import helfrich_energy
from fluidsurf.forms.normal_velocity import helfrich_force, helfrich_lower_order
from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.simulation import Simulation

SIZES = (0.2, 0.1, 0.05)
ELLIPSOID = dict(kind="ellipsoid", a=1.0, b=0.8, c=0.6, normals="exact")
BE = 2.0
EPSILONS = (1e-4, 5e-5)


def perturbation(x):
    """phi = x^2 - 0.8 y z + 0.5 x y^2 + 0.3 z and its gradient in R^3."""
    X, Y, Z = x.T
    value = X * X - 0.8 * Y * Z + 0.5 * X * Y * Y + 0.3 * Z
    gradient = np.column_stack([2 * X + 0.5 * Y * Y, -0.8 * Z + X * Y, -0.8 * Y + 0.3])
    return value, gradient


# h(H, K, H0) written out (not the factored form of the code), and wrong variants that
# a sign or factor slip, or a guess, would give.
LOWER_ORDER = {
    "derived": lambda H, K, H0: -H**3 / 2 + 2 * H * K - 2 * H0 * K + H0**2 * H / 2,
    "H0 sign flipped": lambda H, K, H0: -H**3 / 2 + 2 * H * K + 2 * H0 * K + H0**2 * H / 2,
    "H0^2 without 1/2": lambda H, K, H0: -H**3 / 2 + 2 * H * K - 2 * H0 * K + H0**2 * H,
    "H -> H - H0 guessed": lambda H, K, H0: -(H - H0) ** 3 / 2 + 2 * (H - H0) * K,
}


def variation_and_forces(h: float, H0_value: float) -> dict:
    """FD derivatives of E_h along phi nu, and -(f, phi) for the code's force and variants."""
    surface = cached_surface(h=h, **ELLIPSOID)
    geometry, mesh, n = surface.vertex_geometry, surface.mesh, surface.vertex_geometry.n_local
    x0, normals0 = geometry.x.copy(), surface.normals.copy()
    space = geometry.scalar_space
    H, K, phi = fem.Function(space), fem.Function(space), fem.Function(space)
    H0 = fem.Constant(mesh, PETSc.ScalarType(H0_value))
    Be = fem.Constant(mesh, PETSc.ScalarType(BE))
    dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": 4})
    energy_form = fem.form(helfrich_energy(H, H0, Be, dx))
    values, gradient = perturbation(x0)
    phi.x.array[:n] = values
    projection = np.eye(3)[None] - normals0[:, :, None] * normals0[:, None, :]
    surface_gradient = np.einsum("nij,nj->ni", projection, gradient)

    def energy(eps):
        # X + eps phi nu lies on the moved smooth surface, whose normal is
        # nu - eps grad_S phi + O(eps^2); the O(eps^2) part cancels in central differences.
        normals = normals0 - eps * surface_gradient
        normals /= np.linalg.norm(normals, axis=1)[:, None]
        geometry.set_coordinates(x0 + eps * values[:, None] * normals0)
        curvature = geometry.curvature(normals)
        H.x.array[:n] = curvature.mean
        K.x.array[:n] = curvature.gauss
        return fem.assemble_scalar(energy_form)

    try:
        derivatives = [(energy(eps) - energy(-eps)) / (2 * eps) for eps in EPSILONS]
        energy(0.0)  # H, K of the unperturbed mesh for the force
        forces = {"code": -fem.assemble_scalar(fem.form(helfrich_force(H, K, H0, Be, phi, dx)))}
        for name, lower_order in LOWER_ORDER.items():
            form = (1 / Be * ufl.inner(ufl.grad(H), ufl.grad(phi)) * dx
                    + 1 / Be * lower_order(H, K, H0) * phi * dx)
            forces[name] = -fem.assemble_scalar(fem.form(form))
    finally:
        geometry.set_coordinates(x0)  # the surface is shared by the session's tests
    return {"derivatives": derivatives, "forces": forces, "h_mean": geometry.report().h_mean}


@pytest.mark.parametrize("H0", [0.0, 1.0, -3.0])
def test_helfrich_force_is_minus_the_variation_of_the_discrete_energy(H0):
    results = [variation_and_forces(h, H0) for h in SIZES]
    sizes = [r["h_mean"] for r in results]
    mismatches = {}
    for r in results:
        first, second = r["derivatives"]
        # (a) the finite difference is converged in eps (measured: <= 1.4e-8 relative).
        assert abs(first - second) < 1e-6 * abs(first), r["derivatives"]
        for name, force in r["forces"].items():
            mismatches.setdefault(name, []).append(abs(force - first) / abs(first))
    orders = observed_orders(sizes, mismatches["code"])
    print("H0", H0, "dE/deps", [r["derivatives"][0] for r in results],
          "-(f, phi)", [r["forces"]["code"] for r in results])
    print("relative mismatches", {k: np.round(v, 5).tolist() for k, v in mismatches.items()},
          "orders", orders)
    # The code's factored h and the expanded derivation agree to round-off.
    assert np.allclose(mismatches["code"], mismatches["derived"], rtol=1e-8, atol=1e-12)
    # (b) Measured (h = 0.2, 0.1, 0.05): mismatch 0.73, 0.13, 0.033, orders 2.5, 2.0 at
    # H0 = 0; 0.20, 0.048, 0.013, orders 2.1, 1.9 at H0 = 1; 0.12, 0.043, 0.012, orders
    # 1.6, 1.9 at H0 = -3.
    assert np.all(orders >= 1.4), (mismatches["code"], orders)
    assert mismatches["code"][-1] < 0.04
    # (c) Sign and factor slips of the H0 terms leave an O(1) mismatch that does not
    # fall with h (measured at h = 0.05: >= 0.29 at H0 = 1, >= 2.7 at H0 = -3).
    if H0 != 0:
        for name in ("H0 sign flipped", "H0^2 without 1/2", "H -> H - H0 guessed"):
            assert mismatches[name][-1] > 10 * mismatches["code"][-1], (name, mismatches[name])
            assert mismatches[name][-1] > 0.1, (name, mismatches[name])


def test_force_free_sphere_and_the_paper_case():
    """h vanishes on the sphere whose H equals H0 and is the paper's term at H0 = 0."""
    for radius in (0.5, 1.0, 2.0):
        H, K = -2 / radius, 1 / radius**2
        assert helfrich_lower_order(H, K, H) == pytest.approx(0.0, abs=1e-12)
        assert helfrich_lower_order(H, K, 0.0) == pytest.approx(-H**3 / 2 + 2 * H * K)
        # Any other H0: h = H H0 (H0 - H)/2 on the sphere.
        assert helfrich_lower_order(H, K, 0.7) == pytest.approx(H * 0.7 * (0.7 - H) / 2)


def test_spontaneous_curvature_is_a_constant_and_enters_the_measured_energy():
    """H0 is a fem.Constant: setting it changes the compiled energy without rebuilding.
    On the unit sphere E_helfrich = 1/(2 Be) int (H - H0)^2 = 2 pi (2 + H0)^2 / Be."""
    scene = scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                             "model": {"H0": -1.0, "Be": BE}, "time": {"tau": 0.01}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    assert isinstance(simulation.parameters.H0, fem.Constant)
    assert "spontaneous curvature" in simulation.active_terms()
    for H0 in (-1.0, -2.0, 0.5):
        simulation.parameters.H0.value = H0
        measured = simulation.measures()["E_helfrich"]
        exact = 2 * math.pi * (2 + H0) ** 2 / BE
        print("H0", H0, "E_helfrich", measured, "exact on the smooth sphere", exact)
        # h = 0.2: the mesh area is 4 pi (1 - O(h^2)) (measured 3.4 % low at H0 = -1).
        assert measured == pytest.approx(exact, rel=0.05, abs=0.02)
