"""Adaptive time stepping: the step-size controller's estimate, and adaptive runs."""

import math

import numpy as np
import pytest
from mpi4py import MPI

from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.run import run_scene
from fluidsurf.solver.stepping.time_step import SAFETY, StepSizeController


@pytest.mark.parametrize("tolerance", [1e-2, 1e-3])
def test_controller_settles_where_the_backward_euler_error_meets_the_tolerance(tolerance):
    """Fed u(t) = exp(-t) (one component), the estimate is tau^2/2 |u''| and the floor is
    inactive early on, so the controller must settle near
    tau = SAFETY * sqrt(2 tolerance |u| / |u''|) = SAFETY * sqrt(2 tolerance)."""
    controller = StepSizeController(tolerance, tau_min=1e-8, tau_max=1.0)
    controller.start([np.array([1.0])])
    t, tau, taus = 0.0, 1e-3, []
    while t < 0.5:
        t += tau
        tau = controller.next_step([np.array([math.exp(-t)])], tau, lambda u: float(abs(u[0])))
        taus.append(tau)
    expected = SAFETY * math.sqrt(2 * tolerance)
    print("tau settles at", taus[-1], "expected", expected, "error ratio", controller.last_error)
    assert taus[-1] == pytest.approx(expected, rel=0.15)


def adaptive_killing(tolerance=None, t_end=1.0):
    time = {"tau": 0.01, "t_end": t_end}
    if tolerance:
        time.update(adaptive=True, tolerance=tolerance)
    scene = scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                             "initial": {"velocity": "killing"}, "time": time,
                             "output": {"every": 1, "plots": False, "checkpoint": False,
                                        "pvd_every": 1000000}})
    return scene


@pytest.mark.slow
def test_adaptive_run_follows_its_tolerance_and_ends_at_t_end(tmp_path):
    steps = {}
    for tolerance in (3e-2, 3e-3):
        rows = run_scene(adaptive_killing(tolerance), str(tmp_path / f"tol{tolerance}"),
                         MPI.COMM_SELF, progress=False)
        taus = np.array([row["tau"] for row in rows])
        steps[tolerance] = rows[-1]["step"]
        assert rows[-1]["t"] == pytest.approx(1.0, abs=1e-12)
        assert taus.min() >= 1e-6 and taus.max() <= 0.1
        assert np.ptp(taus) > 0  # it adapts
    print("steps to t = 1 by tolerance", steps)
    assert steps[3e-3] > 1.5 * steps[3e-2]


def test_adaptive_stepping_needs_tau_inside_its_bounds():
    from fluidsurf.solver.errors import InputError

    with pytest.raises(InputError, match=r"tau = 0\.5.*tau_min, tau_max"):
        scene_from_dict({"time": {"adaptive": True, "tau": 0.5, "tau_max": 0.1}})
