"""The last good state of a run (state.npz): what is written, how it is read back and checked.

A run can be continued exactly from its state.npz (`fluidsurf run SCENE --restart
RUN/state.npz --out NEW`): the file holds every value the next step reads, so the
continued run repeats the uninterrupted run's rows bit for bit (tests/test_restart.py):

    x, cells, nu, V, v, p     positions, triangles, normals, velocities, pressure
    v_star, H_star            the last solve's v* and H*, the next solve's initial guess
    x0                        the positions at t = 0: the scene's surface, to compare with
    scene                     the scene's surface, initial, model and resolved numerics (JSON)
    t, step, tau              time, step count and the next step's size
    A0, volume0               the initial area and volume the constraints hold
    volume_multiplier, ksp_its   the last step's values (measures.csv shows them)
    solver, solver_costs      the linear solver's counters and costs (MonolithicSolver.policy_state)
    solver_values, solver_value_counts   the values of the matrix its held factorisation
                              was computed from, per rank (ranks: how many wrote them)
    slide, slide_tau          ALE: the last tangential slide, the next one's initial guess
    controller_*              adaptive stepping: the step-size controller's history

Vertex arrays are gathered on rank 0 in the input numbering, so a state written on N
ranks continues on M. The file is read with numpy's loader with pickles refused, and
every array is checked for its shape, type and finite values before any is used: a
truncated, foreign or edited file is an InputError naming the file and the entry.
"""

from __future__ import annotations

import dataclasses
import json
import zipfile

import numpy as np

from fluidsurf.solver.errors import InputError

#: The layout above; a file of another format is refused with its number.
STATE_FORMAT = 2

#: Entries with one row per vertex: name -> the shape of a row.
VERTEX_ENTRIES = {"x": (3,), "x0": (3,), "nu": (3,), "V": (), "v": (3,), "p": (),
                  "v_star": (3,), "H_star": ()}
SCALAR_ENTRIES = ("t", "tau", "A0", "volume0", "volume_multiplier")
INTEGER_ENTRIES = ("step", "ksp_its", "ranks")


def scene_fingerprint(scene) -> dict:
    """What a state must have been computed with to continue in `scene`: the surface,
    the initial condition, the model and the resolved numerics. Time, output, solver
    and checks may differ (a longer t_end, another solver method)."""
    data = scene.as_dict()
    return {name: data[name] for name in ("surface", "initial", "model", "numerics")}


@dataclasses.dataclass
class State:
    """A state.npz's entries, checked (read_state)."""

    path: str
    arrays: dict

    def __getitem__(self, key):
        return self.arrays[key]

    def __contains__(self, key) -> bool:
        return key in self.arrays

    @property
    def t(self) -> float:
        return float(self.arrays["t"])

    @property
    def step(self) -> int:
        return int(self.arrays["step"])

    @property
    def vertices(self) -> int:
        return len(self.arrays["x"])

    def solver_values(self, rank: int, size: int):
        """This rank's values of the held factorisation's matrix, or None (none held, or
        the state was written on another number of ranks)."""
        if "solver_values" not in self.arrays or int(self.arrays["ranks"]) != size:
            return None
        counts = self.arrays["solver_value_counts"]
        start = int(counts[:rank].sum())
        return self.arrays["solver_values"][start: start + int(counts[rank])]


