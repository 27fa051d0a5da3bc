r"""The normal equation for V^m: paper (num3space), the row of test function alpha.

Weak form, everything on S^m:

    ((V - V^(m-1))/tau, alpha) + 2 (v^(m-1) . grad V, alpha)           [inertia]
      - (w . grad V, alpha)                                             [ALE, mesh_motion = "ale"]
      + (2/Re) (||B||^2 V, alpha)
      + (p H, alpha)        or  -(p, div_h(alpha nu))                   [area multiplier]
      - (2/Re) (B : grad v*, alpha)
      + (2 B v^(m-1) . v*, alpha) - (B v^(m-1) . v^(m-1), alpha)        [<B v, v>, Newton]
      - (1/Be) (grad H_b, grad alpha) - (1/Be) (h(H, K, H0), alpha)     [Helfrich]
      - (omega_a / A0^2) (A - A0) (H, alpha)                            [area penalty]
      + D (grad (V - V^(m-1)), grad alpha)                              [artificial diffusion]
      = 0,

with H_b = H* (the implicit curvature unknown, forms/curvature.py) when
bending = "implicit" and H_b = H^m when "explicit". The paper's -(2/Re) in front of the
whole bracket of (num3space) is a typesetting slip: only ||B||^2 V carries 2/Re.
(-Lap_S H, alpha) is written as (grad H, grad alpha) on the closed surface. g^m's
v^m is replaced by v* (first order in tau, like the substitution v* - tau grad p).

The Helfrich force with spontaneous curvature H0 (bending = "none": no such term).
It is minus the L2 variation, with respect to the normal velocity V, of

    E = 1/(2 Be) int (H - H0)^2 dA,

in this code's conventions (outward nu, H = tr B, unit sphere H = -2), where under the
normal motion X' = V nu (forms/curvature.py)

    d_t H = Lap_S V + ||B||^2 V,        d_t dA = -H V dA.

So, with H0 constant and Lap_S self-adjoint on the closed surface,

    dE/dt = 1/(2 Be) int [2 (H - H0)(Lap_S V + ||B||^2 V) - (H - H0)^2 H V] dA
          = 1/Be int V [Lap_S H + (H - H0) ||B||^2 - H (H - H0)^2 / 2] dA
          = -int V f dA,

    f = (1/Be) (-Lap_S H + h(H, K, H0)),
    h(H, K, H0) = -(H - H0) ||B||^2 + H (H - H0)^2 / 2
                = -(H - H0) (H (H + H0)/2 - 2 K)           (||B||^2 = H^2 - 2 K)
                = -H^3/2 + 2 H K - 2 H0 K + H0^2 H / 2.

At H0 = 0 this is the paper's (1/Be)(-Lap_S H - H^3/2 + 2 H K) (sns3). Weakly,
(f, alpha) = (1/Be) (grad H, grad alpha) + (1/Be) (h, alpha) (`helfrich_force`). The
-2 H0 K term is the variation of -(H0/Be) int H dA (d/dt int H dA = -2 int K V dA), the
H0^2 H/2 term that of H0^2/(2 Be) A. On a sphere of radius R (H = -2/R, K = H^2/4)
h = H H0 (H0 - H)/2: only H = H0 is force-free, and the pressure takes the constant
part. H0 is a `fem.Constant`: changing it does not recompile; tests/
test_spontaneous_curvature.py checks f against finite differences of the discrete E.

ALE: with mesh_motion = "ale" the vertices move with V nu + w (w tangential, the mesh
velocity), so the nodal difference (V^m_i - V^(m-1)_i)/tau approximates the derivative
along the vertex path, d_t^n V + w . grad_S V, and the normal time derivative of the
equation is that difference minus w . grad V (taken at the new level, like the convective
term). V^(m-1)_i was the value at X_i^(m-1); the point of S^(m-1) that the normal
motion takes to X_i^m is X_i^(m-1) + tau w + O(tau^2).

Linearisation around t^(m-1): <B v, v> ~ 2 <B v^(m-1), v> - <B v^(m-1), v^(m-1)>;
2 grad_v V ~ 2 v^(m-1) . grad V (Oseen), plus 2 v . grad V^(m-1) - 2 v^(m-1) . grad V^(m-1)
under inertia = "newton".

Rigid modes (docs/momentum.md). The Helfrich force, the area and volume penalties and
the multipliers' uniform forces (a uniform tension, a uniform pressure difference) are
variations of functionals that rigid motions leave unchanged. So on a closed surface
they exert no net force or torque: int f nu dA = 0 and int X x (f nu) dA = 0. Their
discrete forces do not keep this. Tested with the normal parts of the rigid motions,
alpha = (u + w x X) . nu, the term (1/Be)(grad H, grad alpha) gives (1/Be) int grad H .
grad (u . nu_h) ~ (2/Be) u . int (H + 2) nu on the unit sphere (1 % apart at h = 0.1): the
l = 1 part of the recovered curvature's error, 1.2e-4 at h = 0.1 and nearly all of the
discrete net force there. A sphere at rest then accelerates as a rigid body, which
viscosity does not damp. The solver can remove this part every step
(solver/stepping/simulation.py, `_remove_rigid_modes`; [numerics] rigid_mode_projection, on in
the converged preset).
With F_i = (f, phi_i) (`energy_force`, plus the volume multiplier's lambda c_i), the
lumped masses m_i and the rigid normal velocities r_i = (nu_i, X_i x nu_i), it replaces
F_i by F_i - m_i r_i . c, where c solves (sum_i m_i r_i r_i^T) c = sum_i r_i F_i: the
force minus its lumped L2 projection onto the rigid normal velocities. With bending =
"explicit" the Helfrich part is exact. H* (bending = "implicit"), the pressure and
lambda are unknowns of the step, so the projection takes the last solve's values. A
step's leftover net force is then their change over the step: zero at rest, and over
many steps it telescopes instead of adding up.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import (Choices, GeometryCoefficients, Parameters, PreviousState,
                                    Unknowns, add, normal_divergence)


def helfrich_lower_order(H, K, H0):
    """h(H, K, H0) = -(H - H0)(H (H + H0)/2 - 2 K): the Helfrich force without -Lap_S H."""
    return -(H - H0) * (H * (H + H0) / 2 - 2 * K)


def helfrich_force(H, K, H0, Be, alpha, dx, laplace_curvature=None):
    """(f, alpha) = (1/Be)(grad H, grad alpha) + (1/Be)(h(H, K, H0), alpha), explicit in H.

    Minus the directional derivative of E = 1/(2 Be) int (H - H0)^2 dA along the normal
    velocity alpha (module docstring); alpha may be a test function or a Function.
    `laplace_curvature`, if given, is the H of the -Lap_S H part (the last solve's H*).
    """
    gradient_curvature = H if laplace_curvature is None else laplace_curvature
    return (1 / Be * ufl.inner(ufl.grad(gradient_curvature), ufl.grad(alpha)) * dx
            + 1 / Be * helfrich_lower_order(H, K, H0) * alpha * dx)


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

    if choices.mesh_motion == "ale":
        add(a, "V", -ufl.dot(previous.mesh_velocity, ufl.grad(V)) * alpha * dx)  # [ALE]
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

    H0 = parameters.H0
    if choices.bending == "implicit":
        # -Lap_S H through H* (H0 is constant, so Lap_S (H - H0) = Lap_S H); h explicit.
        add(a, "H", -1 / Be * ufl.inner(ufl.grad(unknowns.trial["H"]), ufl.grad(alpha)) * dx)
        L += 1 / Be * helfrich_lower_order(H, K, H0) * alpha * dx
    elif choices.bending == "explicit":
        L += helfrich_force(H, K, H0, Be, alpha, dx)

    if choices.area_penalty:
        L += area_penalty_force(geometry, parameters, alpha, dx)
    return a, L


def area_penalty_force(geometry: GeometryCoefficients, parameters: Parameters, alpha, dx):
    """(omega_a / A0^2)(A - A0)(H, alpha): the paper's area penalty, a tension."""
    return (parameters.omega_a / parameters.A0**2 * (parameters.A - parameters.A0)
            * geometry.mean_curvature * alpha * dx)


def energy_force(alpha, geometry: GeometryCoefficients, parameters: Parameters,
                 choices: Choices, dx, curvature, tension=None):
    """(F, alpha): the normal forces of the V row that derive from the model's energies,
    None if there are none.

    These are the Helfrich force with H0 and the area penalty. With `tension` (a
    Constant: the mean of the last solve's pressure) they include the uniform part of the
    area multiplier's force, the tension force of the potential p_mean A. `curvature` is
    the H in the -Lap_S H part: the last solve's H* with bending = "implicit", H^m with
    "explicit". The solver, with its rigid-mode projection on, removes this force's
    rigid-mode part (module docstring, "Rigid modes"). It adds the volume penalty
    (forms/volume.py) and the volume multiplier's force itself, since it knows the
    scene's volume model.
    """
    H, K, H0, Be = geometry.mean_curvature, geometry.gauss_curvature, parameters.H0, parameters.Be
    terms = []
    if choices.bending != "none":
        terms.append(helfrich_force(H, K, H0, Be, alpha, dx, laplace_curvature=curvature))
    if choices.area_penalty:
        terms.append(area_penalty_force(geometry, parameters, alpha, dx))
    if tension is not None:  # the multiplier's force in normal_velocity_row, at p = tension
        if choices.area_constraint == "discrete-divergence":
            terms.append(tension * normal_divergence(alpha, geometry.normal) * dx)
        else:
            terms.append(-tension * H * alpha * dx)
    return sum(terms[1:], terms[0]) if terms else None
