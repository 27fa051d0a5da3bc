"""A surface at rest stays at rest: the rigid-mode projection of the normal forces
(solver/stepping/simulation.py, `_remove_rigid_modes`; docs/momentum.md).

The unit sphere with v = 0 and V = 0 is an equilibrium of the model. With H0 = 0 the
Helfrich force vanishes on it; with H0 != 0 the pressure balances it. Its discrete
normal forces have a net force, mostly the l = 1 part of the recovered curvature's
error, and no viscous term damps a rigid motion. So without the projection the sphere
accelerates as a rigid body, and its kinetic energy and |L| grow without bound. The
projection is off by default ([numerics] rigid_mode_projection); these tests switch it
on per Simulation.
"""

import math

import numpy as np
import pytest
import ufl
from dolfinx import fem
from mpi4py import MPI

from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.simulation import Simulation


def linear_momentum(simulation) -> float:
    """|P|, P = int (v + V nu) dA (the measured L is int X x (v + V nu))."""
    if not hasattr(simulation, "_test_momentum_forms"):
        dx = ufl.Measure("dx", domain=simulation.mesh, metadata={"quadrature_degree": 4})
        velocity = simulation.v + simulation.V * simulation.normal
        simulation._test_momentum_forms = [fem.form(velocity[i] * dx) for i in range(3)]
    return float(np.linalg.norm([fem.assemble_scalar(form)
                                 for form in simulation._test_momentum_forms]))


