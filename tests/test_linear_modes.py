"""Small shape modes of the sphere (docs/linear_modes.md): the fit and the mode amplitude of
demos/linear_modes.py, and one coarse run of the l = 2 mode against the closed form."""

import importlib.util
import sys

import numpy as np
import pytest
from mpi4py import MPI

from conftest import ROOT, cached_surface, run_command
from fluidsurf.solver.exact import SphereMode
from fluidsurf.solver.mesh.surface_report import gather_vertex_data


def load_demo():
    spec = importlib.util.spec_from_file_location("linear_modes",
                                                  ROOT / "demos" / "linear_modes.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


demo = load_demo()


@pytest.mark.parametrize("case", [(2, 1.0, 2.0), (2, 0.1, 2.0), (2, 0.1, 0.25), (3, 0.1, 0.25),
                                  (3, 10.0, 0.25)])
def test_the_fit_recovers_the_formula_from_its_own_solution(case):
    """Under- and overdamped, with an offset, from samples ending on a shortened step."""
    mode = SphereMode(*case)
    tau, t_end = demo.time_scales(mode)
    t = np.append(np.arange(0, t_end - 0.5 * tau, tau), t_end)
    fit = demo.fit_mode(t, 3e-4 + mode.solution(t, 0.01))
    assert fit["overdamped"] == mode.overdamped and fit["residual"] < 1e-9
    assert fit["damping"] == pytest.approx(mode.C / mode.M, rel=1e-7)
    assert fit["stiffness"] == pytest.approx(mode.K / mode.M, rel=1e-7)
    assert fit["offset"] == pytest.approx(3e-4, rel=1e-5)
    for key, value in demo.quantities(mode).items():
        assert demo.quantities(mode, fit)[key] == pytest.approx(value, rel=1e-7)


def test_the_mode_amplitude_of_the_initial_surface():
    """On the built harmonic sphere (vertices on r = 1 + A P_3 exactly) the least-squares
    zonal coefficients of |x| are 1 and A, the others zero, to rounding."""
    surface = cached_surface(kind="harmonic-sphere", h=0.1, l=3, amplitude=0.01)
    x, cells, _ = gather_vertex_data(surface, {})
    assert np.sum(demo.solid_angle_weights(x, cells)) == pytest.approx(4 * np.pi, rel=1e-12)
    coefficients = demo.zonal_coefficients(x, cells, np.linalg.norm(x, axis=1))
    assert coefficients[0] == pytest.approx(1.0, abs=1e-12)
    assert coefficients[3] == pytest.approx(0.01, rel=1e-10)
    assert np.max(np.abs(np.delete(coefficients, [0, 3]))) < 1e-12


#: The coarse run: l = 2, Re = 1, Be = 2 at h = 0.1 (1,545 vertices), tau = 5e-3 to
#: t_end = 5 (1,000 steps), amplitude 0.01. Measured (2026-12-18): period 2.513 against
#: 2.453 (+2.43 %), decay rate 0.8612 against 0.800 (+7.65 %); the errors fall with h and
#: tau (docs/linear_modes.md). The same run with Be = 4 (the bending force halved) gave a
#: period of 3.787 (+54 %), with Re = 2 (the viscosity halved) a decay rate of 0.453
#: (-43 %): either fails its assertion below.
COARSE = dict(h=0.1, tau=5e-3, t_end=5.0, amplitude=0.01)
PERIOD_TOLERANCE = 0.05   # measured +2.43 %
RATE_TOLERANCE = 0.12     # measured +7.65 %


@pytest.mark.slow
def test_l2_mode_on_a_coarse_mesh_oscillates_as_the_formula(tmp_path):
    mode = SphereMode(2, 1.0, 2.0)
    scene = demo.mode_scene(2, 1.0, 2.0, COARSE["h"], COARSE["amplitude"], COARSE["tau"],
                            COARSE["t_end"])
    data = demo.run_mode(scene, tmp_path / "run", MPI.COMM_SELF)
    assert data["u"][0] == pytest.approx(COARSE["amplitude"], rel=1e-9)
    fit = demo.fit_mode(data["t"], data["u"])
    assert not fit["overdamped"] and fit["residual"] < 5e-3
    assert fit["period"] == pytest.approx(mode.period, rel=PERIOD_TOLERANCE)
    assert fit["decay_rate"] == pytest.approx(mode.decay_rate, rel=RATE_TOLERANCE)


@pytest.mark.slow
def test_demo_help_and_refusal(tmp_path):
    """--help says what it costs; an output folder holding a run is refused before any
    work unless --overwrite."""
    help_text = run_command([sys.executable, str(ROOT / "demos" / "linear_modes.py"), "--help"],
                            timeout=120)
    assert help_text.returncode == 0, help_text.stderr
    text = " ".join(help_text.stdout.split())
    assert "Runtime" in text and "2 cores shared" in text and "--overwrite" in text
    folder = tmp_path / "l2_Re1_Be2" / "A0.01_tau0.005"
    folder.mkdir(parents=True)
    (folder / "measures.csv").write_text("step,t\n")
    refused = run_command([sys.executable, str(ROOT / "demos" / "linear_modes.py"), "--quick",
                           "--cases", "2:1:2", "--out", str(tmp_path)], timeout=120)
    assert refused.returncode == 2, refused.stdout[-2000:] + refused.stderr[-2000:]
    assert "already holds a run (measures.csv)" in refused.stderr
    assert (folder / "measures.csv").read_text() == "step,t\n"
