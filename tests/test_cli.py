"""The `fluidsurf surface` command: its JSON keys and its human report."""

import json
import math

from conftest import FLUIDSURF, run_command
from fluidsurf.solver.surface_report import ERROR_KEYS, REPORT_KEYS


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


def test_unknown_output_format_is_rejected_first(tmp_path):
    result = run_command([FLUIDSURF, "surface", "sphere", "--out", str(tmp_path / "x.foo")],
                         timeout=60)
    assert result.returncode == 2 and "unknown format '.foo'" in result.stderr
