"""Surface checks: a run whose surface breaks down ends "failed", never "done".

The broken runs are the measured ones behind the defaults (docs/checks.md, "Where the
defaults come from"): the paper preset's breakdown on the perturbed sphere and a step too
large for the mesh, at h = 0.1.
"""

import csv
import dataclasses
import json
import re
import sys

import numpy as np
import pytest
from mpi4py import MPI

from conftest import FLUIDSURF, ROOT, mpirun_command, run_command
from fluidsurf import geometry
from fluidsurf.solver.errors import InputError, SimulationFailure
from fluidsurf.solver.scene.scene import Checks, scene_from_dict
from fluidsurf.solver.stepping import checks
from fluidsurf.solver.stepping.checks import SurfaceChecker
from fluidsurf.solver.stepping.simulation import Simulation

PERTURBED = str(ROOT / "demos" / "perturbed_sphere.toml")


def run(tmp_path, scene, *overrides, ranks=1):
    out = tmp_path / "run"
    prefix = mpirun_command(ranks) if ranks > 1 else []
    command = prefix + [FLUIDSURF, "run", scene, "--out", str(out), "--overwrite", "--quiet",
                        "--set", "output.plots=false"]
    for override in overrides:
        command += ["--set", override]
    result = run_command(command, timeout=180)
    provenance = json.loads((out / "provenance.json").read_text())
    with open(out / "measures.csv") as file:
        rows = list(csv.DictReader(file))
    return result, provenance, rows, out


def failure_time(message: str) -> float:
    return float(re.match(r"step \d+ \(t = ([0-9.e+-]+)\)", message).group(1))


def assert_failed_and_kept_the_last_good_state(result, provenance, rows, out, key):
    assert result.returncode == 3, result.stdout[-2000:] + result.stderr[-2000:]
    assert provenance["status"] == "failed"
    message = provenance["error"]
    assert f"[checks] {key} = " in message
    # one line on stderr: the failure with the same message
    lines = [line for line in result.stderr.splitlines() if line.startswith("fluidsurf:")]
    assert len(lines) == 1 and message in lines[0] and "run failed" in lines[0]
    t_fail = failure_time(message)
    state = np.load(out / "state.npz")
    assert float(state["t"]) < t_fail
    assert rows and float(rows[-1]["t"]) < t_fail
    # state.npz is the last recorded row's state, not the broken one
    assert int(state["step"]) == int(rows[-1]["step"])
    return message


@pytest.mark.slow
def test_the_paper_presets_breakdown_fails_with_the_last_good_state_kept(tmp_path):
    """Measured: drift 14.2 deg at t = 0.466, 22.6 at t = 0.485 (step 99); unchecked, the
    run goes on to "done" at t = 4 with the area 38 times A0 and q = 6e-4. The curvature
    mismatch warns first (0.7 at t = 0.3675): the surface roughens before the normal
    drifts."""
    result, provenance, rows, out = run(tmp_path, PERTURBED, "surface.h=0.1",
                                        'numerics.preset="paper"', "time.t_end=3")
    message = assert_failed_and_kept_the_last_good_state(result, provenance, rows, out,
                                                         "max_normal_drift_deg")
    assert "normal drift" in message and 0.3 < failure_time(message) < 1.0
    warnings = provenance["check_warnings"]
    assert [w.split("): ")[1].split(" ")[:2] for w in warnings] == [
        ["curvature", "mismatch"], ["normal", "drift"]]


#: The paper's mesh motion, whose triangles a large step collapses.
NORMAL_MOTION = ('numerics.mesh_motion="normal"', 'numerics.normal="evolved"')


@pytest.mark.slow
def test_a_step_too_large_for_the_mesh_fails_on_quality_and_warns_once(tmp_path):
    """tau = 0.05 at h = 0.1 with the vertices moving along the normal only: q 0.117 at
    step 9 (warning), 0.097 at step 10 (failure). (The ALE motion of the default keeps
    this run's triangles: tests/test_ale.py.)"""
    result, provenance, rows, out = run(tmp_path, PERTURBED, "surface.h=0.1", "time.tau=0.05",
                                        "time.t_end=2", "output.every=5", *NORMAL_MOTION)
    message = assert_failed_and_kept_the_last_good_state(result, provenance, rows, out,
                                                         "min_quality")
    assert "minimum triangle quality" in message
    warnings = [line for line in result.stdout.splitlines() if "fluidsurf: warning:" in line]
    assert len(warnings) == 1 and "[checks] min_quality" in warnings[0], result.stdout
    assert provenance["check_warnings"] == [warnings[0].split("fluidsurf: warning: ", 1)[1]]


