"""The same surface report on 1 and 2 ranks (owned-cell accumulation + scatter)."""

import json

import pytest

from conftest import FLUIDSURF, mpirun_command, run_command

pytestmark = [pytest.mark.mpi, pytest.mark.slow]


@pytest.mark.parametrize("arguments", [
    ["torus", "--h", "0.1"],
    ["perturbed-sphere", "--h", "0.1"],
    ["ellipsoid", "--h", "0.1", "--normals", "mesh-angle"],
    ["sphere", "--h", "0.1", "--normals", "gmsh"],
])
def test_two_ranks_report_what_one_rank_reports(arguments):
    command = [FLUIDSURF, "surface", *arguments, "--json"]
    serial = run_command(command, timeout=180)
    assert serial.returncode == 0, serial.stderr
    parallel = run_command(mpirun_command(2) + command, timeout=180)
    assert parallel.returncode == 0, parallel.stderr
    # Only rank 0 prints: exactly one JSON line.
    lines = [line for line in parallel.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, parallel.stdout
    one, two = json.loads(serial.stdout), json.loads(lines[0])
    assert one["ranks"] == 1 and two["ranks"] == 2
    for key, value in one.items():
        if key == "ranks":
            continue
        if isinstance(value, float):
            assert two[key] == pytest.approx(value, rel=1e-10, abs=1e-12), key
        else:
            assert two[key] == value, key
