"""Exact geometry of the built-in shapes, for initial normals and error reports.

Every shape is the zero level set of an implicit function F with grad F pointing
outward. From the gradient g and the Hessian of F at a point of the surface:

    nu = g / |g|,   B = -P Hess(F) P / |g|   (P = I - nu nu^T),
    H = tr B,       K = (H^2 - B:B) / 2,

the sign convention of the whole code (outward nu, B = -grad_S nu, so a sphere of
radius R has H = -2/R and K = 1/R^2). The Hessian is analytic for the sphere, the
ellipsoid, the torus and the harmonic sphere; for the perturbed sphere it is the
4th-order central difference of the analytic gradient (truncation about 1e-13 at the
step used), far below any discretisation error it is compared with.

`SphereMode` is the closed form of a small shape mode of the unit sphere (the damped
oscillator M u'' + C u' + K u = 0 of docs/linear_modes.md), the benchmark the
harmonic sphere starts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.polynomial import legendre


def _curvature_from_implicit(gradient: np.ndarray, hessian: np.ndarray):
    norm = np.linalg.norm(gradient, axis=1)
    normal = gradient / norm[:, None]
    projection = np.eye(3)[None, :, :] - normal[:, :, None] * normal[:, None, :]
    shape_operator = -np.einsum("nij,njk,nkl->nil", projection, hessian, projection)
    shape_operator /= norm[:, None, None]
    mean = np.einsum("nii->n", shape_operator)
    gauss = 0.5 * (mean**2 - np.einsum("nij,nij->n", shape_operator, shape_operator))
    return normal, mean, gauss


@dataclasses.dataclass(frozen=True)
class ExactShape:
    """Base class: subclasses give the implicit function's gradient and Hessian."""

    def gradient(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def hessian(self, x: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def normal(self, x: np.ndarray) -> np.ndarray:
        """Outward unit normal at points x of shape (n, 3)."""
        g = self.gradient(np.asarray(x, dtype=np.float64))
        return g / np.linalg.norm(g, axis=1)[:, None]

    def curvature(self, x: np.ndarray):
        """(normal, H, K) at points x of shape (n, 3) on the surface."""
        x = np.asarray(x, dtype=np.float64)
        return _curvature_from_implicit(self.gradient(x), self.hessian(x))


@dataclasses.dataclass(frozen=True)
class Sphere(ExactShape):
    """|x|^2 - R^2 = 0."""

    radius: float = 1.0

    def gradient(self, x):
        return 2.0 * x

    def hessian(self, x):
        return np.broadcast_to(2.0 * np.eye(3), (len(x), 3, 3)).copy()


@dataclasses.dataclass(frozen=True)
class Ellipsoid(ExactShape):
    """x^2/a^2 + y^2/b^2 + z^2/c^2 - 1 = 0."""

    a: float = 1.0
    b: float = 1.0
    c: float = 1.0

    def _inverse_squares(self):
        return 1.0 / np.array([self.a, self.b, self.c]) ** 2

    def gradient(self, x):
        return 2.0 * x * self._inverse_squares()

    def hessian(self, x):
        return np.broadcast_to(2.0 * np.diag(self._inverse_squares()), (len(x), 3, 3)).copy()


@dataclasses.dataclass(frozen=True)
class Torus(ExactShape):
    """(rho - R)^2 + z^2 - r^2 = 0, rho = sqrt(x^2 + y^2): axis z, tube radius r < R."""

    R: float = 1.0
    r: float = 0.4

    def gradient(self, x):
        rho = np.hypot(x[:, 0], x[:, 1])
        factor = 2.0 * (rho - self.R) / rho
        return np.column_stack([factor * x[:, 0], factor * x[:, 1], 2.0 * x[:, 2]])

    def hessian(self, x):
        rho = np.hypot(x[:, 0], x[:, 1])
        planar = x[:, :2] / rho[:, None]
        outer = planar[:, :, None] * planar[:, None, :]
        hess = np.zeros((len(x), 3, 3))
        hess[:, :2, :2] = 2.0 * (
            outer + ((rho - self.R) / rho)[:, None, None] * (np.eye(2)[None] - outer)
        )
        hess[:, 2, 2] = 2.0
        return hess


@dataclasses.dataclass(frozen=True)
class PerturbedSphere(ExactShape):
    """The paper's r = 1 + r0 cos(phi) sin(3 theta) (phi azimuthal, theta polar).

    In Cartesian form, with u = x/|x|: cos(phi) sin(theta) = u_x and
    sin(3 theta) = sin(theta) (4 cos^2(theta) - 1), so r(u) = 1 + r0 u_x (4 u_z^2 - 1),
    smooth on the whole sphere (the poles included). F(x) = |x| - r(x/|x|).
    """

    r0: float = 0.4
    difference_step: float = 1e-3

    def radius(self, direction: np.ndarray) -> np.ndarray:
        """r(u) for unit directions u of shape (n, 3)."""
        return 1.0 + self.r0 * direction[:, 0] * (4.0 * direction[:, 2] ** 2 - 1.0)

    def gradient(self, x):
        length = np.linalg.norm(x, axis=1)
        u = x / length[:, None]
        radius_gradient = self.r0 * np.column_stack(
            [4.0 * u[:, 2] ** 2 - 1.0, np.zeros(len(u)), 8.0 * u[:, 0] * u[:, 2]]
        )
        tangential = radius_gradient - np.sum(radius_gradient * u, axis=1)[:, None] * u
        return u - tangential / length[:, None]

    def hessian(self, x):
        step = self.difference_step
        hess = np.empty((len(x), 3, 3))
        for j in range(3):
            e = np.zeros(3)
            e[j] = step
            hess[:, :, j] = (
                -self.gradient(x + 2 * e) + 8 * self.gradient(x + e)
                - 8 * self.gradient(x - e) + self.gradient(x - 2 * e)
            ) / (12 * step)
        return 0.5 * (hess + hess.transpose(0, 2, 1))


@dataclasses.dataclass(frozen=True)
class HarmonicSphere(ExactShape):
    """r = 1 + amplitude P_l(cos theta) (theta polar from +z): the unit sphere with one
    axisymmetric spherical harmonic of degree l, normalised as the Legendre polynomial
    (P_l(1) = 1, so `amplitude` is the radius' deviation at the poles; |P_l| <= 1, so
    r > 0 for |amplitude| < 1).

    F(x) = rho - 1 - A P_l(s), rho = |x|, s = z / rho, with

        grad s  = (e_z - s u) / rho,                          u = x / rho,
        Hess s  = (3 s u u^T - s I - e_z u^T - u e_z^T) / rho^2,
        grad F  = u - A P_l'(s) grad s,
        Hess F  = (I - u u^T) / rho - A (P_l''(s) grad s grad s^T + P_l'(s) Hess s).
    """

    l: int = 2
    amplitude: float = 0.05

    def _legendre(self, s: np.ndarray, derivative: int = 0) -> np.ndarray:
        series = legendre.Legendre.basis(self.l)
        return (series.deriv(derivative) if derivative else series)(s)

    def radius(self, direction: np.ndarray) -> np.ndarray:
        """r(u) for unit directions u of shape (n, 3)."""
        return 1.0 + self.amplitude * self._legendre(direction[:, 2])

    def _polar(self, x):
        rho = np.linalg.norm(x, axis=1)
        u = x / rho[:, None]
        s = u[:, 2]
        grad_s = (np.array([0.0, 0.0, 1.0])[None, :] - s[:, None] * u) / rho[:, None]
        return rho, u, s, grad_s

    def gradient(self, x):
        _, u, s, grad_s = self._polar(x)
        return u - (self.amplitude * self._legendre(s, 1))[:, None] * grad_s

    def hessian(self, x):
        rho, u, s, grad_s = self._polar(x)
        outer_u = u[:, :, None] * u[:, None, :]
        e_z = np.zeros_like(u)
        e_z[:, 2] = 1.0
        mixed = e_z[:, :, None] * u[:, None, :]
        eye = np.eye(3)[None]
        hess_s = (3 * s[:, None, None] * outer_u - s[:, None, None] * eye
                  - mixed - mixed.transpose(0, 2, 1)) / (rho**2)[:, None, None]
        first, second = self._legendre(s, 1), self._legendre(s, 2)
        return ((eye - outer_u) / rho[:, None, None]
                - self.amplitude * (second[:, None, None] * grad_s[:, :, None] * grad_s[:, None, :]
                                    + first[:, None, None] * hess_s))


@dataclasses.dataclass(frozen=True)
class SphereMode:
    """A small shape mode of the unit sphere at rest, r = 1 + u(t) P_l(cos theta), with
    the inextensible tangential flow it drives (rho = 1, surface viscosity 1/Re, bending
    rigidity 1/Be, energy 1/(2 Be) int H^2, H0 = 0; docs/linear_modes.md derives it):

        M u'' + C u' + K u = 0,    M = 1 + 4 / (l (l+1)),
        C = (4 / Re) (l-1)(l+2) / (l (l+1)),    K = (1 / Be) (l-1) l (l+1) (l+2).

    u ~ exp(s t) for the roots s of M s^2 + C s + K = 0: a damped oscillation
    (decay_rate C / (2 M), angular_frequency sqrt(K/M - decay_rate^2)) when
    C^2 < 4 M K, otherwise two real decay rates (`rates`, slow first).
    """

    l: int
    Re: float
    Be: float

    def __post_init__(self):
        if not (isinstance(self.l, int) and self.l >= 2):
            raise ValueError(f"l = {self.l!r}: the shape modes start at l = 2")
        if not (self.Re > 0 and self.Be > 0):
            raise ValueError(f"Re = {self.Re!r}, Be = {self.Be!r}: both must be > 0")

    @property
    def eigenvalue(self) -> int:
        """l (l+1), minus the eigenvalue of Lap_S on the unit sphere."""
        return self.l * (self.l + 1)

    @property
    def M(self) -> float:
        return 1.0 + 4.0 / self.eigenvalue

    @property
    def C(self) -> float:
        return 4.0 / self.Re * (self.l - 1) * (self.l + 2) / self.eigenvalue

    @property
    def K(self) -> float:
        return (self.l - 1) * self.l * (self.l + 1) * (self.l + 2) / self.Be

    @property
    def discriminant(self) -> float:
        return self.C**2 - 4.0 * self.M * self.K

    @property
    def overdamped(self) -> bool:
        return self.discriminant >= 0

    @property
    def roots(self) -> tuple[complex, complex]:
        """The two roots s of M s^2 + C s + K (real parts < 0)."""
        root = np.sqrt(complex(self.discriminant))
        return ((-self.C + root) / (2 * self.M), (-self.C - root) / (2 * self.M))

    @property
    def decay_rate(self) -> float:
        """C / (2 M): the envelope's rate of an oscillation (the mean of the two real rates
        of an overdamped mode)."""
        return self.C / (2 * self.M)

    @property
    def angular_frequency(self) -> float | None:
        """sqrt(K/M - (C/(2M))^2), None if overdamped."""
        return None if self.overdamped else float(np.sqrt(-self.discriminant) / (2 * self.M))

    @property
    def period(self) -> float | None:
        omega = self.angular_frequency
        return None if omega is None else 2 * np.pi / omega

    @property
    def rates(self) -> tuple[float, float] | None:
        """The two real decay rates -s (slow, fast) of an overdamped mode, else None."""
        if not self.overdamped:
            return None
        return tuple(sorted(-s.real for s in self.roots))

    def solution(self, t, u0: float = 1.0, du0: float = 0.0) -> np.ndarray:
        """u(t) from u(0) = u0, u'(0) = du0."""
        t = np.asarray(t, dtype=np.float64)
        s1, s2 = self.roots
        if abs(s1 - s2) <= 1e-12 * abs(s1):  # critically damped
            return ((u0 + (du0 - s1.real * u0) * t) * np.exp(s1.real * t))
        a = (du0 - s2 * u0) / (s1 - s2)
        return np.real(a * np.exp(s1 * t) + (u0 - a) * np.exp(s2 * t))