@pytest.mark.slow
@pytest.mark.mpi
def test_two_ranks_take_the_same_decision(tmp_path):
    overrides = ("surface.h=0.1", "time.tau=0.05", "time.t_end=1", "output.every=5",
                 *NORMAL_MOTION)
    serial = run(tmp_path / "one", PERTURBED, *overrides)
    parallel = run(tmp_path / "two", PERTURBED, *overrides, ranks=2)
    assert serial[1]["status"] == parallel[1]["status"] == "failed"
    assert parallel[1]["error"] == serial[1]["error"]
    assert parallel[0].returncode != 0


@pytest.mark.slow
def test_a_healthy_run_is_done_and_records_the_minimum_quality(tmp_path):
    result, provenance, rows, out = run(tmp_path, PERTURBED, "surface.h=0.15", "time.tau=0.01",
                                        "time.t_end=0.5", "output.every=10")
    assert result.returncode == 0, result.stderr[-2000:]
    assert provenance["status"] == "done" and provenance["check_warnings"] == []
    assert "fluidsurf: warning" not in result.stdout
    qualities = [float(row["min_quality"]) for row in rows]
    assert 0.3 < min(qualities) < 1 and len(set(qualities)) > 1  # the surface moved
    state = np.load(out / "state.npz")
    assert int(state["step"]) == int(rows[-1]["step"])
    expected = geometry.triangle_qualities(state["x"], state["cells"]).min()
    assert qualities[-1] == pytest.approx(expected, rel=1e-12)


# -- the [checks] section ----------------------------------------------------------------

@pytest.mark.parametrize("key, value", [
    ("min_quality", 1.0), ("min_quality", -0.1), ("max_normal_drift_deg", 0.0),
    ("max_normal_drift_deg", 181.0), ("max_area_error", 0.0), ("max_volume_error", -1.0),
    ("max_curvature_mismatch", -1.0),
    ("warn_fraction", 0.0), ("warn_fraction", 1.5)])
def test_out_of_range_thresholds_are_refused(key, value):
    with pytest.raises(InputError, match=re.escape(f"[checks] {key} = {value!r} is out of range")):
        scene_from_dict({"checks": {key: value}})


def test_the_checks_section_refuses_unknown_keys_and_wrong_types():
    with pytest.raises(InputError, match=r"unknown key \[checks\] min_qualty; allowed keys: "
                                         r"enabled, max_area_error"):
        scene_from_dict({"checks": {"min_qualty": 0.1}})
    with pytest.raises(InputError, match=r"\[checks\] enabled = 'yes' has the wrong type"):
        scene_from_dict({"checks": {"enabled": "yes"}})
    scene = scene_from_dict({"checks": {"min_quality": 0, "max_area_error": 1}})
    assert scene.checks == Checks(min_quality=0.0, max_area_error=1.0)
    assert scene.as_dict()["checks"]["max_normal_drift_deg"] == Checks().max_normal_drift_deg


def test_a_bad_threshold_stops_the_command_before_any_mesh(tmp_path):
    result = run_command([FLUIDSURF, "run", PERTURBED, "--out", str(tmp_path / "x"),
                          "--set", "checks.max_normal_drift_deg=200"], timeout=60)
    assert result.returncode == 2 and "[checks] max_normal_drift_deg = 200" in result.stderr
    assert not (tmp_path / "x").exists()


# -- the checker on a small sphere -------------------------------------------------------

@pytest.fixture
def sphere():
    return Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.3}}), MPI.COMM_SELF)


def test_a_turned_over_triangle_is_a_failure(sphere):
    checker = SurfaceChecker(Checks(), sphere)
    values = checker.check()
    assert values["inverted"] == 0 and values["min_quality"] > 0.3
    assert checker.check()["inverted"] == 0  # nothing moved
    normals_before = checks.cell_normals(sphere.geometry.x, sphere.geometry.owned_cells)
    x, cells = sphere.geometry.x.copy(), sphere.geometry.owned_cells
    vertex, a, b = cells[7]
    x[vertex] = x[a] + x[b] - x[vertex]  # across the edge ab: the cell (vertex, a, b) flips
    sphere.geometry.set_coordinates(x)
    flipped = np.einsum("ij,ij->i", checks.cell_normals(x, cells), normals_before) < 0
    assert flipped[7]
    with pytest.raises(SimulationFailure) as failure:
        checker.check()
    message = str(failure.value)
    assert message.startswith(f"step 0 (t = 0): {flipped.sum()} triangle(s) turned over "
                              "since the last step (one at (")
    centroid = np.array([float(c) for c in re.search(r"one at \(([^)]*)\)", message).group(1)
                         .split(",")])
    assert np.linalg.norm(centroid - x[vertex]) < 0.5


