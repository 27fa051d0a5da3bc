"""Functionals measured at output steps (paper Section 4), as UFL forms.

    E_T = 1/2 (v, v),   E_N = 1/2 (V, V),   sigma_S = (H - H_S)^2 integrated,
    e_cellwise = || div_h v - V H ||_L2 (returned squared; the solver takes the root),
    L = int X x (v + V nu) dS (one form per component),
    E_helfrich = 1/(2 Be) int (H - H0)^2 dS: the potential of the normal force
        f = (1/Be)(-Lap H - H^3/2 + 2 H K - 2 H0 K + H0^2 H/2) of the normal equation
        (dE_helfrich/dt = -int V f under normal motion; derivation in
        forms/normal_velocity.py), so that without flow E_N + E_helfrich (+ the area
        penalty's potential) can only decrease.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import surface_divergence

# The surface divergence in these forms. On the manifold mesh `ufl.grad` is already
# the gradient along the triangles, so div_h v = tr(grad v) is the surface divergence
# of S_h, piecewise constant for P1 v. The extended-field formula div v - nu.(grad v) nu
# (paper Sec. 3.2, for a 3-D gradient) subtracts, on S_h, only the mismatch between the
# vertex normal nu and the triangle normal, an O(h) term (even the exact Killing field,
# whose P1 interpolant has div_h = 0, gets an O(h) error from it): div_error_extended.
# A piecewise-constant div_h v against the smooth V H is itself capped at O(h) when V H
# varies; the solver's headline e (div_error) therefore uses div_S v at the vertices from
# quadratic least-squares fits over each 1-ring (solver/mesh/gradient_fit.py, O(h^2)), and
# div_error_vertex the lumped projection by which the scheme recovers its other
# derivatives (O(h) on unstructured meshes; solver/stepping/simulation.py).


def helfrich_energy(mean_curvature, H0, Be, dx):
    """E_helfrich = 1/(2 Be) int (H - H0)^2 dS."""
    return 0.5 / Be * (mean_curvature - H0) ** 2 * dx


def measure_forms(mesh, normal_velocity, tangential_velocity, normal, mean_curvature,
                  sphere_curvature, Be, dx, H0=0.0) -> dict:
    """{name: scalar form} of the measured functionals."""
    V, v, nu, H = normal_velocity, tangential_velocity, normal, mean_curvature
    X = ufl.SpatialCoordinate(mesh)
    momentum = ufl.cross(X, v + V * nu)
    divergence_error = ufl.div(v) - V * H
    extended_divergence_error = surface_divergence(v, nu) - V * H
    forms = {
        "E_T": 0.5 * ufl.dot(v, v) * dx,
        "E_N": 0.5 * V**2 * dx,
        "sigma_S": (H - sphere_curvature) ** 2 * dx,
        "div_error_cellwise_squared": divergence_error**2 * dx,
        "div_error_extended_squared": extended_divergence_error**2 * dx,
        "area": ufl.as_ufl(1.0) * dx,
        "E_helfrich": helfrich_energy(H, H0, Be, dx),
    }
    for i, axis in enumerate("xyz"):
        forms[f"L_{axis}"] = momentum[i] * dx
    return forms
