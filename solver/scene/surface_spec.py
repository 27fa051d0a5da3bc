"""[surface] of a scene: which surface to build (`SurfaceSpec`), checked on construction.

The kinds, their parameters and the normal sources (solver/mesh/surfaces.py builds or
reads the triangulation, with gmsh, meshio or fluidsurf's own readers). Nothing here
imports gmsh, dolfinx or MPI: a scene is read and checked without them.
"""

from __future__ import annotations

import dataclasses
import math

from fluidsurf.solver import exact
from fluidsurf.solver.errors import InputError

KINDS = ("sphere", "ellipsoid", "torus", "perturbed-sphere", "harmonic-sphere", "file")
#: The target edge length of a gmsh surface whose spec sets none.
DEFAULT_H = 0.1
#: The harmonic sphere's degree and amplitude when its spec sets none.
DEFAULT_L = 2
DEFAULT_AMPLITUDE = 0.01
#: The degrees of the harmonic sphere (l = 0 changes the area, l = 1 is a translation).
HARMONIC_DEGREES = range(2, 9)
#: Normals computed from a triangulation: the initial normals of [surface] normals, and
#: the normals of S^m that [numerics] normal may take instead of the evolved ones.
MESH_NORMAL_SOURCES = ("mesh-angle", "mesh-area", "mesh-fit")
NORMAL_SOURCES = ("auto", "exact", "gmsh") + MESH_NORMAL_SOURCES
# What "auto" resolves to: the CAD normal where gmsh has the CAD surface, the closed
# form for the radially mapped perturbed and harmonic spheres (gmsh only knows the unit
# sphere), and the triangulation's own normal for a file.
AUTO_NORMAL_SOURCE = {"sphere": "gmsh", "ellipsoid": "gmsh", "torus": "gmsh",
                      "perturbed-sphere": "exact", "harmonic-sphere": "exact",
                      "file": "mesh-fit"}


def _require(condition: bool, key: str, value, allowed: str) -> None:
    if not condition:
        raise InputError(f"surface.{key} = {value!r} is out of range: allowed {allowed}")


