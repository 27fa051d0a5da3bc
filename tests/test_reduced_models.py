"""Every scene in demos/ loads and runs; a run's provenance names its fields and terms.

A reduced model builds only its unknowns: no H* without bending, no V on a fixed
surface, only V (and H*) without flow. The counts of unknowns per vertex check that
nothing else is allocated.
"""

import json
import math

import pytest
from mpi4py import MPI

from conftest import ROOT, write_fused_spheres
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.run import run_scene

FULL = ["viscous", "normal penalty", "inertia", "inextensibility", "bending", "area correction"]
#: The converged preset's last term wherever V is solved for.
PROJECTION = ["rigid-mode projection"]

#: demo scene -> (active fields, active terms) under the converged preset.
DEMO_SCENES = {
    "perturbed_sphere.toml": (["V", "v", "p", "H"], FULL + PROJECTION),
    "killing.toml": (["V", "v", "p", "H"], FULL + PROJECTION),
    "linear_modes.toml": (["V", "v", "p", "H"], FULL + PROJECTION),
    "fixed_sphere_stokes.toml": (["v", "p"], ["viscous", "normal penalty", "incompressibility"]),
    "no_flow.toml": (["V", "H"], ["bending", "area penalty"] + PROJECTION),
    "no_bending.toml": (["V", "v", "p"], ["viscous", "normal penalty", "inertia",
                                          "inextensibility", "area correction"] + PROJECTION),
    "spontaneous_curvature.toml": (["V", "v", "p", "H"], FULL[:5] + ["spontaneous curvature",
                                                                     "area correction"]
                                   + PROJECTION),
    "torus_fixed.toml": (["v", "p"], ["viscous", "normal penalty", "inertia", "incompressibility"]),
    "torus_evolving.toml": (["V", "v", "p", "H"], FULL + ["ALE"] + PROJECTION
                            + ["roughness control"]),
    "volume_constraint.toml": (["V", "v", "p", "H"], FULL + ["volume multiplier"] + PROJECTION
                               + ["roughness control"]),
    "large_deformation.toml": (["V", "v", "p", "H"], FULL + ["ALE"] + PROJECTION),
    "oblate_vesicle.toml": (["V", "v", "p", "H"], FULL + ["volume multiplier", "ALE"] + PROJECTION
                            + ["roughness control"]),
    "fused_spheres.toml": (["V", "v", "p", "H"], FULL + ["ALE"] + PROJECTION),
}


def demo_overrides(name: str, tmp_path) -> list[str]:
    """Two steps at h = 0.2 (at the largest h gmsh allows for a thin ellipsoid); a scene
    that reads a surface file gets one written at that h into tmp_path (tests never write
    into the source tree)."""
    scene = load_scene(str(ROOT / "demos" / name))
    h = 0.2
    if scene.surface.kind == "ellipsoid":
        h = min(h, min(scene.surface.a, scene.surface.b, scene.surface.c) / 2)
    overrides = [f"surface.h={h}", f"time.t_end={2 * scene.time.tau}", "output.every=1",
                 "output.plots=false"]
    if scene.surface.kind == "file":
        mesh = tmp_path / "surface.msh"
        write_fused_spheres(mesh, h=h)
        overrides.append(f'surface.path="{mesh}"')
    return overrides


UNKNOWNS_PER_VERTEX = {"V": 1, "v": 3, "p": 1, "H": 1}


def test_every_demo_scene_is_listed():
    assert sorted(DEMO_SCENES) == sorted(p.name for p in (ROOT / "demos").glob("*.toml"))


@pytest.mark.parametrize("name", sorted(DEMO_SCENES))
def test_demo_scene_runs_and_records_its_fields_and_terms(name, tmp_path):
    fields, terms = DEMO_SCENES[name]
    scene = load_scene(str(ROOT / "demos" / name), overrides=demo_overrides(name, tmp_path))
    rows = run_scene(scene, str(tmp_path / "run"), MPI.COMM_SELF, progress=False)
    assert len(rows) == 3 and rows[-1]["step"] == 2
    assert all(math.isfinite(rows[-1][key]) for key in ("E_N", "E_T", "area", "sigma_S"))
    provenance = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert provenance["status"] == "done"
    assert provenance["active_fields"] == fields
    assert provenance["active_terms"] == terms
    vertices = provenance["mesh"]["vertices"]
    assert provenance["unknowns"] == vertices * sum(UNKNOWNS_PER_VERTEX[f] for f in fields)
    if scene.surface.kind == "torus":
        assert provenance["mesh"]["euler_characteristic"] == 0  # genus 1
    if "V" not in fields:
        assert rows[-1]["E_N"] == 0.0 and rows[-1]["area"] == rows[0]["area"]
    if "v" not in fields:
        assert rows[-1]["E_T"] == 0.0
    if "bending" not in terms:
        assert rows[-1]["E_helfrich"] == 0.0
    # The resolved numerics leave out the bending discretisation where there is none.
    assert ("bending" in provenance["numerics"]) == ("bending" in terms)


@pytest.mark.parametrize("name", sorted(DEMO_SCENES))
def test_demo_scene_runs_under_the_paper_preset(name, tmp_path):
    """Every reduction works under both presets: under "paper" (explicit bending, no H*)
    the same scene builds its fields minus H* and runs."""
    fields = [f for f in DEMO_SCENES[name][0] if f != "H"]
    scene = load_scene(str(ROOT / "demos" / name),
                       overrides=demo_overrides(name, tmp_path) + ['numerics.preset="paper"'])
    rows = run_scene(scene, str(tmp_path / "run"), MPI.COMM_SELF, progress=False)
    assert all(math.isfinite(rows[-1][key]) for key in ("E_N", "E_T", "area", "sigma_S"))
    provenance = json.loads((tmp_path / "run" / "provenance.json").read_text())
    assert provenance["status"] == "done" and provenance["numerics"]["preset"] == "paper"
    assert provenance["active_fields"] == fields
    assert provenance["unknowns"] == provenance["mesh"]["vertices"] * sum(
        UNKNOWNS_PER_VERTEX[f] for f in fields)