def test_a_warning_is_printed_once_per_check(sphere, capsys):
    quality = SurfaceChecker(Checks(), sphere).check()["min_quality"]
    checker = SurfaceChecker(Checks(min_quality=0.9 * quality, max_normal_drift_deg=180,
                                    warn_fraction=0.5), sphere)
    for _ in range(3):
        checker.check()
    printed = [line for line in capsys.readouterr().out.splitlines() if "warning" in line]
    assert len(printed) == 1 and "[checks] min_quality" in printed[0], printed
    assert checker.warnings == [printed[0].split("fluidsurf: warning: ", 1)[1]]
    assert SurfaceChecker(Checks(), sphere).check() and "warning" not in capsys.readouterr().out


@pytest.mark.parametrize("change, words", [
    (dict(min_quality=0.99), "minimum triangle quality"),
    (dict(max_normal_drift_deg=1e-6), "normal drift"),
    (dict(max_curvature_mismatch=1e-3), "curvature mismatch"),
])
def test_each_threshold_names_itself(sphere, change, words):
    checker = SurfaceChecker(dataclasses.replace(Checks(), **change), sphere)
    key = next(iter(change))
    with pytest.raises(SimulationFailure,
                       match=rf"step 0 \(t = 0\): {words} .* \[checks\] {key} = "):
        checker.check()
    assert SurfaceChecker(dataclasses.replace(Checks(), enabled=False, **change),
                          sphere).check() == {}


def test_the_area_is_checked_where_it_is_held_and_the_volume_only_with_a_constraint(sphere):
    # an evolving surface with a pressure holds its area; the volume is free here
    sphere.parameters.A0.value *= 1.2
    sphere.parameters.volume0.value *= 2.0
    with pytest.raises(SimulationFailure, match=r"relative area error \|A - A0\|/A0 0\.167 "
                                                r"above \[checks\] max_area_error = 0\.1"):
        SurfaceChecker(Checks(), sphere).check()
    assert SurfaceChecker(Checks(max_area_error=0.2), sphere).check()["volume_error"] == \
        pytest.approx(0.5)
    held = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.3},
                                       "model": {"volume": "multiplier"}}), MPI.COMM_SELF)
    held.parameters.volume0.value *= 1.25
    with pytest.raises(SimulationFailure, match=r"relative volume error \|Vol - Vol0\|/Vol0 "
                                                r"0\.2 above \[checks\] max_volume_error = 0\.1"):
        SurfaceChecker(Checks(), held).check()


@pytest.mark.parametrize("field", ["p", "x"])
def test_non_finite_values_are_a_failure(sphere, field):
    checker = SurfaceChecker(Checks(), sphere)
    checker.check()
    values = sphere.p.x.array if field == "p" else sphere.mesh.geometry.x
    values[3] = np.nan  # x: a vertex's three coordinates
    count = 1 if field == "p" else 3
    with pytest.raises(SimulationFailure, match=rf"step 0 \(t = 0\): {count} non-finite "
                                                r"value\(s\) in x, V, v, p or the normals"):
        checker.check()


# -- self-intersection at the output steps -----------------------------------------------

def push_through(simulation, input_vertex: int = 5) -> np.ndarray:
    """Move one vertex (its input index) through the centre to beyond the opposite side,
    on every rank that holds it; returns where it went."""
    vertex_geometry = simulation.geometry
    x = vertex_geometry.x.copy()
    here = vertex_geometry.input_indices() == input_vertex
    x[here] *= -1.5
    vertex_geometry.set_coordinates(x)
    return x[here][0] if here.any() else None


def test_a_surface_through_itself_fails_at_an_output_step(sphere):
    checker = SurfaceChecker(Checks(), sphere)
    checker.check_measures(sphere.measures())  # the sphere as built passes
    where = push_through(sphere)
    row = sphere.measures()
    with pytest.raises(SimulationFailure) as failure:
        checker.check_measures(row)
    message = str(failure.value)
    assert re.match(r"step 0 \(t = 0\): the surface intersects itself: \d+ pairs? of "
                    r"triangles intersect \(one at \([^)]*\)\) \(\[checks\] "
                    r"self_intersection = true\)$", message), message
    point = np.array([float(c) for c in re.search(r"one at \(([^)]*)\)", message).group(1)
                      .split(",")])
    # on the far side, where the vertex went through the surface
    assert np.dot(point, where / np.linalg.norm(where)) > 0.7
    # off: no failure
    SurfaceChecker(Checks(self_intersection=False), sphere).check_measures(row)
    SurfaceChecker(Checks(enabled=False), sphere).check_measures(row)


def test_self_intersection_is_a_checks_key():
    assert Checks().self_intersection is True
    assert scene_from_dict({"checks": {"self_intersection": False}}).checks.self_intersection \
        is False
    with pytest.raises(InputError, match=r"\[checks\] self_intersection = 1 has the wrong type"):
        scene_from_dict({"checks": {"self_intersection": 1}})


