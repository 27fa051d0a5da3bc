"""Scenes: a TOML file -> validated frozen dataclasses -> the solver.

    [surface]    kind, h, shape parameters or path (and frame_time), normals  (SurfaceSpec)
    [initial]    velocity = "zero" | "killing" | "formula", axis, angular_velocity, formula
                 (three formulas of x, y, z, checked by solver/scene/formula.py: never eval'd)
    [model]      Re, Be, omega_t, omega_a, surface, flow, bending, H0, volume, omega_v
    [numerics]   preset = "converged" | "paper", then any single choice overridden
    [time]       tau, t_end, adaptive, tolerance, tau_min, tau_max, max_steps
    [output]     every, pvd_every, plots, checkpoint, max_frames
    [solver]     method, rtol, refactor_iterations, petsc_options
    [checks]     enabled, min_quality, max_normal_drift_deg, max_area_error,
                 max_volume_error, max_curvature_mismatch, warn_fraction,
                 self_intersection   (solver/stepping/checks.py:
                 a run whose surface breaks down stops with status "failed")

Unknown sections and keys, wrong types, out-of-range values and non-finite floats
(TOML reads inf and nan: every float key, [surface] and [initial] axis included, must
be a finite number) raise InputError naming the file, the key, the value and what is
allowed, before any mesh is built. `--set section.key=value` overrides are applied
first (values parsed as TOML); an error about a key that an override set names the
override (`--set 'section.key=value'`) instead of the file. Combinations of [model]
keys that contradict each other (listed in `check_model_conflicts`) raise InputError
naming both keys. A run that would take more than [time] max_steps steps or write more
than [output] max_frames measures rows or surface frames is refused as well
(`step_count`, `frame_counts`). Nothing read from a scene reaches eval, exec, pickle
or a shell: formulas are checked syntax trees (solver/scene/formula.py), and a [solver]
petsc_options value that would make petsc4py import and call a Python object must be
one of PETSC_PYTHON_TYPES; options that would make PETSc read or write a file are refused.
"""

from __future__ import annotations

import dataclasses
import fractions
import math
import pathlib
import re
import sys
import tomllib
import types
import typing

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.scene.formula import Formula, parse_formula
from fluidsurf.solver.scene.surface_spec import MESH_NORMAL_SOURCES, SurfaceSpec


@dataclasses.dataclass(frozen=True)
class Initial:
    """Initial velocity: V = 0, p = 0, and v from the choice below (made tangential).

    Attributes:
        velocity: "zero", "killing" (v = angular_velocity * axis x X) or "formula".
        axis: the rotation axis of "killing", three finite numbers, not all zero.
        angular_velocity: of "killing".
        formula: with "formula", the three components of v as formulas of the vertex
            coordinates x, y, z (solver/scene/formula.py, checked when the scene is loaded,
            evaluated without eval): numbers, x, y, z, pi, e, + - * / ** %, comparisons
            (< <= > >= == != give 1 or 0), and the functions sin cos tan arcsin arccos
            arctan sinh cosh tanh exp log sqrt abs, arctan2(a, b), minimum(a, b),
            maximum(a, b), where(c, a, b). A rotation about z: formula = ["-y", "x", "0"].
    """

    velocity: str = "zero"                     # zero | killing | formula
    axis: tuple = (0.0, -1.0, 0.0)             # killing: v = angular_velocity * axis x X
    angular_velocity: float = 1.0
    formula: tuple = ("0", "0", "0")           # formulas of x, y, z (solver/scene/formula.py)

    def formulas(self) -> tuple[Formula, Formula, Formula]:
        """The three formulas, checked (keys "[initial] formula[0]" ... in messages).

        `formula.evaluate(x, y, z)` gives a component at the vertices.
        """
        return tuple(parse_formula(text, f"[initial] formula[{i}]")
                     for i, text in enumerate(self.formula))


@dataclasses.dataclass(frozen=True)
class Model:
    """Physical parameters (paper Section 4 defaults) and which parts of the model exist.

    Attributes:
        surface: "evolving" or "fixed" (V = 0, no geometry update, unknowns v*, p).
        flow: "navier-stokes", "stokes" (no inertial terms) or "none" (v = p = 0:
            damped Helfrich flow with the area penalty).
        bending: the Helfrich force (false: Be = infinity, no H* unknown, no bending
            terms compiled). Unset, it is true on an evolving and false on a fixed
            surface; a loaded Scene always holds the resolved bool.
        H0: spontaneous curvature in the energy 1/(2 Be) int (H - H0)^2, in the sign
            convention of H (a sphere of radius R has H = -2/R).
        Re: the Reynolds number of the surface flow (the viscous terms carry 2/Re).
        Be: the bending number: the Helfrich energy is 1/(2 Be) int (H - H0)^2.
        omega_t: the strength of the penalty on the normal part (v* . nu) of the extended
            tangential velocity v*.
        omega_a: the strength of the area penalty (omega_a / A0^2)(A - A0) H in the normal
            equation, with [numerics] area_penalty (always on with flow = "none").
        volume: the enclosed volume: "free", "multiplier" (held by one global Lagrange
            multiplier, a pressure difference) or "penalty" (pulled back with strength
            omega_v); forms/volume.py.
        omega_v: with volume = "penalty", the force -(omega_v / Vol0^2)(Vol - Vol0) in the
            normal equation.
    """

    Re: float = 1.0
    Be: float = 2.0
    omega_t: float = 1e5
    omega_a: float = 1e3
    surface: str = "evolving"
    flow: str = "navier-stokes"
    bending: bool | None = None
    H0: float = 0.0
    volume: str = "free"        # free | multiplier | penalty (enclosed volume, forms/volume.py)
    omega_v: float = 1e3        # volume penalty strength (volume = "penalty")

    @property
    def has_bending(self) -> bool:
        """bending resolved: unset means true on an evolving and false on a fixed surface."""
        return self.surface == "evolving" if self.bending is None else self.bending