def read_state(path: str) -> State:
    """Read and check a state.npz; InputError naming the file and the problem."""
    where = f"--restart {path}"
    try:
        with np.load(path, allow_pickle=False) as file:
            arrays = {key: file[key] for key in file.files}
    except FileNotFoundError:
        raise InputError(f"{where}: no such file") from None
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, KeyError) as error:
        raise InputError(f"{where}: not a fluidsurf state file, or a truncated one "
                         f"({type(error).__name__}: {error})") from None
    if "format" not in arrays:
        raise InputError(f"{where}: not a fluidsurf state file of format {STATE_FORMAT} "
                         "(no 'format' entry; files of older versions cannot be continued)")
    if arrays["format"].shape != () or int(arrays["format"]) != STATE_FORMAT:
        raise InputError(f"{where}: state format {arrays['format']}, this fluidsurf reads "
                         f"format {STATE_FORMAT}")
    missing = [key for key in (*VERTEX_ENTRIES, *SCALAR_ENTRIES, *INTEGER_ENTRIES,
                               "cells", "scene", "solver", "solver_costs") if key not in arrays]
    if missing:
        raise InputError(f"{where}: entries missing: {', '.join(missing)}")
    n = len(arrays["x"]) if arrays["x"].ndim else 0
    for key, row in VERTEX_ENTRIES.items():
        _require_real(where, key, arrays[key], (n, *row))
    for key in SCALAR_ENTRIES:
        _require_real(where, key, arrays[key], ())
    for key in INTEGER_ENTRIES:
        value = arrays[key]
        if value.shape != () or value.dtype.kind not in "iu" or int(value) < 0:
            raise InputError(f"{where}: entry {key} must be a non-negative integer, got "
                             f"{value!r}")
    if not float(arrays["tau"]) > 0:
        raise InputError(f"{where}: entry tau = {float(arrays['tau'])!r} must be > 0")
    cells = arrays["cells"]
    if (cells.ndim != 2 or cells.shape[1] != 3 or cells.dtype.kind not in "iu"
            or (cells.size and (cells.min() < 0 or cells.max() >= n))):
        raise InputError(f"{where}: entry cells must be (m, 3) vertex indices below {n}")
    if arrays["scene"].dtype.kind != "U" or arrays["scene"].shape != ():
        raise InputError(f"{where}: entry scene must be one string")
    try:
        arrays["scene"] = json.loads(str(arrays["scene"]))
    except ValueError as error:
        raise InputError(f"{where}: entry scene is not JSON ({error})") from None
    solver = arrays["solver"]
    if solver.shape != (9,) or solver.dtype.kind not in "iu" or solver.min() < 0:
        raise InputError(f"{where}: entry solver must hold 9 non-negative integers")
    _require_real(where, "solver_costs", arrays["solver_costs"], (2,))
    if "solver_values" in arrays:
        counts = arrays.get("solver_value_counts")
        _require_real(where, "solver_values", arrays["solver_values"],
                      arrays["solver_values"].shape[:1])
        if (counts is None or counts.ndim != 1 or counts.dtype.kind not in "iu"
                or counts.min(initial=0) < 0
                or int(counts.sum()) != len(arrays["solver_values"])
                or int(arrays["ranks"]) != len(counts)):
            raise InputError(f"{where}: entries solver_values, solver_value_counts and "
                             "ranks do not agree")
    for key in ("slide", "controller_previous_V", "controller_previous_v",
                "controller_before_V", "controller_before_v"):
        if key in arrays:
            row = {"slide": (2,), "controller_previous_v": (3,),
                   "controller_before_v": (3,)}.get(key, ())
            _require_real(where, key, arrays[key], (n, *row))
    return State(str(path), arrays)


def _require_real(where: str, key: str, value: np.ndarray, shape: tuple) -> None:
    if value.dtype.kind != "f" or value.shape != shape:
        raise InputError(f"{where}: entry {key} has shape {value.shape} and type "
                         f"{value.dtype}, expected floats of shape {shape}")
    if not np.all(np.isfinite(value)):
        raise InputError(f"{where}: entry {key} has non-finite values")


def check_state_scene(state: State, scene) -> None:
    """Refuse a state written by another scene (before any mesh is built), and one
    with nothing left to do."""
    # The JSON round trip gives the state's types (lists for tuples).
    expected = json.loads(json.dumps(scene_fingerprint(scene)))
    found = state["scene"]
    for section in expected:
        theirs = found.get(section, {})
        for key in sorted(set(expected[section]) | set(theirs)):
            if expected[section].get(key) != theirs.get(key):
                raise InputError(
                    f"--restart {state.path}: written by another scene: [{section}] {key} "
                    f"is {_show(theirs.get(key))} in the state and "
                    f"{_show(expected[section].get(key))} in {scene.source}")
    t_end = scene.time.t_end
    if state.t >= t_end - 1e-9 * scene.time.tau:
        raise InputError(f"--restart {state.path}: the state is at t = {state.t:.6g}, and "
                         f"[time] t_end = {t_end:g}: nothing left to do (raise t_end to go on)")


def check_state_surface(state: State, x0: np.ndarray) -> None:
    """Refuse a state whose t = 0 surface is not the scene's (x0: the scene's initial
    positions in the input numbering, on rank 0)."""
    if len(x0) != state.vertices:
        raise InputError(f"--restart {state.path}: {state.vertices} vertices, but the scene's "
                         f"surface has {len(x0)}; was it written by this scene?")
    scale = float(np.ptp(x0, axis=0).max()) or 1.0
    distance = float(np.abs(state["x0"] - x0).max()) if len(x0) else 0.0
    if not distance <= 1e-9 * scale:
        raise InputError(f"--restart {state.path}: its surface at t = 0 is not the scene's "
                         f"(vertices up to {distance:.3g} apart); was it written by this scene?")


def _show(value) -> str:
    return "unset" if value is None else json.dumps(value)
