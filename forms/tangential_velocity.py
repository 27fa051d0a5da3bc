r"""The tangential equation for v*: paper (num4space), the row of vector test alpha.

Weak form, everything on S^m, v* the extended (Cartesian P1^3) velocity:

    (P (v* - v^(m-1))/tau, alpha) + ((grad v*) v^(m-1), alpha)            [inertia, Oseen]
      - (V^(m-1) B v* + V B v^(m-1), alpha) + (V^(m-1) B v^(m-1), alpha)  [V B v, Newton]
      + (1/Re) a_visc(v*, alpha) - (1/Re) (K v*, alpha)
      - (1/Re) (H grad V - V grad H - 2 B grad V, alpha)                  [f^m, viscous]
      - (V^(m-1) grad V + V grad V^(m-1), alpha) + (V^(m-1) grad V^(m-1), alpha)  [V grad V]
      + omega_t ((v* . nu) nu, alpha)                                     [normal penalty]
      = 0,

    a_visc = (P grad v* P, P grad alpha P)   viscous = "covariant" (default), or
    a_visc = (grad v*, grad alpha)           viscous = "cartesian" (literal (num4space)).

For tangential fields (grad w, grad alpha) = (P grad w P, P grad alpha P) + (B w, B alpha):
the Cartesian reading damps a Killing field like exp(-2t/Re) on the unit sphere
(method.md, finding 3). The paper prints omega_t with a plus sign on the right; a
penalty acts against (v* . nu), so it sits on the left with a plus.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import (Choices, GeometryCoefficients, Parameters, PreviousState,
                                    Unknowns, add, covariant_gradient)


def viscous_form(v, alpha, projection, choices: Choices):
    """The vector Laplacian's bilinear form in the chosen reading.

    covariant: (P grad v P, P grad alpha P), written as (grad v Q, Q grad alpha) with
    Q = P P, the same sum regrouped (P symmetric, the trace cyclic; Q != P because the
    interpolated normal is not of unit length between the vertices). FFCx does not
    regroup it itself: the literal form costs it 514 intermediate values per quadrature
    point, this one 319 (entries equal to 3e-16 of the largest).
    """
    if choices.viscous == "covariant":
        squared = ufl.dot(projection, projection)
        return ufl.inner(ufl.dot(ufl.grad(v), squared), ufl.dot(squared, ufl.grad(alpha)))
    return ufl.inner(ufl.grad(v), ufl.grad(alpha))


def tangential_velocity_row(unknowns: Unknowns, geometry: GeometryCoefficients,
                            previous: PreviousState, parameters: Parameters, choices: Choices,
                            dx):
    """Bilinear forms {trial field: form} and the linear form of the v* row."""
    v, alpha = unknowns.trial["v"], unknowns.test["v"]
    V_old, v_old = previous.normal_velocity, previous.tangential_velocity
    nu, B, P = geometry.normal, geometry.shape_operator, geometry.projection
    H, K = geometry.mean_curvature, geometry.gauss_curvature
    Re, tau, omega_t = parameters.Re, parameters.tau, parameters.omega_t
    inertial = choices.flow == "navier-stokes"

    a: dict = {}
    # The terms without derivatives of v*, (R v*, alpha) with one 3x3 coefficient R:
    # P/tau, -K/Re, the normal penalty omega_t nu (x) nu and -V^(m-1) B. Summed before
    # FFCx sees them (it keeps each term's products apart), and with the viscous form
    # above, the v*-v* kernel takes 8.7 ms a step at the paper's resolution instead of
    # 16 (one core); likewise the coupling to V below, 3.0 -> 1.8-2.5 ms.
    reaction = P / tau - K / Re * ufl.Identity(3) + omega_t * ufl.outer(nu, nu)
    if inertial:
        reaction = reaction - V_old * B
    add(a, "v", ufl.dot(ufl.dot(reaction, v), alpha) * dx)
    add(a, "v", 1 / Re * viscous_form(v, alpha, P, choices) * dx)
    L = ufl.dot(ufl.dot(P, v_old), alpha) / tau * dx
    if inertial:
        add(a, "v", ufl.dot(ufl.dot(ufl.grad(v), v_old), alpha) * dx)
        if choices.inertia == "newton":
            add(a, "v", ufl.dot(ufl.dot(ufl.grad(v_old), v), alpha) * dx)
            L += ufl.dot(ufl.dot(ufl.grad(v_old), v_old), alpha) * dx

    if unknowns.has("V"):
        V = unknowns.trial["V"]
        # The coupling to V as (G grad V + V c, alpha): the viscous force
        # -(1/Re)(H grad V - V grad H - 2 B grad V) and the inertial
        # -V B v^(m-1) - V^(m-1) grad V - V grad V^(m-1).
        G = -1 / Re * (H * ufl.Identity(3) - 2 * B)
        c = 1 / Re * ufl.grad(H)
        if inertial:
            G = G - V_old * ufl.Identity(3)
            c = c - ufl.dot(B, v_old) - ufl.grad(V_old)
        add(a, "V", (ufl.dot(ufl.dot(G, ufl.grad(V)), alpha) + V * ufl.dot(c, alpha)) * dx)
        if inertial:
            L += -V_old * ufl.dot(ufl.dot(B, v_old), alpha) * dx
            L += -V_old * ufl.dot(ufl.grad(V_old), alpha) * dx
    return a, L