@dataclasses.dataclass(frozen=True)
class Numerics:
    """Numerical choices; `preset` fills every one not set explicitly.

    Attributes:
        preset: "converged" (default) or "paper".
        D: artificial diffusion on the increment of V (paper: 62.5).
        bending: "implicit" | "explicit".
        viscous: "covariant" | "cartesian".
        area_constraint: "discrete-divergence" | "curvature".
        area_penalty: include the omega_a penalty term.
        area_correction: the constraint restores the initial area each step.
        normal: "evolved" (paper step 2), or the normals of S^m by the names of
            [surface] normals: "mesh-angle" | "mesh-area" (angle- or area-weighted vertex
            normals) | "mesh-fit" (quadric-fitted: tied to the mesh, and H, K from them
            converge).
        inertia: "oseen" | "newton".
        mesh_motion: "normal" (vertices move with V nu, the paper's motion) | "ale"
            (with V nu + w, w the tangential slide of least Dirichlet energy after the
            normal move, solver/mesh/mesh_motion.py, and the ALE terms in the equations,
            forms/normal_velocity.py).
        mesh_relaxation_rate: with "ale", the rate (per unit time) at which the slide
            pulls every triangle towards an equilateral shape, against the conformal
            condition: the weight of that energy in a step is mesh_relaxation_rate * tau
            (0: the conformal condition alone, which lets a mesh at rest drift).
        rigid_mode_projection: remove, every step, the rigid-motion part (net force and
            torque) of the normal force of the energies and multipliers, which the
            discrete curvature gives a spurious one (docs/momentum.md): a surface at rest
            then stays at rest. On in the converged preset; off in the paper preset,
            whose scheme has no such step.
        roughness_control: add to the recovered mean curvature H its grid-scale part
            as a quadric fit sees it, H_fit - ring_average(H_fit), with H_fit the mean
            curvature of each vertex's 1-ring quadric fit through the vertex
            (solver/mesh/vertex_geometry.py,
            VertexGeometry.grid_scale_curvature). The recovered H averages triangle
            gradients of the normal and does not see a roughness of the positions at
            the grid scale, so without it nothing resists that roughness and it grows
            step by step, fastest under a volume constraint (docs/mesh_motion.md,
            "Grid-scale wrinkling"). It needs no reference state, so it holds on a mesh
            that slides or distorts; on a smooth surface it adds an O(h^1.5-2) grid-scale
            term. Off in both presets (it moves the benchmarks' transients by up to a few
            per cent at coarse h); the hard-case and volume demos set it.
        quadrature_degree: of every integral.
    """

    preset: str = "converged"
    D: float | None = None
    bending: str | None = None
    viscous: str | None = None
    area_constraint: str | None = None
    area_penalty: bool | None = None
    area_correction: bool | None = None
    normal: str | None = None
    inertia: str | None = None
    mesh_motion: str | None = None
    mesh_relaxation_rate: float | None = None
    rigid_mode_projection: bool | None = None
    roughness_control: bool | None = None
    quadrature_degree: int | None = None


PRESETS = {
    # The closest reading of the printed scheme that runs the paper's benchmarks.
    "paper": dict(D=62.5, bending="explicit", viscous="cartesian", area_constraint="curvature",
                  area_penalty=True, area_correction=False, normal="evolved", inertia="oseen",
                  mesh_motion="normal", mesh_relaxation_rate=200.0,
                  rigid_mode_projection=False, roughness_control=False, quadrature_degree=4),
    # Stable to t = 40 and converging in tau and h (docs/numerics.md, "Numerical presets").
    "converged": dict(D=0.0, bending="implicit", viscous="covariant",
                      area_constraint="discrete-divergence", area_penalty=False,
                      area_correction=True, normal="evolved", inertia="oseen",
                      mesh_motion="normal", mesh_relaxation_rate=200.0,
                      rigid_mode_projection=True, roughness_control=False,
                      quadrature_degree=4),
}


