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


def test_quick_convergence_study_has_second_order_in_h(tmp_path):
    """demos/convergence.py --quick: e on the Killing benchmark, h^2/tau fixed, three
    levels; the paper reports nearly second order in h. Also exercises the
    work-precision mode (every solver method, both presets) and its outputs."""
    import csv

    result = run_command([sys.executable, str(ROOT / "demos" / "convergence.py"), "--quick",
                          "--benchmark", "killing", "--work-precision", "--out", str(tmp_path)],
                         timeout=900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    with open(tmp_path / "convergence_killing.csv") as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 3
    errors = [float(row["e"]) for row in rows]
    orders = [float(row["EOC_h"]) for row in rows[1:]]
    print("e", errors, "EOC_h", orders)
    assert errors[0] > errors[1] > errors[2]
    assert min(orders) >= 1.5
    with open(tmp_path / "work_precision_killing.csv") as file:
        points = list(csv.DictReader(file))
    assert {(p["preset"], p["solver"]) for p in points} == {
        (preset, solver) for preset in ("converged", "paper")
        for solver in ("direct", "lagged-lu", "fieldsplit")}
    # The GMRES methods solve to rtol (1e-10, 1e-12): their e is the direct solve's.
    by_level = {}
    for point in points:
        by_level.setdefault((point["preset"], point["h"]), {})[point["solver"]] = float(point["error"])
    for errors_of_level in by_level.values():
        for solver in ("lagged-lu", "fieldsplit"):
            assert errors_of_level[solver] == pytest.approx(errors_of_level["direct"], rel=1e-6)
    assert (tmp_path / "work_precision_killing.png").exists()


def test_perturbed_transient_against_a_finer_reference_level(tmp_path):
    """--reference-level: the transient's errors are measured against a run one level
    finer than the table's, so every level of the table gets an error and an order;
    a reference level that is not finer is refused before any run. With
    --work-precision, E_N's and E_T's errors for every (preset, solver)."""
    import csv

    command = [sys.executable, str(ROOT / "demos" / "convergence.py"), "--quick",
               "--benchmark", "perturbed", "--solver", "fieldsplit", "--out", str(tmp_path)]
    refused = run_command(command + ["--levels", "2", "--reference-level", "2"], timeout=120)
    assert refused.returncode == 2
    assert "--reference-level 2: must be finer than the table's 2 levels" in refused.stderr
    refused = run_command(command + ["--levels", "4"], timeout=120)
    assert refused.returncode == 2
    assert "--levels 4: between 1 and 3 with --quick" in refused.stderr
    assert not (tmp_path / "perturbed").exists()

    result = run_command(command + ["--levels", "2", "--reference-level", "3",
                                    "--work-precision"], timeout=900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    with open(tmp_path / "convergence_perturbed.csv") as file:
        rows = list(csv.DictReader(file))
    assert [float(row["h"]) for row in rows] == [0.2, 0.14, 0.1]
    errors = [float(row["err_E_N"]) for row in rows[:2]]
    print("err_E_N", errors, "EOC_h", rows[1]["EOC_h"])
    assert rows[2]["err_E_N"] == ""  # the reference itself
    assert errors[0] > errors[1] > 0
    assert float(rows[1]["EOC_h"]) > 0
    with open(tmp_path / "work_precision_perturbed.csv") as file:
        points = list(csv.DictReader(file))
    assert len(points) == 2 * 6  # two levels, three solvers, two presets
    for point in points:
        same_run = next(p for p in points if (p["preset"], p["h"], p["solver"])
                        == (point["preset"], point["h"], "direct"))
        for key in ("error", "error_E_T", "error_sigma_S"):  # E_N, E_T, sigma_S
            assert float(point[key]) == pytest.approx(float(same_run[key]), rel=1e-6)
    assert (tmp_path / "work_precision_perturbed.png").exists()
