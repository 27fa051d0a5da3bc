"""Every paper-figure demo runs at its --quick size and checks its own result."""

import sys

import pytest

from conftest import ROOT, mpirun_command, run_command

DEMOS = {
    "fig1_perturbed_sphere.py": ([], "fig1_energies.png"),
    "fig2_fig4_sweeps.py": (["--benchmark", "perturbed"], "fig2_sweeps.png"),
    "fig3_killing.py": ([], "fig3_killing.png"),
}


@pytest.mark.parametrize("demo", sorted(DEMOS))
def test_demo_quick(demo, tmp_path):
    arguments, figure = DEMOS[demo]
    result = run_command([sys.executable, str(ROOT / "demos" / demo), "--quick", "--out",
                          str(tmp_path), *arguments], timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert (tmp_path / figure).exists()


def test_paper_preset_demo_runs(tmp_path):
    result = run_command([sys.executable, str(ROOT / "demos" / "fig3_killing.py"), "--quick",
                          "--preset", "paper", "--out", str(tmp_path)], timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "preset paper" in result.stdout


@pytest.mark.mpi
def test_demo_quick_under_mpi(tmp_path):
    result = run_command(mpirun_command(2) + [
        sys.executable, str(ROOT / "demos" / "fig1_perturbed_sphere.py"), "--quick", "--out",
        str(tmp_path)], timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "fig1_energies.png").exists()
