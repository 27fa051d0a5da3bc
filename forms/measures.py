"""Functionals measured at output steps (paper Section 4), as UFL forms.

    E_T = 1/2 (v, v),   E_N = 1/2 (V, V),   sigma_S = (H - H_S)^2 integrated,
    e = || div_S v - V H ||_L2 (returned squared; the solver takes the root),
    L = int X x (v + V nu) dS (one form per component).
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import surface_divergence


def measure_forms(mesh, normal_velocity, tangential_velocity, normal, mean_curvature,
                  sphere_curvature, dx) -> dict:
    """{name: scalar form} of the measured functionals."""
    V, v, nu, H = normal_velocity, tangential_velocity, normal, mean_curvature
    X = ufl.SpatialCoordinate(mesh)
    momentum = ufl.cross(X, v + V * nu)
    divergence_error = surface_divergence(v, nu) - V * H
    forms = {
        "E_T": 0.5 * ufl.dot(v, v) * dx,
        "E_N": 0.5 * V**2 * dx,
        "sigma_S": (H - sphere_curvature) ** 2 * dx,
        "div_error_squared": divergence_error**2 * dx,
        "area": ufl.as_ufl(1.0) * dx,
    }
    for i, axis in enumerate("xyz"):
        forms[f"L_{axis}"] = momentum[i] * dx
    return forms