TWO_RANKS_PUSH = """
import re
from mpi4py import MPI
from fluidsurf.solver.errors import SimulationFailure
from fluidsurf.solver.scene.scene import Checks, scene_from_dict
from fluidsurf.solver.stepping.checks import SurfaceChecker
from fluidsurf.solver.stepping.simulation import Simulation
import test_checks

simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.3}}),
                        MPI.COMM_WORLD)
checker = SurfaceChecker(Checks(), simulation)
checker.check_measures(simulation.measures())
test_checks.push_through(simulation)
try:
    checker.check_measures(simulation.measures())
    print(f"rank {MPI.COMM_WORLD.rank}: passed", flush=True)
except SimulationFailure as error:
    print(f"rank {MPI.COMM_WORLD.rank}: {error}", flush=True)
"""


@pytest.mark.slow
@pytest.mark.mpi
def test_two_ranks_fail_on_the_same_self_intersection(tmp_path):
    result = run_command(mpirun_command(2) + [sys.executable, "-c", TWO_RANKS_PUSH],
                         timeout=180, cwd=str(ROOT / "tests"))
    assert result.returncode == 0, result.stderr[-3000:]
    # (mpirun may join the two ranks' lines)
    said = dict(re.findall(r"rank (\d): (.*?(?:passed|self_intersection = true\)))",
                           result.stdout))
    assert sorted(said) == ["0", "1"], result.stdout
    assert said["0"] == said["1"] and "the surface intersects itself" in said["0"], said


# -- grid-scale roughness ------------------------------------------------------------------

def test_the_position_curvature_of_a_sphere_is_its_mean_curvature():
    """Lap_S X = H nu with H = -2 / R: on gmsh spheres of radius 2 the lumped cotangent
    curvature vector averages to -1 along the normal to within 1 %, and it parts from the
    recovered H nu by a few per cent only (measured 0.075 / 0.047 / 0.040 at h = 0.2 /
    0.1 / 0.05 on the unit sphere: pointwise it is O(1), not O(h), on an irregular mesh)."""
    for h in (0.4, 0.2):
        simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": h,
                                                             "radius": 2.0}}), MPI.COMM_SELF)
        vertex_geometry = simulation.geometry
        along = np.einsum("ij,ij->i", vertex_geometry.position_curvature_vector(),
                          simulation.normals)
        mean = vertex_geometry.integrate(along) / vertex_geometry.integrate(np.ones(len(along)))
        assert mean == pytest.approx(-1.0, rel=1e-2)
        assert checks.curvature_mismatch(simulation) < 0.1


def test_grid_scale_roughness_is_seen_by_the_mismatch_and_not_by_the_recovered_curvature(
        sphere):
    """Every vertex pushed along its normal by +-0.02 h (a random sign): the surface is
    rough at the grid scale. The bending energy of the curvature the scheme recovers from
    its normal field does not rise with the roughness, it falls (measured, h = 0.3:
    int H^2 47.93 -> 47.89 at 0.02 h, 44.68 at 0.2 h): nothing in the scheme resists
    it. The mismatch grows (0.083 -> 0.159 -> 1.36) and fails a run at the default
    threshold once the roughness is a fraction of h."""
    rng = np.random.default_rng(5)
    vertex_geometry = sphere.geometry
    smooth = checks.curvature_mismatch(sphere)
    energy = vertex_geometry.integrate(sphere.mean_curvature.x.array[: vertex_geometry.n_local]**2)
    x0 = vertex_geometry.x.copy()
    signs = rng.choice([-1.0, 1.0], size=len(x0))
    for amplitude, failing in ((0.02, False), (0.2, True)):
        vertex_geometry.set_coordinates(x0 + amplitude * 0.3 * signs[:, None] * sphere.normals)
        vertex_geometry.refresh()
        curvature = vertex_geometry.curvature(sphere.normals)
        rough_energy = vertex_geometry.integrate(curvature.mean**2)
        mismatch = checks.curvature_mismatch(sphere)
        print("amplitude", amplitude, "mismatch", smooth, "->", mismatch, "int H^2", energy,
              "->", rough_energy)
        assert rough_energy < energy
        assert mismatch > 10 * smooth if failing else mismatch > 1.5 * smooth
        checker = SurfaceChecker(Checks(max_normal_drift_deg=180), sphere)
        if failing:
            with pytest.raises(SimulationFailure, match=r"curvature mismatch .* \[checks\] "
                                                        r"max_curvature_mismatch = 1"):
                checker.check()
        else:
            assert checker.check()["curvature_mismatch"] == pytest.approx(mismatch)
