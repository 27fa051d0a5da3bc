"""The `fluidsurf surface` command: its JSON keys and its human report."""

import json
import math

import pytest

from conftest import FLUIDSURF, run_command
from fluidsurf.solver.mesh.surface_report import ERROR_KEYS, REPORT_KEYS


def test_json_report_has_the_documented_keys():
    result = run_command([FLUIDSURF, "surface", "sphere", "--h", "0.2", "--radius", "2",
                          "--json"], timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    for key in REPORT_KEYS + ERROR_KEYS:
        assert key in report, key
    assert report["genus"] == 0 and report["euler_characteristic"] == 2
    assert report["normal_source"] == "gmsh"
    assert math.isclose(report["area"], 16 * math.pi, rel_tol=0.02)


def test_human_report_names_the_errors(tmp_path):
    out = tmp_path / "surface.xdmf"
    result = run_command([FLUIDSURF, "surface", "perturbed-sphere", "--h", "0.2", "--out",
                          str(out)], timeout=120)
    assert result.returncode == 0, result.stderr
    for words in ("vertices", "H error L2", "K error L2", "normal source", "exact", "genus 0"):
        assert words in result.stdout
    assert out.exists() and out.with_suffix(".h5").exists()


@pytest.mark.slow
def test_harmonic_sphere_degree_and_amplitude_reach_the_surface():
    """--l and --amplitude build the mode; an l outside 2..8 is refused, naming it."""
    result = run_command([FLUIDSURF, "surface", "harmonic-sphere", "--l", "3", "--amplitude",
                          "0.05", "--h", "0.15", "--json"], timeout=120)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["normal_source"] == "exact" and report["genus"] == 0
    refused = run_command([FLUIDSURF, "surface", "harmonic-sphere", "--l", "1"], timeout=120)
    assert refused.returncode == 2 and "l = 1" in refused.stderr, refused.stderr


def test_unknown_output_format_is_rejected_first(tmp_path):
    result = run_command([FLUIDSURF, "surface", "sphere", "--out", str(tmp_path / "x.foo")],
                         timeout=60)
    assert result.returncode == 2 and "unknown format '.foo'" in result.stderr


def test_version():
    import fluidsurf

    result = run_command([FLUIDSURF, "--version"], timeout=60)
    assert result.returncode == 0
    assert result.stdout.strip() == f"fluidsurf {fluidsurf.__version__}"


def _small_run(folder, *overrides):
    from conftest import ROOT

    result = run_command([FLUIDSURF, "run", str(ROOT / "demos" / "killing.toml"), "--out",
                          str(folder), "--quiet", "--set", "surface.h=0.25", "--set",
                          "time.tau=0.02", "--set", "time.t_end=0.06", "--set",
                          "output.plots=false", *overrides], timeout=300)
    assert result.returncode == 0, result.stderr


@pytest.mark.slow
def test_plot_replots_one_run_and_overlays_several(tmp_path):
    """`fluidsurf plot DIR` writes a run's three plots again; `fluidsurf plot A B` one
    figure of both; --columns picks the panels; a folder that is no run is refused."""
    import shutil

    from fluidsurf.solver.output.plots import MEASURE_PNGS

    _small_run(tmp_path / "re1")
    assert not (tmp_path / "re1" / "energies.png").exists()  # output.plots = false
    result = run_command([FLUIDSURF, "plot", str(tmp_path / "re1")], timeout=120)
    assert result.returncode == 0, result.stderr
    for name in MEASURE_PNGS:
        assert (tmp_path / "re1" / name).stat().st_size > 10_000
    result = run_command([FLUIDSURF, "plot", str(tmp_path / "re1"), "--out",
                          str(tmp_path / "again")], timeout=120)
    assert result.returncode == 0 and sorted(p.name for p in (tmp_path / "again").iterdir()) \
        == sorted(MEASURE_PNGS)

    # A second "run": the same measures under a scene with Re = 10.
    shutil.copytree(tmp_path / "re1", tmp_path / "re10")
    scene = (tmp_path / "re10" / "scene.toml").read_text().replace("Re = 1.0", "Re = 10.0")
    (tmp_path / "re10" / "scene.toml").write_text(scene)
    result = run_command([FLUIDSURF, "plot", str(tmp_path / "re1"), str(tmp_path / "re10"),
                          "--out", str(tmp_path / "compare.png"), "--columns", "E_T",
                          "sigma_S"], timeout=120)
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "compare.png").stat().st_size > 10_000
    assert result.stdout.strip() == str(tmp_path / "compare.png")
    result = run_command([FLUIDSURF, "plot", str(tmp_path / "re1"), "--columns", "E_X"],
                         timeout=120)
    assert result.returncode == 2 and "has no column E_X" in result.stderr
    result = run_command([FLUIDSURF, "plot", str(tmp_path / "re1"), str(tmp_path / "again")],
                         timeout=120)
    assert result.returncode == 2
    assert f"{tmp_path / 'again'}: not a run folder: no measures.csv" in result.stderr


@pytest.mark.slow
def test_a_warning_is_one_line_of_fluidsurf_s_own(tmp_path):
    """FFCx captures Python's warnings into logging; the CLI prints them as its own lines."""
    mesh = tmp_path / "sphere.msh"
    made = run_command([FLUIDSURF, "surface", "sphere", "--h", "0.3", "--out", str(mesh)])
    assert made.returncode == 0, made.stderr
    scene = tmp_path / "scene.toml"
    scene.write_text(f'[surface]\nkind = "file"\npath = "{mesh}"\nh = 0.05\n[time]\ntau = 0.01\n'
                     't_end = 0.01\n[output]\nplots = false\n')
    result = run_command([FLUIDSURF, "run", str(scene), "--out", str(tmp_path / "out"), "--quiet"])
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if "is ignored for a file surface" in line]
    assert len(lines) == 1 and lines[0].startswith("fluidsurf: warning: "), result.stderr
