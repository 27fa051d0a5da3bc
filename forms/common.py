"""What every equation's forms take: unknowns, coefficients, parameters, choices.

The containers hold UFL objects only (dolfinx `Function`s and `Constant`s are UFL
coefficients); the solver creates and fills them, the equation modules read them.
Nothing here builds a mesh or solves anything.

Sign conventions (docs/method.md, "Conventions"): outward normal nu, B = -grad_S nu,
H = tr B (unit sphere: H = -2), K = det B, P = I - nu (x) nu from the P1 vertex normal.
On the manifold mesh `ufl.grad` of a P1 field is the tangential gradient along the
flat triangles, i.e. grad_S on S_h; for a vector field its rows are the gradients of
the Cartesian components.
"""

from __future__ import annotations

import dataclasses

import ufl

#: The unknowns a scene may have, in the order of the monolithic block system.
FIELDS = ("V", "v", "p", "H")
FIELD_NAMES = {"V": "normal velocity V", "v": "intermediate tangential velocity v*",
               "p": "pressure p", "H": "implicit mean curvature H*"}


@dataclasses.dataclass(frozen=True)
class Unknowns:
    """Trial and test functions of the active fields (None where a field is inactive)."""

    trial: dict
    test: dict

    def has(self, name: str) -> bool:
        return name in self.trial


@dataclasses.dataclass(frozen=True)
class GeometryCoefficients:
    """P1 fields filled by the C++ geometry module each step, on S^m."""

    normal: object           # nu^m, P1^3 unit vertex normals
    shape_operator: object   # B^m, P1^(3x3)
    mean_curvature: object   # H^m = tr B^m
    gauss_curvature: object  # K^m = (H^2 - B:B)/2
    norm_squared: object     # ||B^m||^2 = B:B

    @property
    def projection(self):
        """P = I - nu (x) nu."""
        return ufl.Identity(3) - ufl.outer(self.normal, self.normal)


@dataclasses.dataclass(frozen=True)
class PreviousState:
    """Solution at t^(m-1), the point of linearisation."""

    normal_velocity: object      # V^(m-1), P1
    tangential_velocity: object  # v^(m-1), P1^3 (after the projection step)
    mesh_velocity: object = None  # w, P1^3: the vertices' tangential velocity (ALE), or None


@dataclasses.dataclass(frozen=True)
class Parameters:
    """Numbers that change between runs: `fem.Constant`s, so nothing is recompiled."""

    Re: object        # Reynolds number
    Be: object        # bending capillary number
    H0: object        # spontaneous curvature (sign convention of H: unit sphere H = -2)
    tau: object       # time step
    D: object         # artificial diffusion on the increment of V
    omega_t: object   # penalty on the normal part of the extended velocity
    omega_a: object   # area penalty
    A0: object        # initial area
    A: object         # current area
    omega_v: object   # enclosed-volume penalty (forms/volume.py)
    volume0: object   # initial enclosed volume
    volume: object    # current enclosed volume


@dataclasses.dataclass(frozen=True)
class Choices:
    """Numerical readings of the scheme that change the forms (compile-time).

    No defaults here: the defaults are the scene's presets (solver/scene/scene.py,
    PRESETS), resolved before the forms are built.

    Attributes:
        viscous: "covariant" (P grad v P : P grad alpha P, the continuous operator) or
            "cartesian" (grad v : grad alpha, the literal component reading of
            (num4space), which adds a damping (B v, B alpha)/Re).
        bending: "implicit" (through the extra unknown H* = H + tau(Lap V + ||B||^2 V)),
            "explicit" (H^m in the force, as printed) or "none" (no Helfrich force,
            Be = infinity: the scene's [model] bending = false; no H* unknown).
        area_constraint: "discrete-divergence" ((p, div_h(alpha nu)) and
            -(div_h(V nu), beta): the exact area variation of the moving mesh) or
            "curvature" (-(p H, alpha) and (V H, beta), as printed).
        area_penalty: include (omega_a/A0^2)(A - A0) H in the normal equation (in a
            monolithic solve the pressure multiplier absorbs it: docs/numerics.md, "Numerical
            presets").
        area_correction: make the constraint restore the initial area,
            int div_h(V nu) = (A0 - A)/tau, so the O(tau^2) area error of each explicit
            mesh move does not accumulate.
        inertia: "oseen" (grad v* v^(m-1), 2 v^(m-1).grad V) or "newton" (adds the
            other half of the linearisation).
        flow: "navier-stokes" or "stokes" (no inertial terms).
        mesh_motion: "normal" (the vertices move with V nu, so a nodal value's change is
            the normal time derivative) or "ale" (they move with V nu + w, w tangential:
            each time derivative gets the derivative along w subtracted, -w . grad).
        quadrature_degree: explicit quadrature degree of every integral.
    """

    viscous: str
    bending: str
    area_constraint: str
    area_penalty: bool
    area_correction: bool
    inertia: str
    flow: str
    mesh_motion: str
    quadrature_degree: int


def measure(mesh, choices: Choices):
    """The cell measure with the explicit quadrature degree."""
    return ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": choices.quadrature_degree})


def surface_divergence(vector, normal):
    """div_S w = div w - nu . (grad w) nu for the extended field (paper, Sec. 3.2)."""
    return ufl.div(vector) - ufl.dot(normal, ufl.dot(ufl.grad(vector), normal))


def normal_divergence(scalar, normal):
    """div_h(s nu) on the triangles: the area variation of moving the mesh by s nu.

    For the P1 interpolant w of the vertex velocities s_i nu_i, d|T|/dt = int_T div_h w
    exactly. s nu here is the product of the two P1 fields, which differs from w between
    the vertices, so (div_h(V nu), 1) is the discrete dA/dt up to a term of higher order
    in h; continuously div_S(V nu) = -V H.
    """
    return ufl.div(scalar * normal)


def add(forms: dict, field: str, form) -> None:
    """Accumulate a bilinear form into the block of trial field `field`."""
    forms[field] = form if forms.get(field) is None else forms[field] + form
