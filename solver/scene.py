"""Scenes: a TOML file -> validated frozen dataclasses -> the solver.

    [surface]    kind, h, shape parameters or path, normals      (SurfaceSpec)
    [initial]    velocity = "zero" | "killing" | "formula", axis, angular_velocity, formula
    [model]      Re, Be, omega_t, omega_a, surface, flow, bending, H0, volume, omega_v
    [numerics]   preset = "converged" | "paper", then any single choice overridden
    [time]       tau, t_end, adaptive, tolerance, tau_min, tau_max
    [output]     every, pvd_every, plots, checkpoint
    [solver]     method, rtol, refactor_iterations, petsc_options
    [checks]     enabled, min_quality, max_normal_drift_deg, max_area_error,
                 max_volume_error, warn_fraction   (solver/checks.py: a run whose surface
                 breaks down stops with status "failed")

Unknown sections and keys, wrong types and out-of-range values raise InputError
naming the file, the key, the value and what is allowed, before any mesh is built.
`--set section.key=value` overrides are applied first (values parsed as TOML).
Combinations of [model] keys that contradict each other (listed in
`check_model_conflicts`) raise InputError naming both keys.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import tomllib
import types
import typing

from fluidsurf.solver.checks import Checks
from fluidsurf.solver.errors import InputError
from fluidsurf.solver.surfaces import SurfaceSpec


@dataclasses.dataclass(frozen=True)
class Initial:
    """Initial velocity: V = 0, p = 0, and v from the choice below (made tangential)."""

    velocity: str = "zero"                     # zero | killing | formula
    axis: tuple = (0.0, -1.0, 0.0)             # killing: v = angular_velocity * axis x X
    angular_velocity: float = 1.0
    formula: tuple = ("0", "0", "0")           # numpy expressions in x, y, z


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
        normal: "evolved" (paper step 2) | "mesh" (angle-weighted normals of S^m) |
            "mesh-fit" (quadric-fitted normals of S^m: tied to the mesh, and H, K from
            them converge).
        inertia: "oseen" | "newton".
        mesh_motion: "normal" (vertices move with V nu, the paper's motion) | "ale"
            (with V nu + w, w the tangential slide of least Dirichlet energy after the
            normal move, solver/mesh_motion.py, and the ALE terms in the equations,
            forms/normal_velocity.py).
        mesh_relaxation_rate: with "ale", the rate (per unit time) at which the slide
            pulls every triangle towards an equilateral shape, against the conformal
            condition: the weight of that energy in a step is mesh_relaxation_rate * tau
            (0: the conformal condition alone, which lets a mesh at rest drift).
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
    quadrature_degree: int | None = None


PRESETS = {
    # The closest reading of the printed scheme that runs the paper's benchmarks.
    "paper": dict(D=62.5, bending="explicit", viscous="cartesian", area_constraint="curvature",
                  area_penalty=True, area_correction=False, normal="evolved", inertia="oseen",
                  mesh_motion="normal", mesh_relaxation_rate=200.0, quadrature_degree=4),
    # Stable to t = 40 and converging in tau and h (see README, "Numerical presets").
    "converged": dict(D=0.0, bending="implicit", viscous="covariant",
                      area_constraint="discrete-divergence", area_penalty=False,
                      area_correction=True, normal="evolved", inertia="oseen",
                      mesh_motion="normal", mesh_relaxation_rate=200.0, quadrature_degree=4),
}


@dataclasses.dataclass(frozen=True)
class Time:
    """Time stepping: uniform tau, or adaptive from tau (solver/time_step.py).

    adaptive: choose each step so that the estimated local error of (V, v) stays near
        `tolerance` relative to the velocity, within [tau_min, tau_max].
    """

    tau: float = 4.9e-3
    t_end: float = 10.0
    adaptive: bool = False
    tolerance: float = 1e-2
    tau_min: float = 1e-6
    tau_max: float = 0.1


@dataclasses.dataclass(frozen=True)
class Output:
    every: int = 10          # measures.csv row every N steps
    pvd_every: int = 0       # surface.pvd frame every N steps (0: at `every`)
    plots: bool = True
    checkpoint: bool = True  # last good state (state.npz) at every output step


@dataclasses.dataclass(frozen=True)
class Solver:
    """Linear solver of the monolithic system.

    method: "fieldsplit" (the default where there is a tangential velocity: GMRES with a
        block Gauss-Seidel preconditioner, ILU(1) on v* and a lagged LU of vertex blocks
        on the scalar fields), "lagged-lu" (the default with flow = "none": GMRES
        preconditioned by a MUMPS LU of an earlier step, refactorised when that is
        cheaper or GMRES needs more than `refactor_iterations`), "direct" (MUMPS LU
        every step, the reference) or "petsc" (only `petsc_options`, prefix-free
        options). The GMRES methods give the direct answer to rtol (the residual's);
        solver/linear_solver.py has the measurements behind the choice.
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

    def resolved_numerics(self) -> dict:
        """The preset with the explicitly set choices applied on top.

        With flow = "none" there is no pressure to carry the area constraint, so the
        area penalty is on (the paper's "no flow" comparison: damped Helfrich flow with
        the area penalty) unless the scene turns it off explicitly.

        On a fixed surface there is no normal equation, so neither area term exists
        (area_penalty and area_correction resolve to false), and nothing deforms the
        mesh (mesh_motion resolves to "normal", which there means no motion). Without bending there is
        no bending discretisation to choose: the "bending" entry is left out.
        """
        choices = dict(PRESETS[self.numerics.preset])
        if self.model.flow == "none":
            choices["area_penalty"] = True
        if self.model.surface == "fixed":
            choices["area_penalty"] = choices["area_correction"] = False
            choices["mesh_motion"] = "normal"  # nothing deforms the mesh to redistribute
        for key, value in dataclasses.asdict(self.numerics).items():
            if key != "preset" and value is not None:
                choices[key] = value
        if not self.model.has_bending:
            del choices["bending"]
        choices["preset"] = self.numerics.preset
        return choices

    def as_dict(self) -> dict:
        """The scene with every default filled in and the numerics resolved."""
        data = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        data["numerics"] = self.resolved_numerics()
        data["surface"] = {k: v for k, v in data["surface"].items() if v is not None}
        if self.model.surface == "fixed":
            del data["model"]["omega_a"]  # no area penalty on a fixed surface
        return data


SECTIONS = {"surface": SurfaceSpec, "initial": Initial, "model": Model, "numerics": Numerics,
            "time": Time, "output": Output, "solver": Solver, "checks": Checks}

# (condition, allowed) per key; conditions see the value only.
RANGES: dict[tuple[str, str], tuple[typing.Callable, str]] = {
    ("initial", "velocity"): (lambda v: v in ("zero", "killing", "formula"),
                              "zero | killing | formula"),
    ("initial", "angular_velocity"): (math.isfinite, "a finite number"),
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
    ("model", "H0"): (math.isfinite, "a finite number"),
    ("numerics", "preset"): (lambda v: v in PRESETS, "converged | paper"),
    ("numerics", "D"): (lambda v: v >= 0, "D >= 0"),
    ("numerics", "bending"): (lambda v: v in ("implicit", "explicit"), "implicit | explicit"),
    ("numerics", "viscous"): (lambda v: v in ("covariant", "cartesian"), "covariant | cartesian"),
    ("numerics", "area_constraint"): (lambda v: v in ("discrete-divergence", "curvature"),
                                      "discrete-divergence | curvature"),
    ("numerics", "normal"): (lambda v: v in ("evolved", "mesh", "mesh-fit"),
                             "evolved | mesh | mesh-fit"),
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
    ("output", "every"): (lambda v: v >= 1, "every >= 1"),
    ("output", "pvd_every"): (lambda v: v >= 0, "pvd_every >= 0"),
    ("solver", "method"): (lambda v: v in ("direct", "lagged-lu", "fieldsplit", "petsc"),
                           "direct | lagged-lu | fieldsplit | petsc"),
    ("solver", "rtol"): (lambda v: 0 < v < 1, "0 < rtol < 1"),
    ("solver", "refactor_iterations"): (lambda v: v >= 1, "refactor_iterations >= 1"),
    ("checks", "min_quality"): (lambda v: 0 <= v < 1, "0 <= min_quality < 1"),
    ("checks", "max_normal_drift_deg"): (lambda v: 0 < v <= 180,
                                         "0 < max_normal_drift_deg <= 180"),
    ("checks", "max_area_error"): (lambda v: v > 0, "max_area_error > 0"),
    ("checks", "max_volume_error"): (lambda v: v > 0, "max_volume_error > 0"),
    ("checks", "warn_fraction"): (lambda v: 0 < v <= 1, "0 < warn_fraction <= 1"),
}


def _type_of(cls, name):
    hints = typing.get_type_hints(cls)
    return hints[name]


def _coerce(source: str, section: str, key: str, value, annotation):
    """Check a TOML value against the dataclass field's type."""
    where = f"{source}: [{section}] {key} = {value!r}"
    is_union = typing.get_origin(annotation) in (typing.Union, types.UnionType)
    allowed = typing.get_args(annotation) if is_union else (annotation,)
    allowed = [a for a in allowed if a is not type(None)]
    for kind in allowed:
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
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


def _section(source: str, name: str, table: dict):
    cls = SECTIONS[name]
    fields = {f.name for f in dataclasses.fields(cls)}
    values = {}
    for key, value in table.items():
        if key not in fields:
            raise InputError(f"{source}: unknown key [{name}] {key}; allowed keys: "
                             + ", ".join(sorted(fields)))
        value = _coerce(source, name, key, value, _type_of(cls, key))
        check = RANGES.get((name, key))
        if check is not None and not check[0](value):
            raise InputError(f"{source}: [{name}] {key} = {value!r} is out of range: "
                             f"allowed {check[1]}")
        values[key] = value
    if name == "initial":
        for key, length in (("axis", 3), ("formula", 3)):
            if key in values and len(values[key]) != length:
                raise InputError(f"{source}: [initial] {key} needs {length} entries, got "
                                 f"{len(values[key])}")
        if "axis" in values:
            values["axis"] = tuple(float(a) for a in values["axis"])
            if not any(values["axis"]):
                raise InputError(f"{source}: [initial] axis = {list(values['axis'])} is zero")
    if name == "surface":
        try:
            return SurfaceSpec(**values)
        except InputError as error:
            raise InputError(f"{source}: [{error}".replace("[surface.", "[surface] ", 1)) from None
    return cls(**values)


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
    return section, key.strip(), value


def scene_from_dict(data: dict, source: str = "<scene>", overrides=()) -> Scene:
    """Validate a scene given as nested dicts (a parsed TOML file)."""
    data = {name: dict(table) if isinstance(table, dict) else table
            for name, table in data.items()}
    for text in overrides:
        section, key, value = parse_override(text)
        data.setdefault(section, {})
        if not isinstance(data[section], dict):
            raise InputError(f"--set {text!r}: {section} is not a section")
        data[section][key] = value
    for name, table in data.items():
        if name not in SECTIONS:
            raise InputError(f"{source}: unknown section [{name}]; allowed: "
                             + ", ".join(SECTIONS))
        if not isinstance(table, dict):
            raise InputError(f"{source}: {name} must be a section [{name}], got {table!r}")
    if "path" in data.get("surface", {}) and source not in ("<scene>",):
        path = pathlib.Path(data["surface"]["path"])
        if not path.is_absolute():
            data["surface"]["path"] = str((pathlib.Path(source).parent / path).resolve())
    sections = {name: _section(source, name, data.get(name, {})) for name in SECTIONS}
    timing = sections["time"]
    if timing.adaptive and not timing.tau_min <= timing.tau <= timing.tau_max:
        raise InputError(f"{source}: [time] adaptive stepping starts at tau = {timing.tau!r}, "
                         f"outside [tau_min, tau_max] = [{timing.tau_min!r}, {timing.tau_max!r}]")
    explicit = {(name, key) for name, table in data.items() for key in table}
    model = check_model_conflicts(sections["model"], sections["numerics"], explicit, source)
    if sections["solver"].method is None:
        sections["solver"] = dataclasses.replace(
            sections["solver"], method="lagged-lu" if model.flow == "none" else "fieldsplit")
    if sections["solver"].method == "fieldsplit" and model.flow == "none":
        raise InputError(f'{source}: [solver] method = "fieldsplit" with [model] flow = '
                         '"none": the split separates the tangential velocity from the '
                         'scalar fields, and this scene has no tangential velocity; use '
                         '"lagged-lu"')
    return Scene(**{**sections, "model": model}, source=source)


def check_model_conflicts(model: Model, numerics: Numerics, explicit: set,
                          source: str = "<scene>") -> Model:
    """Reject contradictory [model] combinations; return the model with bending resolved.

    explicit: the (section, key) pairs the scene set itself (file or --set). The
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
    def conflict(message):
        raise InputError(f"{source}: [model] {message}")

    if model.surface == "fixed":
        if model.flow == "none":
            conflict('surface = "fixed" with flow = "none" leaves nothing to solve (no V, no v)')
        if model.bending:
            conflict('surface = "fixed" with bending = true: a fixed surface has no normal '
                     "equation for the bending force to act in")
        if model.H0 != 0:
            conflict(f'surface = "fixed" with H0 = {model.H0!r}: the spontaneous curvature '
                     "acts through the bending force, which a fixed surface does not have")
        if ("model", "omega_a") in explicit:
            conflict(f'surface = "fixed" with omega_a = {model.omega_a!r}: the area penalty '
                     "acts in the normal equation, which a fixed surface does not have")
        for key in ("area_penalty", "area_correction"):
            if getattr(numerics, key):
                conflict(f'surface = "fixed" with [numerics] {key} = true: the area terms act '
                         "through the normal equation, which a fixed surface does not have")
        if model.volume != "free":
            conflict(f'surface = "fixed" with volume = "{model.volume}": a fixed surface '
                     'keeps its volume by itself; use volume = "free"')
        if ("numerics", "bending") in explicit:
            conflict('surface = "fixed" with [numerics] bending set: a fixed surface has no '
                     "bending force to discretise")
    model = dataclasses.replace(model, bending=model.has_bending)
    if not model.bending:
        if model.H0 != 0:
            conflict(f"bending = false with H0 = {model.H0!r}: the spontaneous curvature "
                     "lives in the bending energy")
        if model.flow == "none":
            conflict('bending = false with flow = "none": nothing would move the surface')
        if ("numerics", "bending") in explicit:
            conflict("bending = false with [numerics] bending set: there is no bending force "
                     "to discretise")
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
