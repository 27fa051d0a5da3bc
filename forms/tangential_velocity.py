r"""The tangential equation for v*: paper (num4space), the row of vector test alpha.

Weak form, everything on S^m, v* the extended (Cartesian P1^3) velocity:

    (P (v* - v^(m-1))/tau, alpha) + ((grad v*) v^(m-1), alpha)            [inertia, Oseen]
      - (V^(m-1) B v* + V B v^(m-1), alpha) + (V^(m-1) B v^(m-1), alpha)  [V B v, Newton]
      + (1/Re) a_visc(v*, alpha) - (1/Re) (K v*, alpha)
      - (1/Re) (H grad V - V grad H - 2 B grad V, alpha)                  [f^m, viscous]
      - (V^(m-1) grad V + V grad V^(m-1), alpha) + (V^(m-1) grad V^(m-1), alpha)  [V grad V]
      + omega_t ((v* . nu) nu, alpha)                                     [normal penalty]
      - (P (grad v*) w, alpha)                       [ALE, mesh_motion = "ale": w tangential]
      = 0,

    a_visc = (P grad v* P, P grad alpha P)   viscous = "covariant" (default), or
    a_visc = (grad v*, grad alpha)           viscous = "cartesian" (literal (num4space)).

ALE (mesh_motion = "ale"): the vertices move with V nu + w, so the nodal difference
(v* - v^(m-1))/tau is the derivative along the vertex path, the normal time derivative
plus (grad v) w; the time derivative of the equation is that difference less
P (grad v*) w (forms/normal_velocity.py derives the same term for V).

For tangential fields (grad w, grad alpha) = (P grad w P, P grad alpha P) + (B w, B alpha):
the Cartesian reading damps a Killing field like exp(-2t/Re) on the unit sphere
(tests/test_solver.py, test_cartesian_reading_damps_a_killing_field). The paper prints
omega_t with a plus sign on the right; a penalty acts against (v* . nu), so it sits on
the left with a plus.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import (Choices, GeometryCoefficients, Parameters, PreviousState,
                                    Unknowns, add)


def viscous_form(v, alpha, projection, choices: Choices):
    """The vector Laplacian's bilinear form in the chosen reading.

    covariant: (P grad v P, P grad alpha P), written as (grad v Q, Q grad alpha) with
    Q = P P, the same sum regrouped (P symmetric, the trace cyclic; Q != P because the
    interpolated normal is not of unit length between the vertices). FFCx does not
    regroup it itself: the literal form costs it 514 intermediate values per quadrature
    point, this one 319 (entries equal to 3e-16 of the largest), and its v*-v* kernel is
    the cheaper one (docs/performance.md, "The step at the paper's resolution").
    (Summing the row's other terms into one coefficient before FFCx sees them made no
    difference beyond the timings' noise, so they stay term by term.)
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
    add(a, "v", ufl.dot(ufl.dot(P, v), alpha) / tau * dx)
    add(a, "v", 1 / Re * viscous_form(v, alpha, P, choices) * dx)
    add(a, "v", -1 / Re * K * ufl.dot(v, alpha) * dx)
    add(a, "v", omega_t * ufl.dot(v, nu) * ufl.dot(nu, alpha) * dx)
    L = ufl.dot(ufl.dot(P, v_old), alpha) / tau * dx
    if choices.mesh_motion == "ale":
        w = previous.mesh_velocity
        add(a, "v", -ufl.dot(ufl.dot(P, ufl.dot(ufl.grad(v), w)), alpha) * dx)  # [ALE]
    if inertial:
        add(a, "v", ufl.dot(ufl.dot(ufl.grad(v), v_old), alpha) * dx)
        add(a, "v", -V_old * ufl.dot(ufl.dot(B, v), alpha) * dx)
        if choices.inertia == "newton":
            add(a, "v", ufl.dot(ufl.dot(ufl.grad(v_old), v), alpha) * dx)
            L += ufl.dot(ufl.dot(ufl.grad(v_old), v_old), alpha) * dx

    if unknowns.has("V"):
        V = unknowns.trial["V"]
        grad_V = ufl.grad(V)
        viscous_coupling = H * grad_V - V * ufl.grad(H) - 2 * ufl.dot(B, grad_V)
        add(a, "V", -1 / Re * ufl.dot(viscous_coupling, alpha) * dx)
        if inertial:
            add(a, "V", -V * ufl.dot(ufl.dot(B, v_old), alpha) * dx)
            add(a, "V", -ufl.dot(V_old * grad_V + V * ufl.grad(V_old), alpha) * dx)
            L += -V_old * ufl.dot(ufl.dot(B, v_old), alpha) * dx
            L += -V_old * ufl.dot(ufl.grad(V_old), alpha) * dx
    return a, L