@dataclasses.dataclass(frozen=True)
class ResolvedNumerics:
    """Every [numerics] choice of a scene, resolved (`Scene.resolved_numerics`): the
    values of PRESETS[preset] with the scene's own choices on top. No defaults here:
    PRESETS is the one table of them. The fields are those of Numerics, in the order
    of the presets' entries, preset last (the order of `as_dict`).
    """

    D: float
    bending: str | None         # None where the model has no bending (Model.has_bending)
    viscous: str
    area_constraint: str
    area_penalty: bool
    area_correction: bool
    normal: str
    inertia: str
    mesh_motion: str
    mesh_relaxation_rate: float
    rigid_mode_projection: bool
    roughness_control: bool
    quadrature_degree: int
    preset: str

    def as_dict(self) -> dict:
        """The choices by key, as scene.toml, provenance.json and state.npz hold them:
        without the "bending" entry where there is no bending."""
        return {key: value for key, value in dataclasses.asdict(self).items()
                if not (key == "bending" and value is None)}


@dataclasses.dataclass(frozen=True)
class Time:
    """Time stepping: uniform tau, or adaptive from tau (solver/stepping/time_step.py).

    Attributes:
        tau: the time step (adaptive: the first step, within [tau_min, tau_max]).
        t_end: the end time; the last step is shortened to land on it (`step_count`).
        adaptive: choose each step so that the estimated local error of (V, v) stays near
            `tolerance` relative to the velocity, within [tau_min, tau_max].
        tolerance: with adaptive, the local error per step aimed at, relative to the
            size of the velocity.
        tau_min, tau_max: with adaptive, the smallest and the largest step.
        max_steps: the most steps a run may take. A fixed-step scene that needs more
            (`step_count`), or an adaptive one whose initial tau would, is refused when it
            is loaded; an adaptive run that passes it is stopped. Raise it to run more.
    """

    tau: float = 4.9e-3
    t_end: float = 10.0
    adaptive: bool = False
    tolerance: float = 1e-2
    tau_min: float = 1e-6
    tau_max: float = 0.1
    max_steps: int = 1_000_000


@dataclasses.dataclass(frozen=True)
class Output:
    """What a run writes.

    Attributes:
        every: a measures.csv row (and, with checkpoint, the state) every N steps.
        pvd_every: a surface.pvd frame every N steps (0: every `every` steps).
        plots: draw the plots of measures.csv when the run ends.
        checkpoint: keep the last good state in state.npz, written at every output step
            (what `--restart` continues from).
        max_frames: the most measures.csv rows, and the most surface.pvd frames, a run may
            write (`frame_counts`: one at the start, one every `every` (`pvd_every`) steps
            and one at the end); a scene that would write more is refused when it is
            loaded. Raise it (or every / pvd_every) to write more.
    """

    every: int = 10          # measures.csv row every N steps
    pvd_every: int = 0       # surface.pvd frame every N steps (0: at `every`)
    plots: bool = True
    checkpoint: bool = True  # last good state (state.npz) at every output step
    max_frames: int = 2000


@dataclasses.dataclass(frozen=True)
class Solver:
    """Linear solver of the monolithic system.

    Attributes:
        method: "fieldsplit" (the default where there is a tangential velocity: GMRES with
            a block Gauss-Seidel preconditioner, ILU(1) on v* and a lagged LU of vertex
            blocks on the scalar fields), "lagged-lu" (the default with flow = "none":
            GMRES preconditioned by a MUMPS LU of an earlier step, refactorised when that
            is cheaper or GMRES needs more than `refactor_iterations`), "direct" (MUMPS LU
            every step, the reference) or "petsc" (only `petsc_options`, prefix-free
            options). The GMRES methods give the direct answer to rtol (the residual's);
            solver/linear/linear_solver.py says why each, docs/performance.md has the
            measurements behind the choice.
        rtol: the relative residual tolerance of GMRES; unset, the method's DEFAULT_RTOL,
            1e-10 for a method without one.
        refactor_iterations: with "lagged-lu", the most GMRES iterations on the lagged
            factorisation before the step is solved again with a fresh one.
        petsc_options: PETSc options without a prefix (e.g. {mat_mumps_icntl_14 = 50}),
            over the method's own; with "petsc", the only ones. An option that makes
            petsc4py import a Python object must name one of PETSC_PYTHON_TYPES; the
            PETSC_FILE_OPTIONS and any value with a ':' or a '/' (which would make PETSc
            read or write a file) are refused.
    """

    method: str | None = None   # unset: fieldsplit, or lagged-lu without a v (flow = "none")
    rtol: float | None = None   # unset: DEFAULT_RTOL of the method
    refactor_iterations: int = 4
    petsc_options: dict = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        if self.rtol is None and self.method is not None:
            object.__setattr__(self, "rtol", DEFAULT_RTOL.get(self.method, 1e-10))


#: Relative residual tolerance per method when the scene sets none. lagged-lu's
#: LU-preconditioned GMRES overshoots 1e-10 by orders of magnitude in its last iteration;
#: fieldsplit contracts the residual about 10x an iteration and stops just below it, so
#: at 1e-10 a 40-step Killing run drifts 2e-7 from the direct one (p), at 1e-12 2e-9
#: (tests/test_linear_solver.py), for one or two more iterations a step.
DEFAULT_RTOL = {"fieldsplit": 1e-12}


