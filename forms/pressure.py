r"""The pressure equation for p^m: paper (num5space), the row of test function beta.

Weak form on S^m:

    tau (grad p, grad beta) - (v*, grad beta) - (V H, beta)        = 0   "curvature"
    tau (grad p, grad beta) - (v*, grad beta) + (div_h(V nu), beta) = 0   "discrete-divergence"

(the two area_constraint choices)

and with area_correction the right-hand side ((A0 - A)/(tau A), beta), so that testing
with beta = 1 gives tau int div_h(V nu) = A0 - A: the next mesh area is A0 up to the
O(tau^2) error of the explicit move, which then does not accumulate.

(v*, grad beta) = -(div_S v*, beta) on the closed surface, so this is the Chorin
projection of -tau Lap_S p = -div_S v* + V H. Testing with beta = 1 leaves the
constraint int V H = 0 (resp. int div_h(V nu) = 0, the dA_h/dt of the moving mesh to
higher order in h): the constant mode of p is its Lagrange multiplier, so p has no null
space and must not be pinned. Only the discrete-divergence form keeps the mesh area
(docs/numerics.md, "Numerical presets").

On a fixed surface (no V unknown) nothing couples to the constant mode of p, which is
then a true null space; a gauge term PRESSURE_GAUGE (p, beta) makes the beta = 1 row
read PRESSURE_GAUGE int p = 0 (zero mean) and perturbs the other modes by about
PRESSURE_GAUGE / (tau lambda_1) ~ 1e-6 relative.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import (Choices, GeometryCoefficients, Parameters, Unknowns, add,
                                    normal_divergence)

PRESSURE_GAUGE = 1e-8


def pressure_row(unknowns: Unknowns, geometry: GeometryCoefficients, parameters: Parameters,
                 choices: Choices, dx):
    """Bilinear forms {trial field: form} and the linear form (None if zero) of the p row."""
    p, beta = unknowns.trial["p"], unknowns.test["p"]
    a: dict = {}
    add(a, "p", parameters.tau * ufl.inner(ufl.grad(p), ufl.grad(beta)) * dx)
    if unknowns.has("v"):
        add(a, "v", -ufl.dot(unknowns.trial["v"], ufl.grad(beta)) * dx)
    if not unknowns.has("V"):
        add(a, "p", PRESSURE_GAUGE * p * beta * dx)
    else:
        V = unknowns.trial["V"]
        if choices.area_constraint == "discrete-divergence":
            add(a, "V", normal_divergence(V, geometry.normal) * beta * dx)
        else:
            add(a, "V", -V * geometry.mean_curvature * beta * dx)
    if choices.area_correction and unknowns.has("V"):
        A, A0 = parameters.A, parameters.A0
        return a, (A0 - A) / (parameters.tau * A) * beta * dx
    return a, None  # no source: the right-hand side of the p row is zero
