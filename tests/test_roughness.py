"""[numerics] roughness_control: the grid-scale roughness of the positions, which the
recovered curvature does not see, is kept from growing (docs/mesh_motion.md,
"Grid-scale wrinkling").

The case is the one where it grows fastest: the ellipsoid 1 : 0.8 : 0.6 with its area and
volume held (tests/test_volume_constraint.py) at h = 0.1. Without the control the
curvature mismatch ||Lap_S X - H nu|| / ||H|| grows by a factor of about 1.45 every 100
steps whatever tau is (measured 2026-12-18: 0.051 at t = 0, 0.284 after 400 steps of
tau = 0.0025, and the [checks] threshold 1 is crossed at step 723, 735 and 739 for
tau = 0.0025, 0.005 and 0.01); with it the mismatch goes from 0.051 to 0.058 in those 400 steps.
"""

import numpy as np
import pytest
from mpi4py import MPI

from conftest import FLUIDSURF, ROOT, mpirun_command, run_command
from fluidsurf.solver.mesh import gradient_fit
from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.checks import curvature_mismatch
from fluidsurf.solver.stepping.simulation import Simulation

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


def added_curvature(surface: dict) -> tuple[Simulation, np.ndarray]:
    """A simulation with the control on, and what the control adds to the recovered H."""
    simulation = Simulation(scene_from_dict({"surface": surface,
                                             "numerics": {"roughness_control": True}}),
                            MPI.COMM_SELF)
    n = simulation.geometry.n_local
    return simulation, simulation.mean_curvature.x.array[:n] - simulation.recovered_mean_curvature


@pytest.mark.slow
def test_on_a_smooth_surface_the_added_curvature_falls_at_second_order():
    """L2 norm of the added H, measured 2026-12-18: unit sphere 6.7e-3, 1.1e-3 at h = 0.2,
    0.1 (order 2.6, and 2.3 on to h = 0.025); the paper's perturbed sphere (r0 = 0.4)
    0.409, 0.130 at h = 0.1, 0.05 (order 1.65; 1.43 from h = 0.2, 1.84 on to 0.025).
    The quadric fit is exact on quadrics; its error from the cubic terms on an irregular
    1-ring is what remains."""
    for surfaces, least in (([{"kind": "sphere", "h": h} for h in (0.2, 0.1)], 1.8),
                            ([{"kind": "perturbed-sphere", "h": h, "r0": 0.4}
                              for h in (0.1, 0.05)], 1.4)):
        errors = []
        for surface in surfaces:
            simulation, added = added_curvature(surface)
            errors.append(simulation.geometry.l2_norm(added))
            assert "roughness control" in simulation.active_terms()
        order = np.log(errors[0] / errors[1]) / np.log(2.0)
        print(surfaces[0]["kind"], "added H", errors, "order", order)
        assert order > least


def test_the_control_adds_the_grid_scale_curvature_of_a_rough_push():
    """Positions pushed along the normals by a rough pattern: the added H is the fitted
    curvature's grid-scale part, and it is more negative (more curved, outward normals,
    unit sphere H = -2) where the push is outward. Off (both presets' default) it adds
    nothing."""
    simulation, _ = added_curvature({"kind": "sphere", "h": 0.2})
    geometry = simulation.geometry
    signs = np.random.default_rng(3).choice([-1.0, 1.0], size=geometry.n_local)
    geometry.set_coordinates(geometry.x + 0.01 * signs[:, None] * simulation.normals)
    simulation._update_geometry_coefficients()
    n = geometry.n_local
    added = simulation.mean_curvature.x.array[:n] - simulation.recovered_mean_curvature
    expected = geometry.grid_scale_curvature(simulation.normals,
                                             simulation.recovered_mean_curvature)
    assert np.allclose(added, expected, rtol=0, atol=1e-12)
    assert np.corrcoef(added, -signs)[0, 1] > 0.5
    for preset in ("converged", "paper"):
        default = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.2},
                                              "numerics": {"preset": preset}}), MPI.COMM_SELF)
        assert not default.numerics.roughness_control
        assert "roughness control" not in default.active_terms()
        assert np.array_equal(default.mean_curvature.x.array[:n],
                              default.recovered_mean_curvature)