@dataclasses.dataclass(frozen=True)
class Checks:
    """Thresholds of the surface checks (`[checks]`, solver/stepping/checks.py), from
    measured runs.

    Attributes:
        enabled: false turns every check off (the non-finite values too), e.g. to look at
            a run past its breakdown.
        min_quality: the smallest triangle quality q = 4 sqrt(3) |T| / sum l^2 allowed
            (1 = equilateral; `fluidsurf surface` reports the same minimum). 0 turns it off.
        max_normal_drift_deg: the largest angle allowed between the normal field of the
            scheme and the angle-weighted vertex normal of the mesh (`normal_drift_deg`).
        max_area_error: the largest |A - A0| / A0 allowed where the area is held (a
            pressure on an evolving surface, or the area penalty).
        max_volume_error: the largest |Vol - Vol0| / Vol0 allowed with [model] volume =
            "multiplier" or "penalty".
        max_curvature_mismatch: the largest ||Lap_S X - H nu|| / ||H|| allowed
            (`curvature_mismatch`, measures.csv): the triangulation's own curvature
            vector against the scheme's recovered curvature. Their parting is a
            roughness of the positions at the grid scale that the recovered curvature,
            and so the bending energy, does not see; once it is O(1) the bending energy
            no longer describes the surface (it falls below the least energy of any
            closed surface of the genus). 0 turns it off.
        warn_fraction: one warning per check once a value passes warn_fraction x a
            maximum, or a minimum / warn_fraction (1: no warnings).
        self_intersection: at every output step (`check_measures`), fail if two
            triangles that are not neighbours intersect: a fold through the surface, which
            the per-cell checks cannot see (a vertex pushed through the opposite side
            keeps its triangles' quality and orientation). Gathered on rank 0, checked by
            CGAL, at output steps only, where it costs a small part of a run
            (docs/performance.md, "Figures behind the code's choices"). false turns it
            off.

    Inverted triangles (a cell whose unit normal has a negative dot product with its
    normal at the previous step) and non-finite x, V, v, p are always failures.

    The defaults lie between what healthy runs keep and where broken ones (the paper
    preset, too large a step, the evolving torus at a coarse h) start to fail, well
    before their area runs away; the runs measured are in docs/checks.md ("Where the
    defaults come from").
    """

    enabled: bool = True
    min_quality: float = 0.1
    max_normal_drift_deg: float = 20.0
    max_area_error: float = 0.1
    max_volume_error: float = 0.1
    max_curvature_mismatch: float = 1.0
    warn_fraction: float = 0.7
    self_intersection: bool = True


@dataclasses.dataclass(frozen=True)
class Scene:
    surface: SurfaceSpec
    initial: Initial
    model: Model
    numerics: Numerics
    time: Time
    output: Output
    solver: Solver
    checks: Checks = Checks()
    source: str = "<scene>"

    def resolved_numerics(self) -> ResolvedNumerics:
        """The preset with the explicitly set choices applied on top.

        With flow = "none" there is no pressure to carry the area constraint, so the
        area penalty is on (the paper's "no flow" comparison: damped Helfrich flow with
        the area penalty) unless the scene turns it off explicitly.

        On a fixed surface there is no normal equation, so neither area term exists
        (area_penalty and area_correction resolve to false), and nothing deforms the
        mesh (mesh_motion resolves to "normal", which there means no motion). Without
        bending there is no bending discretisation to choose: the "bending" entry is left
        out.
        """
        implied = {}
        if self.model.flow == "none":
            implied["area_penalty"] = True
        if self.model.surface == "fixed":
            implied["area_penalty"] = implied["area_correction"] = False
            implied["mesh_motion"] = "normal"  # nothing deforms the mesh to redistribute
        explicit = {key: value for key, value in dataclasses.asdict(self.numerics).items()
                    if key != "preset" and value is not None}
        absent = {} if self.model.has_bending else {"bending": None}
        preset = self.numerics.preset
        return dataclasses.replace(ResolvedNumerics(**PRESETS[preset], preset=preset),
                                   **{**implied, **explicit, **absent})

    def as_dict(self) -> dict:
        """The scene with every default filled in and the numerics resolved."""
        data = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        data["numerics"] = self.resolved_numerics().as_dict()
        data["surface"] = {k: v for k, v in data["surface"].items() if v is not None}
        if self.model.surface == "fixed":
            del data["model"]["omega_a"]  # no area penalty on a fixed surface
        return data


SECTIONS = {"surface": SurfaceSpec, "initial": Initial, "model": Model, "numerics": Numerics,
            "time": Time, "output": Output, "solver": Solver, "checks": Checks}

