r"""The implicit mean curvature H* (bending = "implicit"), the row of test function phi.

H* is the mean curvature at t^m + tau predicted from the normal motion being solved
for: under normal velocity V, with these conventions (outward nu, H = tr B, unit
sphere H = -2), d_t H = Lap_S V + ||B||^2 V. Weakly:

    (H*, phi) + tau (grad V, grad phi) - tau (||B||^2 V, phi) = (H^m, phi).

The normal equation then uses (1/Be)(grad H*, grad alpha) for the -Lap_S H part of the
Helfrich force, which makes the stiff fourth-order part implicit (a tau Lap_S^2 V
term on the left), which removes the need for the artificial diffusion D (docs/numerics.md,
"Numerical presets": the converged preset runs to t = 40 with D = 0). A spontaneous
curvature H0 changes nothing here: it is constant, so Lap_S (H - H0) = Lap_S H, and its
terms -2 H0 K + H0^2 H/2 of the force stay explicit in the normal equation
(forms/normal_velocity.py).
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import Choices, GeometryCoefficients, Parameters, Unknowns, add


def implicit_curvature_row(unknowns: Unknowns, geometry: GeometryCoefficients,
                           parameters: Parameters, choices: Choices, dx):
    """Bilinear forms {trial field: form} and the linear form of the H* row."""
    H_star, phi = unknowns.trial["H"], unknowns.test["H"]
    V = unknowns.trial["V"]
    tau = parameters.tau
    a: dict = {}
    add(a, "H", H_star * phi * dx)
    add(a, "V", tau * ufl.inner(ufl.grad(V), ufl.grad(phi)) * dx)
    add(a, "V", -tau * geometry.norm_squared * V * phi * dx)
    L = geometry.mean_curvature * phi * dx
    return a, L
