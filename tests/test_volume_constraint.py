"""The enclosed-volume constraint ([model] volume = "multiplier" | "penalty").

The multiplier is a bordered system solved with one factorisation (solver/stepping/simulation.py):
its constraint sum_i c_i V_i = (Vol0 - Vol)/tau must hold to solver tolerance every step,
and the volume then deviates only by the O(tau^2) curvature of one explicit move.
"""

import numpy as np
import pytest
from mpi4py import MPI

from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.simulation import Simulation

ELLIPSOID = {"kind": "ellipsoid", "h": 0.2, "a": 1.0, "b": 0.8, "c": 0.6}


def relax(volume: str, tau: float = 0.02, t_end: float = 3.0, **model):
    """An ellipsoid relaxing under Helfrich flow, area kept by the pressure."""
    scene = scene_from_dict({"surface": ELLIPSOID, "model": {"volume": volume, **model},
                             "time": {"tau": tau}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    volume0 = simulation.parameters.volume0.value
    deviations, residuals, helfrich = [], [], []
    for _ in range(int(round(t_end / tau))):
        simulation.step()
        if volume == "multiplier":
            n = simulation.geometry.n_owned
            c = simulation.volume_vector.getArray()[:n]  # the V block comes first
            r = (volume0 - simulation.parameters.volume.value) / tau
            residuals.append(abs(c @ simulation.V.x.array[:n] - r) / np.abs(c).sum())
        measures = simulation.measures()
        deviations.append(abs(measures["volume"] / volume0 - 1))
        helfrich.append(measures["E_helfrich"])
    return np.array(deviations), np.array(residuals), np.array(helfrich), simulation


def test_volume_multiplier_keeps_the_volume_and_the_constraint_holds_exactly():
    free, _, helfrich_free, _ = relax("free")
    kept, residuals, helfrich, simulation = relax("multiplier")
    print("max |dVol/Vol0|: free", free.max(), "multiplier", kept.max(),
          "constraint residual", residuals.max(), "lambda", simulation.volume_multiplier)
    assert residuals.max() < 1e-12
    assert kept.max() < 2e-5
    assert kept.max() < 1e-2 * free.max()
    # The multiplier does work: the shapes relax differently, and the energy still falls.
    assert helfrich[-1] < helfrich[0]
    assert abs(helfrich[-1] - helfrich_free[-1]) > 1e-3 * helfrich[0]


def test_volume_error_is_the_second_order_error_of_one_explicit_move():
    """Halving tau divides the largest volume deviation up to t = 0.4 by about four (not
    two: the correction stops it from accumulating over the steps). Measured ratios
    3.2 and 3.8. (Later, at tau = 0.0025 on this h = 0.2 mesh, grid-scale roughness
    grows and with it the deviation: see docs/results.md on tau at fixed h.)"""
    coarse = relax("multiplier", tau=0.02, t_end=0.4)[0]
    fine = relax("multiplier", tau=0.01, t_end=0.4)[0]
    finer = relax("multiplier", tau=0.005, t_end=0.4)[0]
    ratios = coarse.max() / fine.max(), fine.max() / finer.max()
    print("max volume deviation", coarse.max(), fine.max(), finer.max(), "ratios", ratios)
    assert min(ratios) > 2.8


@pytest.mark.slow
def test_volume_penalty_keeps_the_volume_to_its_strength():
    free = relax("free")[0].max()
    weak = relax("penalty", omega_v=1e2)[0].max()
    strong = relax("penalty", omega_v=1e4)[0].max()
    print("max volume deviation: free", free, "omega_v 1e2", weak, "1e4", strong)
    assert strong < weak < free


def test_a_fixed_surface_with_a_volume_constraint_is_refused():
    from fluidsurf.solver.errors import InputError

    with pytest.raises(InputError, match="fixed.*volume"):
        scene_from_dict({"model": {"surface": "fixed", "volume": "multiplier"}})


def principal_extents(x: np.ndarray) -> np.ndarray:
    """The extents of a vertex cloud along its principal axes, ascending: the shape's
    size in its own frame, whatever its position and orientation."""
    centred = x - x.mean(axis=0)
    _, axes = np.linalg.eigh(centred.T @ centred)
    return np.sort(np.ptp(centred @ axes, axis=0))


@pytest.mark.slow
def test_ellipsoid_with_area_and_volume_kept_relaxes_to_a_stationary_prolate():
    """Both constraints on the ellipsoid (1, 0.8, 0.6), reduced volume 0.948: the Helfrich
    flow stops at a prolate, where the bending force is balanced by the two multipliers
    (the pressure's constant mode for the area, lambda for the volume), so V -> 0 and
    lambda settles. At h = 0.1, tau = 0.01, Be = 0.5 (measured 2026-12-18): by t = 4,
    E_N 2.2e-6 (from a peak of about 0.1), principal extents 1.306 / 1.330 / 2.063
    (ratio 1.58; a prolate spheroid of this reduced volume has 1.6), lambda -43.76,
    E_helfrich 54.31, above the least bending energy of any closed surface, 8 pi / Be =
    50.27. (At h = 0.2 the mesh is too coarse for this shape: the flow ends near a
    sphere with E_helfrich 47, below that bound. At h = 0.1 the prolate lasts to
    t ~ 5; later the surface wrinkles at the grid scale, docs/mesh_motion.md.)"""
    scene = scene_from_dict({"surface": {**ELLIPSOID, "h": 0.1},
                             "model": {"volume": "multiplier", "Be": 0.5},
                             "time": {"tau": 0.01}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    volume0, area0 = simulation.parameters.volume0.value, simulation.parameters.A0.value
    rows = []
    for step in range(1, 401):
        simulation.step()
        if step % 10 == 0:
            rows.append({**simulation.measures(), "lambda": simulation.volume_multiplier})
    peak = max(row["E_N"] for row in rows)
    late = [row for row in rows if row["t"] >= 3.0]
    lambdas = np.array([row["lambda"] for row in late])
    extents = principal_extents(simulation.geometry.x[: simulation.geometry.n_owned])
    print("E_N peak", peak, "end", late[-1]["E_N"], "lambda", lambdas[[0, -1]],
          "principal extents", extents, "E_helfrich", late[-1]["E_helfrich"])
    assert late[-1]["E_N"] < 1e-3 * peak
    assert np.ptp(lambdas) < 0.01 * abs(lambdas[-1])
    assert extents[2] / extents[0] > 1.4                       # a prolate, not a sphere
    assert extents[1] / extents[0] < 1.03                      # axisymmetric
    assert 8 * np.pi / scene.model.Be < late[-1]["E_helfrich"] < rows[0]["E_helfrich"]
    assert max(abs(row["volume"] / volume0 - 1) for row in rows) < 1e-4
    assert max(abs(row["area"] / area0 - 1) for row in rows) < 1e-4