# (condition, allowed) per key; conditions see the value only. Every float key is
# also checked to be finite (`_coerce`), before its range.
RANGES: dict[tuple[str, str], tuple[typing.Callable, str]] = {
    ("initial", "velocity"): (lambda v: v in ("zero", "killing", "formula"),
                              "zero | killing | formula"),
    ("model", "Re"): (lambda v: v > 0, "Re > 0"),
    ("model", "Be"): (lambda v: v > 0, "Be > 0"),
    ("model", "omega_t"): (lambda v: v >= 0, "omega_t >= 0"),
    ("model", "omega_a"): (lambda v: v >= 0, "omega_a >= 0"),
    ("model", "volume"): (lambda v: v in ("free", "multiplier", "penalty"),
                          "free | multiplier | penalty"),
    ("model", "omega_v"): (lambda v: v >= 0, "omega_v >= 0"),
    ("model", "surface"): (lambda v: v in ("evolving", "fixed"), "evolving | fixed"),
    ("model", "flow"): (lambda v: v in ("navier-stokes", "stokes", "none"),
                        "navier-stokes | stokes | none"),
    ("numerics", "preset"): (lambda v: v in PRESETS, "converged | paper"),
    ("numerics", "D"): (lambda v: v >= 0, "D >= 0"),
    ("numerics", "bending"): (lambda v: v in ("implicit", "explicit"), "implicit | explicit"),
    ("numerics", "viscous"): (lambda v: v in ("covariant", "cartesian"), "covariant | cartesian"),
    ("numerics", "area_constraint"): (lambda v: v in ("discrete-divergence", "curvature"),
                                      "discrete-divergence | curvature"),
    ("numerics", "normal"): (lambda v: v in ("evolved",) + MESH_NORMAL_SOURCES,
                             " | ".join(("evolved",) + MESH_NORMAL_SOURCES)),
    ("numerics", "inertia"): (lambda v: v in ("oseen", "newton"), "oseen | newton"),
    ("numerics", "mesh_motion"): (lambda v: v in ("normal", "ale"), "normal | ale"),
    ("numerics", "mesh_relaxation_rate"): (lambda v: 0 <= v <= 1e6,
                                           "0 <= mesh_relaxation_rate <= 1e6"),
    ("numerics", "quadrature_degree"): (lambda v: 1 <= v <= 10, "1 <= quadrature_degree <= 10"),
    ("time", "tau"): (lambda v: v > 0, "tau > 0"),
    ("time", "t_end"): (lambda v: v > 0, "t_end > 0"),
    ("time", "tolerance"): (lambda v: 0 < v < 1, "0 < tolerance < 1"),
    ("time", "tau_min"): (lambda v: v > 0, "tau_min > 0"),
    ("time", "tau_max"): (lambda v: v > 0, "tau_max > 0"),
    ("time", "max_steps"): (lambda v: v >= 1, "max_steps >= 1"),
    ("output", "every"): (lambda v: v >= 1, "every >= 1"),
    ("output", "pvd_every"): (lambda v: v >= 0, "pvd_every >= 0"),
    ("output", "max_frames"): (lambda v: v >= 1, "max_frames >= 1"),
    ("solver", "method"): (lambda v: v in ("direct", "lagged-lu", "fieldsplit", "petsc"),
                           "direct | lagged-lu | fieldsplit | petsc"),
    ("solver", "rtol"): (lambda v: 0 < v < 1, "0 < rtol < 1"),
    ("solver", "refactor_iterations"): (lambda v: v >= 1, "refactor_iterations >= 1"),
    ("checks", "min_quality"): (lambda v: 0 <= v < 1, "0 <= min_quality < 1"),
    ("checks", "max_normal_drift_deg"): (lambda v: 0 < v <= 180,
                                         "0 < max_normal_drift_deg <= 180"),
    ("checks", "max_area_error"): (lambda v: v > 0, "max_area_error > 0"),
    ("checks", "max_volume_error"): (lambda v: v > 0, "max_volume_error > 0"),
    ("checks", "max_curvature_mismatch"): (lambda v: v >= 0,
                                           "max_curvature_mismatch >= 0 (0: off)"),
    ("checks", "warn_fraction"): (lambda v: 0 < v <= 1, "0 < warn_fraction <= 1"),
}


def _type_of(cls, name):
    hints = typing.get_type_hints(cls)
    return hints[name]


def _coerce(source: str, section: str, key: str, value, annotation):
    """Check a TOML value against the dataclass field's type (a float must be finite)."""
    where = f"{source}: [{section}] {key} = {value!r}"
    is_union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    allowed = typing.get_args(annotation) if is_union else (annotation,)
    allowed = [a for a in allowed if a not in (types.NoneType,)]
    for kind in allowed:
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the float range
                value = math.copysign(math.inf, value)
            if not math.isfinite(value):
                raise InputError(f"{where} is out of range: allowed a finite number")
            return value
        if kind is int and isinstance(value, int) and not isinstance(value, bool):
            return value
        if kind is bool and isinstance(value, bool):
            return value
        if kind is str and isinstance(value, str):
            return value
        if kind is tuple and isinstance(value, list):
            return tuple(value)
        if kind is dict and isinstance(value, dict):
            return dict(value)
    names = " or ".join(getattr(k, "__name__", str(k)) for k in allowed)
    raise InputError(f"{where} has the wrong type: expected {names}")


