"""Every paper-figure demo runs at its --quick size and checks its own result; the demos
refuse to write over a run, say their runtime in --help, and re-plot with --plot-only;
demos/python_api.py runs the Python route."""

import json
import math
import sys

import pytest

from conftest import ROOT, mpirun_command, run_command

DEMOS = {
    "fig1_perturbed_sphere.py": ([], "fig1_perturbed_sphere.png", "measures.csv"),
    "fig2_fig4_sweeps.py": (["--benchmark", "perturbed"], "fig2_sweeps.png",
                            "Re_0.5/measures.csv"),
    "fig3_killing.py": ([], "fig3_killing.png", "measures.csv"),
}


@pytest.mark.slow
@pytest.mark.parametrize("demo", sorted(DEMOS))
def test_demo_quick(demo, tmp_path):
    """The --quick run and its figure; run again, the demo refuses before any work (the
    run is kept) unless --overwrite; --plot-only remakes the figure from the run."""
    arguments, figure, measures = DEMOS[demo]
    command = [sys.executable, str(ROOT / "demos" / demo), "--quick", "--out", str(tmp_path),
               *arguments]
    result = run_command(command, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert (tmp_path / figure).stat().st_size > 10_000
    written = (tmp_path / measures).read_bytes()

    refused = run_command(command, timeout=120)
    assert refused.returncode == 2, refused.stdout[-2000:] + refused.stderr[-2000:]
    assert "already holds a run (measures.csv)" in refused.stderr and "--overwrite" in \
        refused.stderr
    assert (tmp_path / measures).read_bytes() == written

    (tmp_path / figure).unlink()
    replotted = run_command(command + ["--plot-only"], timeout=120)
    assert replotted.returncode == 0, replotted.stderr[-2000:]
    assert (tmp_path / figure).exists() and (tmp_path / measures).read_bytes() == written


@pytest.mark.parametrize("demo", sorted(DEMOS) + ["convergence.py", "python_api.py"])
def test_demo_help_says_what_it_costs(demo):
    result = run_command([sys.executable, str(ROOT / "demos" / demo), "--help"], timeout=120)
    assert result.returncode == 0, result.stderr
    text = " ".join(result.stdout.split())
    assert "Runtime" in text and "2 cores shared" in text, text[:400]
    assert "--overwrite" in text


def test_plot_only_needs_the_runs(tmp_path):
    result = run_command([sys.executable, str(ROOT / "demos" / "fig3_killing.py"), "--quick",
                          "--out", str(tmp_path / "none"), "--plot-only"], timeout=120)
    assert result.returncode == 2 and "no such run folder" in result.stderr


@pytest.mark.slow
def test_python_api_demo(tmp_path):
    """demos/python_api.py: scene_from_dict, run_scene, load_run (measures and the last
    frame), Simulation stepped by hand, plot_runs; refused when run again."""
    command = [sys.executable, str(ROOT / "demos" / "python_api.py"), "--out", str(tmp_path)]
    result = run_command(command, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert "status done" in result.stdout and "last frame t = 0.100" in result.stdout
    assert "by hand, 20 steps of 0.005 to t = 0.100" in result.stdout
    for name in ("plots/energies.png", "plots/shape.png", "by_hand.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    refused = run_command(command, timeout=120)
    assert refused.returncode == 2 and "already holds a run" in refused.stderr


@pytest.mark.slow
def test_paper_preset_demo_runs(tmp_path):
    result = run_command([sys.executable, str(ROOT / "demos" / "fig3_killing.py"), "--quick",
                          "--preset", "paper", "--out", str(tmp_path)], timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "preset paper" in result.stdout


@pytest.mark.slow
@pytest.mark.mpi
def test_demo_quick_under_mpi(tmp_path):
    result = run_command(mpirun_command(2) + [
        sys.executable, str(ROOT / "demos" / "fig1_perturbed_sphere.py"), "--quick", "--out",
        str(tmp_path)], timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "fig1_perturbed_sphere.png").exists()


@pytest.mark.slow
def test_convergence_at_a_fixed_h_halves_tau_and_reports_its_order(tmp_path):
    """demos/convergence.py --fixed-h: the perturbed sphere at h = 0.2 with tau = 1e-2,
    5e-3, 2.5e-3 to t = 0.2; the errors against the smallest tau fall (measured
    2026-12-18: E_N 0.0676 -> 0.0264, EOC_tau 1.36), and no order in h is claimed."""
    import csv

    result = run_command([sys.executable, str(ROOT / "demos" / "convergence.py"),
                          "--benchmark", "perturbed", "--fixed-h", "0.2", "--levels", "3",
                          "--t-end", "0.2", "--out", str(tmp_path)], timeout=900)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    with open(tmp_path / "convergence_perturbed.csv") as file:
        rows = list(csv.DictReader(file))
    assert [float(row["h"]) for row in rows] == [0.2] * 3
    taus = [float(row["tau"]) for row in rows]
    assert taus == pytest.approx([1e-2, 5e-3, 2.5e-3])
    assert "EOC_h" not in rows[0]
    errors = [float(row["err_E_N"]) for row in rows[:2]]
    assert errors[0] > errors[1] > 0
    assert math.isfinite(float(rows[1]["EOC_tau"]))
    refused = run_command([sys.executable, str(ROOT / "demos" / "convergence.py"),
                           "--fixed-h", "5", "--out", str(tmp_path / "no")], timeout=120)
    assert refused.returncode != 0 and "--fixed-h 5: between 0.01 and 0.5" in refused.stderr
    assert not (tmp_path / "no").exists()


@pytest.mark.slow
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
    vertex_errors = [float(row["e_vertex"]) for row in rows]
    vertex_orders = [float(row["EOC_h_vertex"]) for row in rows[1:]]
    print("e", errors, "EOC_h", orders, "e_vertex", vertex_errors, "EOC_h_vertex",
          vertex_orders)
    assert errors[0] > errors[1] > errors[2]
    # e (div_S v of the 1-ring fits): 2.45e-2, 1.52e-2, 6.2e-3, orders 1.35 and 2.66 on
    # these small meshes, 1.98 from h = 0.2 to 0.1 (2026-12-18, rigid_mode_projection
    # off; 2.24e-2, 1.39e-2, 5.27e-3, 2.08 with the working tree's preset of that day).
    sizes = [float(row["h"]) for row in rows]
    assert math.log(errors[0] / errors[2]) / math.log(sizes[0] / sizes[2]) >= 1.85
    # e_vertex (the lumped projection's, the headline e before): 3.51e-2, 1.81e-2,
    # 9.80e-3, orders 1.86, 1.83.
    assert vertex_errors[0] > vertex_errors[1] > vertex_errors[2]
    assert min(vertex_orders) >= 1.5
    with open(tmp_path / "work_precision_killing.csv") as file:
        points = list(csv.DictReader(file))
    assert {(p["preset"], p["solver"]) for p in points} == {
        (preset, solver) for preset in ("converged", "paper")
        for solver in ("direct", "lagged-lu", "fieldsplit")}
    # The GMRES methods solve to rtol (1e-10, 1e-12): their e is the direct solve's.
    by_level = {}
    for point in points:
        level = by_level.setdefault((point["preset"], point["h"]), {})
        level[point["solver"]] = float(point["error"])
    for errors_of_level in by_level.values():
        for solver in ("lagged-lu", "fieldsplit"):
            assert errors_of_level[solver] == pytest.approx(errors_of_level["direct"], rel=1e-6)
    assert (tmp_path / "work_precision_killing.png").exists()


@pytest.mark.slow
def test_convergence_defaults_to_fieldsplit_and_refuses_earlier_runs(tmp_path):
    command = [sys.executable, str(ROOT / "demos" / "convergence.py"), "--quick",
               "--benchmark", "killing", "--levels", "1", "--out", str(tmp_path)]
    result = run_command(command, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    run = tmp_path / "killing" / "h0.2_converged_fieldsplit"
    provenance = json.loads((run / "provenance.json").read_text())
    assert provenance["solver"]["method"] == "fieldsplit"
    refused = run_command(command, timeout=120)
    assert refused.returncode == 2 and f"--out {run}: already holds a run" in refused.stderr
    again = run_command(command + ["--overwrite"], timeout=300)
    assert again.returncode == 0, again.stderr[-2000:]


@pytest.mark.slow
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