def run(scene_data: dict, projection: bool, marks, tau: float = 0.02) -> dict:
    """{t: E_N + E_T, |L|, |P|} at the marks, and the largest |P| over the run."""
    numerics = {**scene_data.get("numerics", {}), "rigid_mode_projection": projection}
    scene = scene_from_dict({**scene_data, "numerics": numerics,
                             "time": {"tau": tau, "t_end": max(marks)}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    at_step = {round(mark / tau): mark for mark in marks}
    rows, largest = {}, 0.0
    for step in range(1, max(at_step) + 1):
        simulation.step()
        momentum = linear_momentum(simulation)
        largest = max(largest, momentum)
        if step in at_step:
            m = simulation.measures()
            rows[at_step[step]] = {"E": m["E_N"] + m["E_T"], "P": momentum,
                                   "L": math.sqrt(m["L_x"]**2 + m["L_y"]**2 + m["L_z"]**2)}
    print({t: {key: f"{value:.3g}" for key, value in row.items()} for t, row in rows.items()},
          "max |P|", largest)
    return rows, largest


def sphere_at_rest(H0: float) -> dict:
    return {"surface": {"kind": "sphere", "h": 0.2}, "model": {"H0": H0}}


@pytest.mark.slow
@pytest.mark.parametrize("H0", [0.0, -1.0])
def test_a_sphere_at_rest_stays_at_rest(H0):
    """h = 0.2, tau = 0.02, t <= 20 (measured with the projection: E_N + E_T 7.6e-9 at
    t = 2, 4.6e-10 at t = 20; |L| 2.5e-6 -> 1.7e-6; |P| 2.6e-6 at t = 20; H0 = -1: 5.1e-9
    -> 2.7e-10, 1.8e-6 -> 1.3e-6, 7.3e-6. Without it: E 2.0e-7 -> 3.4e-6, |L| 2.3e-6 ->
    4.0e-5, |P| 9.2e-3; H0 = -1: 3.3e-8 -> 2.5e-7, 2.0e-6 -> 1.3e-5, 2.5e-3)."""
    rows, _ = run(sphere_at_rest(H0), True, (2.0, 5.0, 10.0, 20.0))
    for t in (5.0, 10.0, 20.0):
        assert rows[t]["E"] <= rows[2.0]["E"]
        assert rows[t]["L"] <= 1.5 * rows[2.0]["L"]
    assert rows[20.0]["P"] < 1e-4


def test_without_the_projection_the_sphere_at_rest_drifts_as_a_rigid_body():
    """The bug the projection removes (measured: E_N + E_T 2.0e-7 at t = 2, 1.4e-6 at
    t = 10, |P| 5.8e-3 at t = 10, nearly all of it a rigid translation)."""
    rows, _ = run(sphere_at_rest(0.0), False, (2.0, 10.0))
    assert rows[10.0]["E"] > 3 * rows[2.0]["E"]
    assert rows[10.0]["P"] > 1e-3


@pytest.mark.slow
def test_the_volume_multiplier_no_longer_pushes_an_ellipsoid():
    """The ellipsoid of tests/test_volume_constraint.py with both constraints: the
    multiplier's and the tension's normal forces along the evolved normals (which drift
    5 deg off the mesh's) have a net force of order 1, which moves the body (measured: |P|
    1.22 at t = 5 and at most 1.51 before, its centroid 1.1 away from the origin by
    t = 30), without [numerics] roughness_control. With the projection: 0.031 at t = 5, at
    most 0.088 (in the first transient). (The roughness control alone takes most of the
    push away, |P| 0.16 at t = 5: the surface it keeps smooth tilts its normals less.)"""
    data = {"surface": {"kind": "ellipsoid", "h": 0.2, "a": 1.0, "b": 0.8, "c": 0.6},
            "model": {"volume": "multiplier", "Be": 0.5}}
    kept, kept_largest = run(data, True, (5.0,))
    pushed, _ = run({**data, "numerics": {"roughness_control": False}}, False, (5.0,))
    assert kept[5.0]["P"] < 0.1 and kept_largest < 0.2
    assert pushed[5.0]["P"] > 0.5


def rigid_net(simulation, force: np.ndarray) -> np.ndarray:
    """sum_i F_i nu_i and sum_i F_i X_i x nu_i of a normal force on the owned vertices."""
    n = simulation.geometry.n_owned
    normals, x = simulation.normals[:n], simulation.geometry.x[:n]
    return np.concatenate([normals.T @ force, np.cross(x, normals).T @ force])


@pytest.mark.parametrize("surface, model, numerics", [
    ({"kind": "perturbed-sphere", "h": 0.2, "r0": 0.4}, {"volume": "multiplier"}, {}),
    ({"kind": "ellipsoid", "h": 0.2, "a": 1.0, "b": 0.8, "c": 0.6, "normals": "mesh-fit"},
     {"volume": "penalty", "H0": -1.0}, {"preset": "paper"}),
], ids=["implicit bending, volume multiplier", "paper preset, area and volume penalties"])
def test_the_projected_force_has_no_net_force_or_torque(surface, model, numerics):
    """After a few steps (H*, p and lambda non-zero, the normals off the mesh's), the
    correction added to the V row makes the net force and torque of the projected normal
    force vanish to round-off, and touches no other row."""
    scene = scene_from_dict({"surface": surface, "model": model,
                             "numerics": {**numerics, "rigid_mode_projection": True},
                             "time": {"tau": 0.01}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    for _ in range(5):
        simulation.step()
    simulation._assemble()
    corrected = simulation.interleaving.rhs.array.copy()
    form, simulation.energy_force = simulation.energy_force, None
    simulation._assemble()
    plain = simulation.interleaving.rhs.array.copy()
    simulation.energy_force = form
    rows = simulation._rigid_mode_rows
    others = np.setdiff1d(np.arange(len(plain)), rows)
    assert np.array_equal(corrected[others], plain[others])

    n = simulation.geometry.n_owned
    force = fem.assemble_vector(form).array[:n]
    if simulation.volume_variation is not None:
        force = force + (simulation.volume_multiplier
                         * simulation._volume_blocks[simulation.fields.index("V")][:n])
    before = rigid_net(simulation, force)
    after = rigid_net(simulation, force + corrected[rows] - plain[rows])
    scale = np.abs(force).sum()
    print("net force and torque before", before, "after", after, "scale", scale)
    assert np.linalg.norm(before) > 1e-6 * scale
    assert np.linalg.norm(after) < 1e-12 * scale
