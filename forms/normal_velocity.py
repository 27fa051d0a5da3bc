r"""The normal equation for V^m: paper (num3space), the row of test function alpha.

Weak form (method.md, "The coupled linear system"), everything on S^m:

    ((V - V^(m-1))/tau, alpha) + 2 (v^(m-1) . grad V, alpha)           [inertia]
      + (2/Re) (||B||^2 V, alpha)
      + (p H, alpha)        or  -(p, div_h(alpha nu))                   [area multiplier]
      - (2/Re) (B : grad v*, alpha)
      + (2 B v^(m-1) . v*, alpha) - (B v^(m-1) . v^(m-1), alpha)        [<B v, v>, Newton]
      - (1/Be) (grad H_b, grad alpha) - (1/Be) (-H^3/2 + 2 H K, alpha)  [Helfrich, H0 = 0]
      - (omega_a / A0^2) (A - A0) (H, alpha)                            [area penalty]
      + D (grad (V - V^(m-1)), grad alpha)                              [artificial diffusion]
      = 0,

with H_b = H* (the implicit curvature unknown, forms/curvature.py) when
bending = "implicit" and H_b = H^m when "explicit". The paper's -(2/Re) in front of the
whole bracket of (num3space) is a typesetting slip: only ||B||^2 V carries 2/Re.
(-Lap_S H, alpha) is written as (grad H, grad alpha) on the closed surface. g^m's
v^m is replaced by v* (first order in tau, like the substitution v* - tau grad p).

Linearisation around t^(m-1): <B v, v> ~ 2 <B v^(m-1), v> - <B v^(m-1), v^(m-1)>;
2 grad_v V ~ 2 v^(m-1) . grad V (Oseen), plus 2 v . grad V^(m-1) - 2 v^(m-1) . grad V^(m-1)
under inertia = "newton".
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import (Choices, GeometryCoefficients, Parameters, PreviousState,
                                    Unknowns, add, normal_divergence)


def normal_velocity_row(unknowns: Unknowns, geometry: GeometryCoefficients,
                        previous: PreviousState, parameters: Parameters, choices: Choices, dx):
    """Bilinear forms {trial field: form} and the linear form of the V row."""
    V, alpha = unknowns.trial["V"], unknowns.test["V"]
    V_old, v_old = previous.normal_velocity, previous.tangential_velocity
    nu, B = geometry.normal, geometry.shape_operator
    H, K, B2 = geometry.mean_curvature, geometry.gauss_curvature, geometry.norm_squared
    Re, Be, tau, D = parameters.Re, parameters.Be, parameters.tau, parameters.D
    inertial = choices.flow == "navier-stokes"

    a: dict = {}
    add(a, "V", V / tau * alpha * dx)
    add(a, "V", 2 / Re * B2 * V * alpha * dx)
    add(a, "V", D * ufl.inner(ufl.grad(V), ufl.grad(alpha)) * dx)
    L = V_old / tau * alpha * dx + D * ufl.inner(ufl.grad(V_old), ufl.grad(alpha)) * dx

    if inertial:
        add(a, "V", 2 * ufl.dot(v_old, ufl.grad(V)) * alpha * dx)
    if unknowns.has("v"):
        v = unknowns.trial["v"]
        add(a, "v", -2 / Re * ufl.inner(B, ufl.grad(v)) * alpha * dx)
        if inertial:
            add(a, "v", 2 * ufl.dot(ufl.dot(B, v_old), v) * alpha * dx)
            L += ufl.dot(ufl.dot(B, v_old), v_old) * alpha * dx
            if choices.inertia == "newton":
                add(a, "v", 2 * ufl.dot(v, ufl.grad(V_old)) * alpha * dx)
                L += 2 * ufl.dot(v_old, ufl.grad(V_old)) * alpha * dx

    if unknowns.has("p"):
        p = unknowns.trial["p"]
        if choices.area_constraint == "discrete-divergence":
            add(a, "p", -p * normal_divergence(alpha, nu) * dx)
        else:
            add(a, "p", p * H * alpha * dx)

    if unknowns.has("H"):
        add(a, "H", -1 / Be * ufl.inner(ufl.grad(unknowns.trial["H"]), ufl.grad(alpha)) * dx)
    elif choices.bending != "none":
        L += 1 / Be * ufl.inner(ufl.grad(H), ufl.grad(alpha)) * dx
    if choices.bending != "none":
        L += 1 / Be * (-H**3 / 2 + 2 * H * K) * alpha * dx

    if choices.area_penalty:
        L += parameters.omega_a / parameters.A0**2 * (parameters.A - parameters.A0) * H * alpha * dx
    return a, L
