"""Hard cases at a coarse h: O(1) deformations run to their end with the ALE mesh motion
(numerics.mesh_motion = "ale", normals refitted to the mesh), where the normal-only
motion breaks down and the surface checks stop it; and the ALE runs agree with the
normal-only runs where both work, converging to each other in h.

The demo scenes (demos/torus_evolving.toml, large_deformation.toml, oblate_vesicle.toml,
fused_spheres.toml) are these cases at the paper's resolution; docs/hard_cases.md.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from conftest import FLUIDSURF, ROOT, run_command, write_fused_spheres
from test_solver import simulate

ALE = {"mesh_motion": "ale", "normal": "mesh-fit"}
NORMAL = {"mesh_motion": "normal", "normal": "evolved"}


def fluidsurf_run(tmp_path, scene: str, *overrides, name="run"):
    out = tmp_path / name
    result = run_command([FLUIDSURF, "run", str(ROOT / "demos" / scene), "--out", str(out),
                          "--quiet", *[item for o in overrides for item in ("--set", o)]],
                         timeout=600)
    provenance = json.loads((out / "provenance.json").read_text())
    with open(out / "measures.csv") as file:
        rows = list(csv.DictReader(file))
    columns = {key: np.array([float(row[key]) for row in rows]) for key in rows[0]}
    return result, provenance, columns


# -- where both motions work, they agree ---------------------------------------------------


@pytest.mark.slow
def test_ale_and_normal_motion_agree_as_h_falls():
    """The paper's perturbed sphere through its first E_N peak (t <= 0.3, tau = 0.447 h^2):
    the largest differences of E_N and E_T between the two motions, relative to the
    peak, measured 2026-12-18: 9.3 % and 3.7 % at h = 0.2, 7.6 % and 6.2 % at 0.14,
    5.4 % and 4.2 % at 0.1, 2.7 % and 1.4 % at 0.07 (falling from h = 0.14 on)."""
    differences = []
    for h in (0.14, 0.1):
        runs = [simulate({"surface": {"kind": "perturbed-sphere", "h": h, "r0": 0.4},
                          "numerics": numerics, "time": {"tau": 0.447 * h * h}},
                         t_end=0.3, every=1) for numerics in (NORMAL, ALE)]
        differences.append([np.max(np.abs(runs[1][key] - runs[0][key])) / np.max(runs[0][key])
                            for key in ("E_N", "E_T")])
    print("relative differences (E_N, E_T) at h = 0.14, 0.1:", differences)
    coarse, fine = np.array(differences)
    assert np.all(fine < 0.8 * coarse)


@pytest.mark.slow
def test_ale_conserves_the_area_the_volume_and_the_angular_momentum():
    """The Killing benchmark (t <= 1, h = 0.14) and a flat spheroid with the volume
    multiplier (t <= 1): the area, the volume and |L| against the normal-only motion."""
    killing = [simulate({"surface": {"kind": "sphere", "h": 0.14},
                         "initial": {"velocity": "killing"}, "numerics": numerics,
                         "time": {"tau": 4.9e-3}}, t_end=1.0, every=4)
               for numerics in (NORMAL, ALE)]
    momentum = [np.sqrt(run["L_x"] ** 2 + run["L_y"] ** 2 + run["L_z"] ** 2) for run in killing]
    losses = [abs(m[-1] / m[0] - 1) for m in momentum]
    area_errors = [np.max(np.abs(run["area"] / run["area"][0] - 1)) for run in killing]
    oblate = [simulate({"surface": {"kind": "ellipsoid", "h": 0.14, "a": 1.0, "b": 1.0,
                                    "c": 0.5},
                        "model": {"volume": "multiplier"}, "numerics": numerics,
                        "time": {"tau": 4.9e-3}}, t_end=1.0, every=4)
              for numerics in (NORMAL, ALE)]
    volume_errors = [np.max(np.abs(run["volume"] / run["volume"][0] - 1)) for run in oblate]
    print("|L| losses", losses, "area errors", area_errors, "volume errors", volume_errors)
    # Measured 2026-12-18: |L| lost 1.49 % (normal) and 1.47 % (ALE), areas within
    # 6.3e-7 and 6.4e-7, volumes within 4.2e-6 and 3.1e-6. No worse than the normal
    # motion, to the 2 % by which the area errors differ.
    assert losses[1] <= 1.02 * losses[0]
    assert area_errors[1] <= 1.05 * area_errors[0]
    assert volume_errors[1] <= 1.02 * volume_errors[0]


# -- hard cases: ALE runs them, the normal motion breaks down -----------------------------------


@pytest.mark.slow
def test_the_evolving_torus_runs_with_ale_and_fails_without(tmp_path):
    """h = 0.1, t <= 1.6: past t ~ 1.3 the normal-only motion turns the normal over at the
    inner equator and the checks stop it; with ALE the run is done with its drift below
    10 degrees and its minimum quality at 0.28 (measured; at the demo's h = 0.0468 it
    stays above 0.32 to t = 10, docs/hard_cases.md)."""
    common = ("surface.h=0.1", "time.t_end=1.6", "output.every=20")
    ale, provenance, rows = fluidsurf_run(tmp_path, "torus_evolving.toml", *common, name="ale")
    assert ale.returncode == 0 and provenance["status"] == "done", ale.stderr[-2000:]
    print("ALE: min quality", rows["min_quality"].min(), "max drift",
          rows["normal_drift_deg"].max())
    assert rows["min_quality"].min() > 0.25
    assert rows["normal_drift_deg"].max() < 10.0
    # The tube thickens towards the Clifford torus: R/r from 2.5 to below 1.6.
    tube = rows["extent_z"] / 2
    major = rows["extent_x"] / 2 - tube
    assert major[-1] / tube[-1] < 1.6
    normal, provenance, _ = fluidsurf_run(tmp_path, "torus_evolving.toml", *common,
                                          'numerics.mesh_motion="normal"',
                                          'numerics.normal="evolved"', name="normal")
    assert normal.returncode != 0 and provenance["status"] == "failed"
    assert "normal drift" in provenance["error"] or "quality" in provenance["error"]


@pytest.mark.slow
def test_the_settled_torus_stays_smooth_with_the_roughness_control(tmp_path):
    """h = 0.1 to t = 4 (the scene sets [numerics] roughness_control): the curvature
    mismatch stays at 0.21 once the triangles have distorted (t ~ 1.2), and the bending
    energy holds after the transient (19.323 at t = 1.2, 19.325 at t = 3.7, 19.303 at
    t = 10). Without the
    control the surface wrinkles at the grid scale: the mismatch is 0.43 at t = 3 and
    1 at t = 5.8, where the check stops the run, and the energy falls below its bound
    (docs/mesh_motion.md, "Grid-scale wrinkling")."""
    result, provenance, rows = fluidsurf_run(tmp_path, "torus_evolving.toml", "surface.h=0.1",
                                             "time.t_end=4", "output.every=20")
    assert result.returncode == 0 and provenance["status"] == "done", result.stderr[-2000:]
    settled = rows["t"] >= 1.5
    print("curvature mismatch", rows["curvature_mismatch"].max(), "E_helfrich",
          rows["E_helfrich"][settled][[0, -1]])
    assert rows["curvature_mismatch"].max() < 0.3
    assert abs(rows["E_helfrich"][-1] - rows["E_helfrich"][settled][0]) < 0.01
    assert rows["E_helfrich"][-1] > 2 * np.pi**2 * (1 - 0.05)


@pytest.mark.slow
def test_a_large_deformation_runs_with_ale(tmp_path):
    """The perturbed sphere with r0 = 0.6 at h = 0.1 through its first peak (t <= 0.5)."""
    result, provenance, rows = fluidsurf_run(
        tmp_path, "large_deformation.toml", "surface.h=0.1", "time.t_end=0.5",
        "output.every=10")
    assert result.returncode == 0 and provenance["status"] == "done", result.stderr[-2000:]
    print("min quality", rows["min_quality"].min(), "max drift", rows["normal_drift_deg"].max())
    assert rows["min_quality"].min() > 0.3
    assert rows["normal_drift_deg"].max() < 10.0
    assert rows["E_helfrich"][-1] < 0.8 * rows["E_helfrich"][0]


@pytest.mark.slow
def test_a_non_convex_gmsh_file_runs_with_ale(tmp_path):
    """Two fused spheres written by demos/make_fused_spheres.py at h = 0.15, read back from
    the .msh file, relax with their area held."""
    mesh = tmp_path / "fused_spheres.msh"
    write_fused_spheres(mesh, h=0.15)
    result, provenance, rows = fluidsurf_run(
        tmp_path, "fused_spheres.toml", f'surface.path="{mesh}"', "time.t_end=0.5",
        "output.every=10")
    assert result.returncode == 0 and provenance["status"] == "done", result.stderr[-2000:]
    assert rows["min_quality"].min() > 0.3
    # (3.7e-5 at the first step, where the slide first balances the gmsh triangles.)
    assert np.max(np.abs(rows["area"] / rows["area"][0] - 1)) < 1e-4
    assert rows["E_helfrich"][-1] < rows["E_helfrich"][0]


def test_the_demo_scenes_of_the_hard_cases_are_valid():
    """Every hard-case scene loads and resolves to the ALE motion with fitted normals."""
    from fluidsurf.solver.scene.scene import load_scene

    for name in ("torus_evolving.toml", "large_deformation.toml", "oblate_vesicle.toml",
                 "fused_spheres.toml"):
        numerics = load_scene(str(ROOT / "demos" / name)).resolved_numerics()
        assert numerics.mesh_motion == "ale" and numerics.normal == "mesh-fit", name
        assert numerics.preset == "converged"