@dataclasses.dataclass(frozen=True)
class SurfaceSpec:
    """What surface to build, validated on construction.

    Attributes:
        kind: sphere | ellipsoid | torus | perturbed-sphere | harmonic-sphere | file.
        h: target edge length of the gmsh mesh (on the unit sphere for the perturbed
            and harmonic spheres, then mapped radially), 0 < h <= the shape's smallest
            length / 2; unset, DEFAULT_H. A file's triangles are its mesh: its h is
            None, and an h given for it is kept as `given_h` (a run warns about it).
        radius: sphere radius R > 0.
        a, b, c: ellipsoid semi-axes along x, y, z, all > 0.
        R, r: torus major and tube radius, 0 < r < R.
        r0: perturbation of r = 1 + r0 cos(phi) sin(3 theta), |r0| < 1 (r > 0).
        l, amplitude: the harmonic sphere r = 1 + amplitude P_l(cos theta) (theta polar
            from +z, P_l the Legendre polynomial, P_l(1) = 1), an integer 2 <= l <= 8 and
            |amplitude| < 1 (r > 0); unset, DEFAULT_L and DEFAULT_AMPLITUDE. Only for
            kind = "harmonic-sphere" (None for every other kind, so that their scenes
            and states do not carry them).
        path: surface file for kind = "file" (.msh via gmsh; a run's surface.pvd,
            .pvtu, .vtu or state.npz; anything meshio reads).
        normals: initial normal source, one of NORMAL_SOURCES ("auto" picks per kind:
            AUTO_NORMAL_SOURCE; a file takes auto, mesh-angle, mesh-area or mesh-fit).
        frame_time: with a .pvd path, take the frame nearest this time (unset: the last).
    """

    kind: str = "sphere"
    h: float | None = None
    radius: float = 1.0
    a: float = 1.0
    b: float = 0.8
    c: float = 0.6
    R: float = 1.0
    r: float = 0.4
    r0: float = 0.4
    l: int | None = None
    amplitude: float | None = None
    path: str | None = None
    normals: str = "auto"
    frame_time: float | None = None

    def __post_init__(self):
        _require(self.kind in KINDS, "kind", self.kind, " | ".join(KINDS))
        _require(self.normals in NORMAL_SOURCES, "normals", self.normals,
                 " | ".join(NORMAL_SOURCES))
        if self.kind != "harmonic-sphere":
            for key in ("l", "amplitude"):
                _require(getattr(self, key) is None, key, getattr(self, key),
                         'only with kind = "harmonic-sphere"')
        else:
            if self.l is None:
                object.__setattr__(self, "l", DEFAULT_L)
            if self.amplitude is None:
                object.__setattr__(self, "amplitude", DEFAULT_AMPLITUDE)
            _require(isinstance(self.l, int) and not isinstance(self.l, bool)
                     and self.l in HARMONIC_DEGREES, "l", self.l,
                     f"an integer {HARMONIC_DEGREES[0]} <= l <= {HARMONIC_DEGREES[-1]}")
        for key in ("h", "radius", "a", "b", "c", "R", "r", "r0", "amplitude", "frame_time"):
            value = getattr(self, key)
            if value is None and key in ("h", "amplitude", "frame_time"):
                continue
            _require(isinstance(value, (int, float)) and math.isfinite(value), key, value,
                     "a finite number")
        if self.frame_time is not None:
            _require(self.kind == "file" and str(self.path).lower().endswith(".pvd"),
                     "frame_time", self.frame_time,
                     'only with kind = "file" and a path to a .pvd series of frames')
        if self.kind == "file":
            _require(self.path is not None, "path", self.path, "a surface file path")
            _require(self.normals in ("auto",) + MESH_NORMAL_SOURCES, "normals", self.normals,
                     " | ".join(("auto",) + MESH_NORMAL_SOURCES) + " for a file")
            # The file's triangles are the mesh: h is not part of the spec (nor of a
            # state's scene fingerprint); the value given is kept for the warning.
            object.__setattr__(self, "_given_h", self.h)
            object.__setattr__(self, "h", None)
            return
        if self.h is None:
            object.__setattr__(self, "h", DEFAULT_H)
        _require(self.h > 0, "h", self.h, "h > 0")
        if self.kind == "sphere":
            _require(self.radius > 0, "radius", self.radius, "radius > 0")
            _require(self.h <= self.radius / 2, "h", self.h,
                     f"0 < h <= radius/2 = {self.radius / 2}")
        elif self.kind == "ellipsoid":
            for key in ("a", "b", "c"):
                _require(getattr(self, key) > 0, key, getattr(self, key), f"{key} > 0")
            smallest = min(self.a, self.b, self.c)
            _require(self.h <= smallest / 2, "h", self.h,
                     f"0 < h <= min(a, b, c)/2 = {smallest / 2}")
        elif self.kind == "torus":
            _require(self.R > 0, "R", self.R, "R > 0")
            _require(0 < self.r < self.R, "r", self.r, f"0 < r < R = {self.R}")
            _require(self.h <= self.r / 2, "h", self.h, f"0 < h <= r/2 = {self.r / 2}")
        elif self.kind == "perturbed-sphere":
            _require(abs(self.r0) < 1, "r0", self.r0,
                     "-1 < r0 < 1 (the radius 1 + r0 cos(phi) sin(3 theta) must stay positive)")
            _require(self.h <= 0.5, "h", self.h, "0 < h <= 0.5")
        elif self.kind == "harmonic-sphere":
            _require(abs(self.amplitude) < 1, "amplitude", self.amplitude,
                     "-1 < amplitude < 1 (the radius 1 + amplitude P_l(cos theta) must stay "
                     "positive)")
            _require(self.h <= 0.5, "h", self.h, "0 < h <= 0.5")
        if self.normals == "gmsh":
            _require(self.kind in ("sphere", "ellipsoid", "torus"), "normals", self.normals,
                     "gmsh normals only for sphere | ellipsoid | torus")
        if self.normals == "exact":
            _require(self.kind != "file", "normals", self.normals, "no exact normal for a file")

    @property
    def given_h(self) -> float | None:
        """The h given for a file surface (which ignores it), or None."""
        return getattr(self, "_given_h", None)

    @property
    def normal_source(self) -> str:
        return AUTO_NORMAL_SOURCE[self.kind] if self.normals == "auto" else self.normals

    @property
    def exact_shape(self) -> exact.ExactShape | None:
        """The closed form of the shape, where one is known."""
        if self.kind == "sphere":
            return exact.Sphere(self.radius)
        if self.kind == "ellipsoid":
            return exact.Ellipsoid(self.a, self.b, self.c)
        if self.kind == "torus":
            return exact.Torus(self.R, self.r)
        if self.kind == "perturbed-sphere":
            return exact.PerturbedSphere(self.r0)
        if self.kind == "harmonic-sphere":
            return exact.HarmonicSphere(self.l, self.amplitude)
        return None

    @property
    def source(self) -> str:
        """A name for messages: the file path or the kind with its parameters."""
        return self.path if self.kind == "file" else self.kind
