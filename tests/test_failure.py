"""Runs that fail safely, through the command line: signals (also under mpirun), output
folders, the last step on t_end, absurd values refused before any work, one message per
error under MPI."""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from conftest import FLUIDSURF, mpirun_command, run_command

LONG_SCENE = ('[surface]\nkind = "perturbed-sphere"\nh = 0.25\n[time]\ntau = 0.001\nt_end = 20\n'
              '[output]\nevery = 25\n[checks]\nenabled = false\n')


def measures(folder) -> list[dict]:
    with open(folder / "measures.csv") as file:
        return list(csv.DictReader(file))


def frame_times(folder) -> list[float]:
    text = (folder / "surface.pvd").read_text()
    return [float(t) for t in re.findall(r'timestep="([^"]+)"', text)]


def interrupted_run(tmp_path, number: int, ranks: int = 1):
    """Start a long run, wait for a few rows, send it `number`; (result, folder)."""
    scene = tmp_path / "long.toml"
    scene.write_text(LONG_SCENE)
    out = tmp_path / "out"
    command = [FLUIDSURF, "run", str(scene), "--out", str(out), "--quiet"]
    if ranks > 1:
        # mpirun passes SIGTERM on and kills its ranks 1 s later (Open MPI's
        # odls_base_sigkill_timeout): time for the step, the folder and the message,
        # but on a busy machine not for the plots.
        command = mpirun_command(ranks) + ["--mca", "odls_base_sigkill_timeout", "30"] + command
    environment = dict(os.environ, OMPI_MCA_rmaps_base_oversubscribe="1")
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env=environment)
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if (out / "measures.csv").exists() and len(measures(out)) >= 3:
                break
            time.sleep(0.2)
        assert process.poll() is None, process.communicate()
        process.send_signal(number)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
    return subprocess.CompletedProcess(command, process.returncode, stdout, stderr), out


def assert_consistent_interruption(result, out, number):
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("fluidsurf: run interrupted: stopped by "
                               f"{signal.Signals(number).name} at step")
    assert "Traceback" not in result.stderr
    provenance = json.loads((out / "provenance.json").read_text())
    rows = measures(out)
    state = np.load(out / "state.npz")
    assert provenance["status"] == "interrupted"
    assert provenance["steps"] == int(rows[-1]["step"]) == int(state["step"]) > 0
    assert provenance["t"] == float(rows[-1]["t"]) == float(state["t"]) == frame_times(out)[-1]
    assert (out / "energies.png").exists()


@pytest.mark.slow
@pytest.mark.parametrize("number", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_ends_the_run_at_a_step_with_consistent_output(tmp_path, number):
    result, out = interrupted_run(tmp_path, number)
    assert result.returncode == 128 + number
    assert_consistent_interruption(result, out, number)


@pytest.mark.slow
def test_sigterm_to_mpirun_ends_both_ranks_at_the_same_step(tmp_path):
    """mpirun passes SIGTERM on to the ranks: they agree on the step to stop at (the
    exit code is mpirun's own, non-zero)."""
    result, out = interrupted_run(tmp_path, signal.SIGTERM, ranks=2)
    assert result.returncode != 0
    assert_consistent_interruption(result, out, signal.SIGTERM)


def write_scene(tmp_path, time_section: str, name: str = "scene.toml") -> str:
    scene = tmp_path / name
    scene.write_text('[surface]\nkind = "perturbed-sphere"\nh = 0.25\n[time]\n' + time_section
                     + '\n[output]\nevery = 5\nplots = false\n')
    return str(scene)


@pytest.mark.slow
def test_the_last_step_lands_on_t_end(tmp_path):
    scene = write_scene(tmp_path, "tau = 4.9e-3\nt_end = 0.1")
    result = run_command([FLUIDSURF, "run", scene, "--out", str(tmp_path / "a"), "--quiet"])
    assert result.returncode == 0, result.stderr
    rows = measures(tmp_path / "a")
    assert rows[-1]["step"] == "21" and float(rows[-1]["t"]) == pytest.approx(0.1, abs=1e-15)
    assert frame_times(tmp_path / "a")[-1] == float(rows[-1]["t"])
    big = run_command([FLUIDSURF, "run", scene, "--out", str(tmp_path / "b"),
                       "--set", "time.tau=1", "--set", "time.t_end=0.02"])
    assert big.returncode == 0, big.stderr
    assert [row["t"] for row in measures(tmp_path / "b")] == ["0.0", "0.02"]
    assert big.stdout.count("is larger than t_end") == 1


@pytest.mark.slow
def test_an_unwritable_output_folder_is_refused_before_any_work(tmp_path):
    scene = write_scene(tmp_path, "tau = 0.01\nt_end = 0.02")
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for out in ("/proc/fluidsurf-test/run", str(blocker / "run"), str(blocker)):
        result = run_command([FLUIDSURF, "run", scene, "--out", out], timeout=60)
        assert result.returncode == 2, (out, result.stderr)
        assert result.stderr.startswith(f"fluidsurf: error: --out {out}: "), result.stderr
        assert "unknowns" not in result.stdout  # nothing built
    assert not os.path.exists("/proc/fluidsurf-test")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes through permissions")
def test_a_read_only_output_folder_is_refused(tmp_path):
    scene = write_scene(tmp_path, "tau = 0.01\nt_end = 0.02")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    result = run_command([FLUIDSURF, "run", scene, "--out", str(locked / "run")], timeout=60)
    assert result.returncode == 2 and "cannot be written to" in result.stderr


def test_the_folder_check_leaves_nothing_behind(tmp_path):
    scene = write_scene(tmp_path, "tau = 1e-300\nt_end = 1")
    out = tmp_path / "deep" / "er" / "run"
    result = run_command([FLUIDSURF, "run", scene, "--out", str(out)], timeout=60)
    assert result.returncode == 2 and "max_steps" in result.stderr
    assert not (tmp_path / "deep").exists()


@pytest.mark.slow
def test_overwrite_removes_the_earlier_runs_files_only(tmp_path):
    scene = write_scene(tmp_path, "tau = 0.01\nt_end = 0.2")
    out = tmp_path / "out"
    assert run_command([FLUIDSURF, "run", scene, "--out", str(out), "--quiet"]).returncode == 0
    (out / "notes.txt").write_text("mine\n")
    shorter = run_command([FLUIDSURF, "run", scene, "--out", str(out), "--quiet", "--overwrite",
                           "--set", "time.t_end=0.05"])
    assert shorter.returncode == 0, shorter.stderr
    listed = set(re.findall(r'file="([^"]+)"', (out / "surface.pvd").read_text()))
    pieces = {name for name in os.listdir(out) if name.endswith(".pvtu")}
    assert pieces == listed and len(listed) == 2
    assert len([name for name in os.listdir(out) if name.endswith(".vtu")]) == 2  # one rank
    assert (out / "notes.txt").read_text() == "mine\n"


@pytest.mark.slow
def test_an_error_is_printed_once_under_mpirun(tmp_path):
    scene = write_scene(tmp_path, "tau = 0.01\nt_end = 0.02")
    result = run_command(mpirun_command(2) + [FLUIDSURF, "run", scene, "--out",
                                              str(tmp_path / "out"), "--set", "model.Re=-1"])
    assert result.returncode != 0
    assert result.stderr.count("fluidsurf: error:") == 1, result.stderr
    surface = run_command(mpirun_command(2) + [FLUIDSURF, "surface", "torus", "--R", "0.2"])
    assert surface.stderr.count("fluidsurf: error:") == 1, surface.stderr
