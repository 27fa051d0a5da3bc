"""Restarts and reproducibility: a run continued from its state.npz repeats the
uninterrupted run bit for bit, two runs of a scene agree, and a state that does not
belong to the scene, or is damaged, is refused before any work."""

from __future__ import annotations

import csv
import os
import signal
import time
import zipfile

import numpy as np
import pytest

from conftest import FLUIDSURF, run_command
from fluidsurf.solver.errors import InputError, RunInterrupted
from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.run import run_scene

STEPS, STOP = 40, 20


def scene_data(method: str, mesh_motion: str = "normal", adaptive: bool = False) -> dict:
    # With ALE or adaptive steps the evolved normal drifts past the checks' 20 deg on
    # the coarsest mesh.
    coarsest = mesh_motion == "normal" and not adaptive
    data = {"surface": {"kind": "perturbed-sphere", "h": 0.25 if coarsest else 0.2},
            "time": {"tau": 0.01, "t_end": 0.01 * STEPS},
            "output": {"every": 5, "plots": False},
            "numerics": {"mesh_motion": mesh_motion},
            "solver": {"method": method}}
    if adaptive:
        data["time"].update(adaptive=True, tolerance=0.05)
    return data


def rows(folder) -> list[dict]:
    with open(folder / "measures.csv") as file:
        return [{key: value for key, value in row.items() if key != "wall_s"}
                for row in csv.DictReader(file)]


def interrupt_at(step: int):
    """An on_output that sends this process SIGTERM at an output step: the run stops
    there as under `kill`."""
    def on_output(simulation, row):
        if simulation.step_index == step:
            os.kill(os.getpid(), signal.SIGTERM)
    return on_output


@pytest.mark.parametrize("method,mesh_motion,adaptive", [
    ("fieldsplit", "normal", False), ("lagged-lu", "normal", False),
    ("direct", "normal", False), ("fieldsplit", "ale", False), ("fieldsplit", "normal", True)])
def test_a_restart_repeats_the_uninterrupted_run_bit_for_bit(tmp_path, method, mesh_motion,
                                                             adaptive):
    """40 steps straight, and the same stopped by SIGTERM at step 20 and continued from
    its state.npz: every value of every row agrees exactly (the lagged factorisation,
    the initial guesses, the mesh motion's and the step-size controller's history are
    carried or rebuilt alike)."""
    scene = scene_from_dict(scene_data(method, mesh_motion, adaptive))
    straight, first, second = tmp_path / "straight", tmp_path / "first", tmp_path / "second"
    run_scene(scene, str(straight), progress=False)
    stop = 10 if adaptive else STOP  # an output step of the adaptive run
    with pytest.raises(RunInterrupted) as interruption:
        run_scene(scene, str(first), progress=False, on_output=interrupt_at(stop))
    assert interruption.value.exit_code == 128 + signal.SIGTERM
    assert rows(first)[-1]["step"] == str(stop)
    run_scene(scene, str(second), progress=False, restart=str(first / "state.npz"))
    expected = [row for row in rows(straight) if int(row["step"]) >= stop]
    assert rows(second) == expected
    assert int(expected[-1]["step"]) >= (STEPS if not adaptive else stop + 1)


def test_two_runs_agree_however_fast_the_machine_is(tmp_path, monkeypatch):
    """The lagged factorisation's refresh is decided from counted operations, not from
    the clock: a second run whose clock is made to jitter (as a busy machine's does)
    gives the same rows, GMRES counts included."""
    scene = scene_from_dict(scene_data("fieldsplit"))
    run_scene(scene, str(tmp_path / "one"), progress=False)
    generator = np.random.default_rng(1)
    clock = time.perf_counter
    monkeypatch.setattr(time, "perf_counter", lambda: clock() + generator.uniform(0, 0.05))
    run_scene(scene, str(tmp_path / "two"), progress=False)
    assert rows(tmp_path / "one") == rows(tmp_path / "two")


def test_the_first_row_of_a_restart_is_the_last_of_the_run_it_continues(tmp_path):
    """sigma_S (which needs the area of the restored surface) and the solver's counts too."""
    scene = scene_from_dict(scene_data("fieldsplit"))
    first = tmp_path / "first"
    run_scene(scene_from_dict({**scene_data("fieldsplit"), "time": {"tau": 0.01, "t_end": 0.1}}),
              str(first), progress=False)
    run_scene(scene, str(tmp_path / "second"), progress=False, restart=str(first / "state.npz"))
    assert rows(tmp_path / "second")[0] == rows(first)[-1]


