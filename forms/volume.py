r"""The enclosed-volume constraint (as in Krause & Voigt's fluid deformable surfaces with
conserved enclosed volume): a Lagrange multiplier or a penalty on the normal equation.

The enclosed volume is Vol(S) = (1/3) int X . nu dA, and under a normal velocity V
(outward nu) d_t Vol = int V dA.

volume = "multiplier": one global unknown lambda, a pressure difference (inside minus
outside) that acts on the normal equation as an outward force when positive. With the
vertex velocities V_i nu_i of the explicit move, the polyhedral volume changes at the rate

    dVol_h/dt = sum_i V_i nu_i . int phi_i n_h dA = sum_i c_i V_i,
    c_i = nu_i . int phi_i n_h dA        (n_h: outward normal of the flat triangles)

exactly (not the product V nu of two P1 fields, which would miss it by O(h^2)). The
constraint row and, as its adjoint, the force column are both c:

    normal row:      ... - lambda c_i ... = 0                 [force on the right]
    constraint row:  sum_i c_i V_i = (Vol0 - Vol^m) / tau     [volume correction]

The right-hand side restores the initial volume each step, so only the O(tau^2)
curvature of the volume along one explicit move remains, and it does not accumulate.
lambda is eliminated in the solver (a bordered system: two solves with one
factorisation, solver/stepping/simulation.py). The form here is the vector part int phi_i n_h;
the solver contracts it with the nodal normals nu_i.

volume = "penalty": the force -(omega_v / Vol0^2) (Vol - Vol0) on the right of the
normal equation, like the paper's area penalty.
"""

from __future__ import annotations

import ufl

from fluidsurf.forms.common import Parameters, Unknowns


def volume_variation_form(test_vector, cell_normal, dx):
    """int phi_i n_h dA per vertex and component (test_vector: a P1^3 test function).

    cell_normal: n_h of the triangles, oriented outward (the caller fixes the sign of
    UFL's CellNormal, which follows the cells' vertex order).
    """
    return ufl.dot(cell_normal, test_vector) * dx


def volume_penalty_force(unknowns: Unknowns, parameters: Parameters, dx):
    """The penalty's linear form on the right of the normal equation."""
    volume, volume0 = parameters.volume, parameters.volume0
    return -parameters.omega_v / volume0**2 * (volume - volume0) * unknowns.test["V"] * dx