def test_the_control_holds_on_a_mesh_that_distorts():
    """The paper's perturbed sphere at h = 0.15, tau = 0.01, to t = 0.4: its normal-only
    mesh motion distorts the triangles. Measured 2026-12-18: the curvature mismatch goes
    0.081 -> 0.088 with the control (0.156 without), and the minimum quality stays 0.61
    (0.606 at t = 0). A control whose reference is the initial mesh's grid-scale
    curvature goes stale here and collapses the triangles (quality 0.06 at t = 0.4)."""
    simulation = Simulation(scene_from_dict({
        "surface": {"kind": "perturbed-sphere", "h": 0.15, "r0": 0.4},
        "numerics": {"roughness_control": True}, "time": {"tau": 0.01}}), MPI.COMM_SELF)
    start = curvature_mismatch(simulation)
    for _ in range(40):
        simulation.step()
    end, quality = curvature_mismatch(simulation), simulation.measures()["min_quality"]
    print("curvature mismatch", start, "->", end, "minimum quality", quality)
    assert end < 1.3 * start
    assert quality > 0.5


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


def test_the_fitted_mean_curvature_is_the_height_fits_curvature():
    """VertexGeometry.fitted_mean_curvature (the C++ solve per vertex) against the formula
    on the height fits of gradient_fit.solve_fits (batched NumPy) on a gmsh unit sphere:
    the same vertices fitted, the same H on them."""
    simulation = Simulation(scene_from_dict({"surface": {"kind": "sphere", "h": 0.2}}),
                            MPI.COMM_SELF)
    geometry = simulation.geometry
    normals = np.ascontiguousarray(simulation.normals)
    mean, fitted = geometry.fitted_mean_curvature(normals)
    moments = geometry._fit_moments(normals)
    coefficients, reference_fitted = gradient_fit.solve_fits(
        moments, np.zeros((len(moments), gradient_fit.FIELD_COLUMNS)))
    a, b, c, d, e = coefficients[:, :, gradient_fit.FITTED - 1].T
    reference = ((1.0 + e * e) * 2.0 * a - 2.0 * d * e * b + (1.0 + d * d) * 2.0 * c) / (
        1.0 + d * d + e * e) ** 1.5
    assert mean.shape == fitted.shape == (geometry.n_local,)
    assert np.array_equal(fitted, reference_fitted)
    assert 0 < np.count_nonzero(~fitted) < 0.01 * len(fitted)  # gmsh's valence-4 vertices
    assert np.max(np.abs(mean[fitted] - reference[fitted])) < 1e-12
    assert np.isnan(mean[~fitted]).all()
    assert np.max(np.abs(mean[fitted] + 2.0)) < 0.1


@pytest.mark.mpi
@pytest.mark.slow
def test_two_ranks_give_the_control_of_one(tmp_path):
    """The fitted curvature and its ring average are sums over each rank's cells: the
    volume demo at h = 0.2 with the control, 20 steps, gives the same measures on 1 and
    2 ranks (measured 2026-12-18: within 4e-12 relative; the solves' own tolerance)."""
    import csv

    columns = ("E_N", "E_helfrich", "curvature_mismatch", "volume_multiplier")
    runs = []
    for ranks in (1, 2):
        out = tmp_path / f"ranks{ranks}"
        prefix = mpirun_command(ranks) if ranks > 1 else []
        scene = str(ROOT / "demos" / "volume_constraint.toml")
        result = run_command(prefix + [FLUIDSURF, "run", scene, "--out", str(out), "--quiet",
                                       "--set", "surface.h=0.2", "--set", "time.tau=0.02",
                                       "--set", "time.t_end=0.4", "--set", "output.every=5"],
                             timeout=600)
        assert result.returncode == 0, result.stderr[-2000:]
        with open(out / "measures.csv") as file:
            runs.append([{key: float(row[key]) for key in columns}
                         for row in csv.DictReader(file)])
    one, two = runs
    assert len(one) == len(two) == 5
    for a, b in zip(one[1:], two[1:]):
        for key in columns:
            assert b[key] == pytest.approx(a[key], rel=1e-9), key