def test_a_uniform_restart_steps_with_its_own_tau_and_lands_on_t_end(tmp_path):
    """A state written with tau = 0.02, continued with tau = 0.01 to t_end = 0.05: the
    continuation takes one step of 0.01 and ends on t_end (it stepped with the state's
    0.02 and ended at t = 0.06 before)."""
    first = tmp_path / "first"
    run_scene(scene_from_dict({**scene_data("fieldsplit"), "time": {"tau": 0.02, "t_end": 0.04}}),
              str(first), progress=False)
    second = tmp_path / "second"
    run_scene(scene_from_dict({**scene_data("fieldsplit"), "time": {"tau": 0.01, "t_end": 0.05}}),
              str(second), progress=False, restart=str(first / "state.npz"))
    last = rows(second)[-1]
    assert float(last["t"]) == pytest.approx(0.05, abs=1e-12)
    assert int(last["step"]) == 3
    assert float(last["tau"]) == pytest.approx(0.01)


@pytest.fixture(scope="module")
def written_state(tmp_path_factory):
    folder = tmp_path_factory.mktemp("state")
    run_scene(scene_from_dict({**scene_data("fieldsplit"), "time": {"tau": 0.01, "t_end": 0.03}}),
              str(folder / "run"), progress=False)
    return folder / "run" / "state.npz"


def test_a_state_of_another_scene_is_refused(written_state, tmp_path):
    """A Killing scene on a sphere of the same size must not take a perturbed-sphere state."""
    killing = scene_from_dict({"surface": {"kind": "sphere", "h": 0.25},
                               "initial": {"velocity": "killing"},
                               "time": {"tau": 0.01, "t_end": 0.1}})
    with pytest.raises(InputError, match=r"another scene: \[surface\] kind"):
        run_scene(killing, str(tmp_path / "x"), progress=False, restart=str(written_state))
    other_model = scene_from_dict({**scene_data("fieldsplit"), "model": {"Re": 10.0}})
    with pytest.raises(InputError, match=r"\[model\] Re is 1.0 in the state and 10.0"):
        run_scene(other_model, str(tmp_path / "y"), progress=False, restart=str(written_state))
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_a_restart_with_nothing_left_to_do_says_so(written_state, tmp_path):
    scene = scene_from_dict({**scene_data("fieldsplit"), "time": {"tau": 0.01, "t_end": 0.03}})
    with pytest.raises(InputError, match="nothing left to do"):
        run_scene(scene, str(tmp_path / "x"), progress=False, restart=str(written_state))


def damaged_states(written_state, folder):
    """(name, path) of states that must be refused: truncated, foreign, edited."""
    data = dict(np.load(written_state))
    truncated = folder / "truncated.npz"
    truncated.write_bytes(written_state.read_bytes()[: written_state.stat().st_size // 2])
    foreign = folder / "foreign.npz"
    np.savez(foreign, a=np.arange(3))
    text = folder / "text.npz"
    text.write_text("not a state\n")
    nonfinite = folder / "nonfinite.npz"
    np.savez(nonfinite, **{**data, "V": np.full_like(data["V"], np.nan)})
    shape = folder / "shape.npz"
    np.savez(shape, **{**data, "v": data["v"][:-1]})
    pickled = folder / "pickled.npz"
    np.savez(pickled, **{**data, "t": np.array([{"t": 1}], dtype=object)})
    return [("truncated", truncated), ("foreign", foreign), ("text", text),
            ("non-finite", nonfinite), ("shape", shape), ("pickled", pickled)]


def test_a_damaged_state_is_refused_with_its_name(written_state, tmp_path):
    scene = scene_from_dict(scene_data("fieldsplit"))
    for name, path in damaged_states(written_state, tmp_path):
        with pytest.raises(InputError, match=f"--restart {path}") as error:
            run_scene(scene, str(tmp_path / name), progress=False, restart=str(path))
        assert not (tmp_path / name).exists(), name
        print(name, error.value)
    assert zipfile.is_zipfile(written_state)


def test_a_damaged_state_is_one_line_from_the_command_line(written_state, tmp_path):
    scene = tmp_path / "scene.toml"
    scene.write_text('[surface]\nkind = "perturbed-sphere"\nh = 0.25\n[time]\ntau = 0.01\n'
                     't_end = 0.4\n')
    truncated = damaged_states(written_state, tmp_path)[0][1]
    result = run_command([FLUIDSURF, "run", str(scene), "--out", str(tmp_path / "out"),
                          "--restart", str(truncated)], timeout=120)
    assert result.returncode == 2
    assert result.stderr.startswith("fluidsurf: error: --restart")
    assert "Traceback" not in result.stderr
