"""[numerics] roughness_control: the grid-scale roughness of the positions, which the
recovered curvature does not see, is kept from growing (docs/mesh_motion.md,
"Grid-scale wrinkling").

The case is the one where it grows fastest: the ellipsoid 1 : 0.8 : 0.6 with its area and
volume held (tests/test_volume_constraint.py) at h = 0.1. Without the control the
curvature mismatch ||Lap_S X - H nu|| / ||H|| grows by a factor of about 1.45 every 100
steps whatever tau is (measured 2026-12-18: 0.051 at t = 0, 0.284 after 400 steps of
tau = 0.0025, and the [checks] threshold 1 is crossed at step 723, 735 and 739 for
tau = 0.0025, 0.005 and 0.01); with it the mismatch stays at 0.051-0.054.
"""

import numpy as np
import pytest
from mpi4py import MPI

from fluidsurf.solver.checks import curvature_mismatch
from fluidsurf.solver.scene import scene_from_dict
from fluidsurf.solver.simulation import Simulation

ELLIPSOID = {"kind": "ellipsoid", "h": 0.1, "a": 1.0, "b": 0.8, "c": 0.6}


def mismatch_after(steps: int, roughness_control: bool) -> tuple[float, float]:
    scene = scene_from_dict({"surface": ELLIPSOID,
                             "model": {"volume": "multiplier", "Be": 0.5},
                             "numerics": {"roughness_control": roughness_control},
                             "time": {"tau": 0.0025}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    start = curvature_mismatch(simulation)
    for _ in range(steps):
        simulation.step()
    return start, curvature_mismatch(simulation)


@pytest.mark.slow
def test_roughness_control_keeps_a_volume_constrained_surface_smooth():
    start, controlled = mismatch_after(400, True)
    _, uncontrolled = mismatch_after(400, False)
    print("curvature mismatch", start, "->", controlled, "with the control,", uncontrolled,
          "without")
    assert controlled < 1.2 * start
    assert uncontrolled > 3 * start


def test_the_initial_surface_gets_no_force_from_it():
    """The reference is the initial mesh's own grid-scale curvature: at t = 0 the scheme's
    H is the recovered one exactly, so a sphere at rest stays an exact equilibrium."""
    simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                                             "numerics": {"roughness_control": True}}),
                            MPI.COMM_SELF)
    n = simulation.geometry.n_local
    assert np.array_equal(simulation.mean_curvature.x.array[:n],
                          simulation.recovered_mean_curvature)
    assert "roughness control" in simulation.active_terms()


def test_the_control_adds_the_change_of_the_grid_scale_curvature():
    """Positions pushed along the normals by a rough pattern: the added H is the change of
    the grid-scale curvature along the normal; off (both presets' default) it adds
    nothing."""
    simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                                             "numerics": {"roughness_control": True}}),
                            MPI.COMM_SELF)
    geometry = simulation.geometry
    before = simulation._grid_scale_curvature()
    signs = np.random.default_rng(3).choice([-1.0, 1.0], size=geometry.n_local)
    geometry.set_coordinates(geometry.x + 0.01 * signs[:, None] * simulation.normals)
    geometry.refresh()
    simulation._update_geometry_coefficients()
    n = geometry.n_local
    added = simulation.mean_curvature.x.array[:n] - simulation.recovered_mean_curvature
    expected = np.einsum("ij,ij->i", simulation._grid_scale_curvature() - before,
                         simulation.normals)
    assert np.allclose(added, expected, rtol=0, atol=1e-12)
    # a rough push raises the curvature where it pushes outward (H < 0 on the sphere)
    assert np.corrcoef(added, -signs)[0, 1] > 0.5
    for preset in ("converged", "paper"):
        default = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                                              "numerics": {"preset": preset}}), MPI.COMM_SELF)
        assert not default.numerics["roughness_control"]
        assert "roughness control" not in default.active_terms()


def test_the_ring_average_keeps_smooth_fields_to_about_second_order():
    """z^2 on gmsh unit spheres: L2 errors 0.0459, 0.0132, 0.0042 at h = 0.2, 0.1, 0.05
    (orders 1.79, 1.66; the max norm's 1.55, 1.29, the meshes' irregularity)."""
    errors = []
    for h in (0.2, 0.1):
        simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": h}}),
                                MPI.COMM_SELF)
        geometry = simulation.geometry
        field = geometry.x[:, 2] ** 2
        errors.append(geometry.l2_norm(geometry.ring_average(field) - field))
    order = np.log(errors[0] / errors[1]) / np.log(2.0)
    print("ring average errors", errors, "order", order)
    assert order > 1.5