def _blame(source: str, overrides: dict, *keys: tuple[str, str]) -> str:
    """Where the values of `keys` ((section, key) pairs) came from, for a message: the
    scene file, the --set overrides that set them, or the file with those overrides."""
    texts = [overrides[key] for key in dict.fromkeys(keys) if key in overrides]
    if not texts:
        return source
    sets = ", ".join(f"--set {text!r}" for text in texts)
    return sets if len(texts) == len(set(keys)) else f"{source} with {sets}"


def _check_initial(source: str, values: dict, overrides: dict) -> None:
    """[initial] axis: three finite numbers, not all zero; formula: three checked formulas."""
    for key, length in (("axis", 3), ("formula", 3)):
        if key in values and len(values[key]) != length:
            raise InputError(f"{_blame(source, overrides, ('initial', key))}: [initial] {key} "
                             f"needs {length} entries, got {len(values[key])}")
    if "axis" in values:
        where = f"{_blame(source, overrides, ('initial', 'axis'))}: [initial] axis = " \
                f"{list(values['axis'])!r}"
        for i, entry in enumerate(values["axis"]):
            if isinstance(entry, bool) or not isinstance(entry, (int, float)):
                raise InputError(f"{where}: entry {i} = {entry!r} has the wrong type: "
                                 "expected a number")
            if not math.isfinite(entry):
                raise InputError(f"{where}: entry {i} = {entry!r} is out of range: allowed "
                                 "a finite number")
        values["axis"] = tuple(float(a) for a in values["axis"])
        if not any(values["axis"]):
            raise InputError(f"{where} is zero")
    if "formula" in values:
        for i, text in enumerate(values["formula"]):
            try:
                parse_formula(text, f"[initial] formula[{i}]")
            except InputError as error:
                raise InputError(f"{_blame(source, overrides, ('initial', 'formula'))}: "
                                 f"{error}") from None


#: The Python objects a [solver] petsc_options value may name (petsc4py imports the
#: module an option such as pc_python_type names and calls the object: any other value
#: would run code from a scene file).
PETSC_PYTHON_TYPES = ("fluidsurf.solver.linear.block_lu.VertexBlockLU",)


#: petsc_options that read or write files wherever their value says (a viewer such as
#: ksp_view = "ascii:PATH" writes PATH, options_file reads more options from a file).
PETSC_FILE_OPTIONS = ("options_file", "options_file_yaml", "history", "log_view",
                      "log_trace", "log_mpe", "malloc_dump", "malloc_view")


def _check_petsc_options(where: str, options: dict) -> None:
    """Refuse petsc_options that name a Python object outside PETSC_PYTHON_TYPES, and
    options that would read or write a file: PETSC_FILE_OPTIONS, and any value with
    a viewer's ':' or a path's '/' (no solver option needs either)."""
    for key, value in options.items():
        name = str(key).lower()
        if "python" in name and value not in PETSC_PYTHON_TYPES:
            raise InputError(
                f"{where}: [solver] petsc_options.{key} = {value!r} is not allowed: petsc4py "
                "imports and calls the Python object such an option names; allowed: "
                + " | ".join(PETSC_PYTHON_TYPES))
        if name.lstrip("-") in PETSC_FILE_OPTIONS or (
                "python" not in name and any(c in str(value) for c in ":/")):
            raise InputError(
                f"{where}: [solver] petsc_options.{key} = {value!r} is not allowed: it would "
                "make PETSc read or write a file (a viewer's 'ascii:PATH', a path); a run "
                "writes only into its output folder")


def _section(source: str, name: str, table: dict, overrides: dict | None = None):
    """One section's dataclass from its table. overrides: {(section, key): --set text}
    for the keys a --set gave, which its messages name instead of the file."""
    overrides = overrides or {}
    cls = SECTIONS[name]
    fields = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, value in table.items():
        where = _blame(source, overrides, (name, key))
        if key not in fields:
            raise InputError(f"{where}: unknown key [{name}] {key}; allowed keys: "
                             + ", ".join(sorted(fields)))
        value = _coerce(where, name, key, value, _type_of(cls, key))
        check = RANGES.get((name, key))
        if check is not None and not check[0](value):
            raise InputError(f"{where}: [{name}] {key} = {value!r} is out of range: "
                             f"allowed {check[1]}")
        values[key] = value
    if name == "initial":
        _check_initial(source, values, overrides)
    if name == "solver" and "petsc_options" in values:
        _check_petsc_options(_blame(source, overrides, ("solver", "petsc_options")),
                             values["petsc_options"])
    if name == "surface":
        try:
            return SurfaceSpec(**values)
        except InputError as error:
            # "surface.KEY = ..." names the key; other surface keys from --set may be
            # the other half of a condition between keys (0 < r < R).
            named = re.match(r"surface\.(\w+) ", str(error))
            keys = [("surface", named.group(1))] if named else []
            keys += [key for key in overrides if key[0] == "surface" and key not in keys]
            raise InputError(f"{_blame(source, overrides, *keys)}: [{error}".replace(
                "[surface.", "[surface] ", 1)) from None
    return cls(**values)


