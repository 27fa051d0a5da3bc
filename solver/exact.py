"""Exact geometry of the built-in shapes, for initial normals and error reports.

Every shape is the zero level set of an implicit function F with grad F pointing
outward. From the gradient g and the Hessian of F at a point of the surface:

    nu = g / |g|,   B = -P Hess(F) P / |g|   (P = I - nu nu^T),
    H = tr B,       K = (H^2 - B:B) / 2,

the sign convention of the whole code (outward nu, B = -grad_S nu, so a sphere of
radius R has H = -2/R and K = 1/R^2). The Hessian is analytic for the sphere, the
ellipsoid and the torus; for the perturbed sphere it is the 4th-order central
difference of the analytic gradient (truncation about 1e-13 at the step used), far
below any discretisation error it is compared with.
"""

from __future__ import annotations

import dataclasses

import numpy as np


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