def step_count(time: Time) -> int:
    """The number of steps of tau to t_end, the last one shortened to land on t_end.

    ceil(t_end / tau), except that a last step shorter than 1e-9 tau is dropped (the one
    before it lengthened by as much), so that rounding does not add a step: t_end = 200
    tau computed as 200.00000000000003 tau takes 200 steps, 0.1 / 4.9e-3 = 20.4 takes 21.
    Past about 4e6 steps the rounding of t_end / tau (a few units in its last place) can
    exceed 1e-9, and the tolerance grows with it (8 units in the last place, at most half
    a step). For an adaptive scene: the count at its initial tau.
    """
    ratio = time.t_end / time.tau
    if math.isinf(ratio):  # beyond the float range: the exact quotient
        return math.ceil(fractions.Fraction(time.t_end) / fractions.Fraction(time.tau))
    return max(1, math.ceil(ratio - min(0.5, max(1e-9, 8 * sys.float_info.epsilon * ratio))))


def frame_counts(time: Time, output: Output) -> tuple[int, int]:
    """(measures rows, surface frames) a run of `step_count(time)` steps writes at most:
    one at the start, one every `every` (surface: `pvd_every`, 0 meaning `every`) steps,
    and one at the last step."""
    steps = step_count(time)
    every = output.every
    pvd_every = output.pvd_every or every
    return 1 + -(-steps // every), 1 + -(-steps // pvd_every)


def _count(number: int) -> str:
    return str(number) if number < 10**15 else f"about 10^{len(str(number)) - 1}"


def check_budget(time: Time, output: Output, source: str = "<scene>",
                 overrides: dict | None = None) -> None:
    """Refuse a run that would take more than [time] max_steps steps or write more than
    [output] max_frames measures rows or surface frames (`step_count`, `frame_counts`;
    for adaptive stepping, counted at its initial tau). overrides as in `_section`."""
    overrides = overrides or {}
    steps = step_count(time)
    timing = ("time", "t_end"), ("time", "tau")
    stepping = ("adaptive steps starting at" if time.adaptive else "steps of")
    at = " at that tau" if time.adaptive else ""
    if steps > time.max_steps:
        where = _blame(source, overrides, *timing, ("time", "max_steps"))
        raise InputError(
            f"{where}: [time] t_end = {time.t_end!r} in {stepping} tau = {time.tau!r} takes "
            f"{_count(steps)} steps{at}, more than [time] max_steps = {time.max_steps}: "
            "raise tau, or set [time] max_steps (or --set "
            f"time.max_steps={steps if steps < 10**15 else 'N'}) to run them")
    rows, frames = frame_counts(time, output)
    # pvd_every = 0 writes the rows' frames: the first check covers it.
    for count, key, what in ((rows, "every", "measures.csv rows"),
                             (frames, "pvd_every", "surface.pvd frames")):
        if count > output.max_frames:
            where = _blame(source, overrides, *timing, ("output", key), ("output", "max_frames"))
            every = getattr(output, key)
            raise InputError(
                f"{where}: [output] {key} = {every} writes {_count(count)} {what}{at} "
                f"({_count(steps)} {stepping} tau = {time.tau!r} to t_end = {time.t_end!r}: "
                f"one at the start, one every {every} steps, one at the end), more than "
                f"[output] max_frames = {output.max_frames}: raise {key}, or set [output] "
                f"max_frames (or --set output.max_frames={count})")


def parse_override(text: str) -> tuple[str, str, object]:
    """'section.key=value' -> (section, key, value), the value read as TOML."""
    if "=" not in text or "." not in text.split("=", 1)[0]:
        raise InputError(f"--set {text!r}: expected section.key=value")
    path, raw = text.split("=", 1)
    section, key = path.strip().split(".", 1)
    try:
        value = tomllib.loads(f"value = {raw.strip()}")["value"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return section.strip(), key.strip(), value


def scene_from_dict(data: dict, source: str = "<scene>", overrides=()) -> Scene:
    """Validate a scene given as nested dicts (a parsed TOML file).

    overrides: "section.key=value" texts (--set), applied before validation; an error
    about a key one of them set names it instead of `source`.
    """
    data = {name: dict(table) if isinstance(table, dict) else table
            for name, table in data.items()}
    given = {}  # (section, key) -> the --set text that gave its value
    for text in overrides:
        section, key, value = parse_override(text)
        data.setdefault(section, {})
        if not isinstance(data[section], dict):
            raise InputError(f"--set {text!r}: {section} is not a section")
        data[section][key] = value
        given[(section, key)] = text.strip()
    for name, table in data.items():
        if name not in SECTIONS:
            where = _blame(source, given, *[(name, key) for key in table]) \
                if isinstance(table, dict) and table else source
            raise InputError(f"{where}: unknown section [{name}]; allowed: "
                             + ", ".join(SECTIONS))
        if not isinstance(table, dict):
            raise InputError(f"{source}: {name} must be a section [{name}], got {table!r}")
    if "path" in data.get("surface", {}) and source not in ("<scene>",):
        path = pathlib.Path(data["surface"]["path"])
        if not path.is_absolute():
            data["surface"]["path"] = str((pathlib.Path(source).parent / path).resolve())
    sections = {name: _section(source, name, data.get(name, {}), given) for name in SECTIONS}
    timing = sections["time"]
    if timing.adaptive and not timing.tau_min <= timing.tau <= timing.tau_max:
        where = _blame(source, given, *[("time", key) for key in
                                        ("adaptive", "tau", "tau_min", "tau_max")])
        raise InputError(f"{where}: [time] adaptive stepping starts at tau = {timing.tau!r}, "
                         f"outside [tau_min, tau_max] = [{timing.tau_min!r}, {timing.tau_max!r}]")
    check_budget(timing, sections["output"], source, given)
    explicit = {(name, key) for name, table in data.items() for key in table}
    model = check_model_conflicts(sections["model"], sections["numerics"], explicit, source,
                                  given)
    if sections["solver"].method is None:
        sections["solver"] = dataclasses.replace(
            sections["solver"], method="lagged-lu" if model.flow == "none" else "fieldsplit")
    if sections["solver"].method == "fieldsplit" and model.flow == "none":
        where = _blame(source, given, ("solver", "method"), ("model", "flow"))
        raise InputError(f'{where}: [solver] method = "fieldsplit" with [model] flow = '
                         '"none": the split separates the tangential velocity from the '
                         'scalar fields, and this scene has no tangential velocity; use '
                         '"lagged-lu"')
    return Scene(**{**sections, "model": model}, source=source)


def check_model_conflicts(model: Model, numerics: Numerics, explicit: set,
                          source: str = "<scene>", overrides: dict | None = None) -> Model:
    """Reject contradictory [model] combinations; return the model with bending resolved.

    explicit: the (section, key) pairs the scene set itself (file or --set). overrides:
    {(section, key): --set text} of those a --set gave, named in the message. The
    conflicts, each an InputError naming the keys:

    - surface = "fixed" (no normal equation, V = 0) with flow = "none" (nothing left
      to solve), bending = true, H0 != 0, omega_a set, [numerics] bending set, or
      [numerics] area_penalty / area_correction = true (the area terms act through the
      normal equation);
    - surface = "fixed" with volume != "free" (a fixed surface keeps its volume);
    - bending = false with H0 != 0 (H0 lives in the bending energy), with flow = "none"
      (nothing would move the surface) or with [numerics] bending set (no bending
      force to discretise).
    """
    def conflict(message, *keys):
        where = _blame(source, overrides or {},
                       *[key if isinstance(key, tuple) else ("model", key) for key in keys])
        raise InputError(f"{where}: [model] {message}")

    if model.surface == "fixed":
        if model.flow == "none":
            conflict('surface = "fixed" with flow = "none" leaves nothing to solve (no V, no v)',
                     "surface", "flow")
        if model.bending:
            conflict('surface = "fixed" with bending = true: a fixed surface has no normal '
                     "equation for the bending force to act in", "surface", "bending")
        if model.H0 != 0:
            conflict(f'surface = "fixed" with H0 = {model.H0!r}: the spontaneous curvature '
                     "acts through the bending force, which a fixed surface does not have",
                     "surface", "H0")
        if ("model", "omega_a") in explicit:
            conflict(f'surface = "fixed" with omega_a = {model.omega_a!r}: the area penalty '
                     "acts in the normal equation, which a fixed surface does not have",
                     "surface", "omega_a")
        for key in ("area_penalty", "area_correction"):
            if getattr(numerics, key):
                conflict(f'surface = "fixed" with [numerics] {key} = true: the area terms act '
                         "through the normal equation, which a fixed surface does not have",
                         "surface", ("numerics", key))
        if model.volume != "free":
            conflict(f'surface = "fixed" with volume = "{model.volume}": a fixed surface '
                     'keeps its volume by itself; use volume = "free"', "surface", "volume")
        if ("numerics", "bending") in explicit:
            conflict('surface = "fixed" with [numerics] bending set: a fixed surface has no '
                     "bending force to discretise", "surface", ("numerics", "bending"))
    model = dataclasses.replace(model, bending=model.has_bending)
    if not model.bending:
        if model.H0 != 0:
            conflict(f"bending = false with H0 = {model.H0!r}: the spontaneous curvature "
                     "lives in the bending energy", "bending", "H0")
        if model.flow == "none":
            conflict('bending = false with flow = "none": nothing would move the surface',
                     "bending", "flow")
        if ("numerics", "bending") in explicit:
            conflict("bending = false with [numerics] bending set: there is no bending force "
                     "to discretise", "bending", ("numerics", "bending"))
    return model


def load_scene(path: str, overrides=()) -> Scene:
    """Read and validate a scene file."""
    file = pathlib.Path(path)
    if not file.is_file():
        raise InputError(f"{path}: no such scene file")
    try:
        data = tomllib.loads(file.read_text())
    except tomllib.TOMLDecodeError as error:
        raise InputError(f"{path}: not valid TOML ({error})") from None
    return scene_from_dict(data, str(file), overrides)
