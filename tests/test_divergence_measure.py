"""The constraint error e = ||div_S v - V H|| (`div_error`) on fields whose exact e is 0,
under refinement: div_S v from the 1-ring quadratic fits (solver/mesh/gradient_fit.py) must
not cap e's order, as the lumped projection (`div_error_vertex`) does."""

import json
import sys

import numpy as np
import pytest
from mpi4py import MPI

from conftest import ROOT, cached_surface, mpirun_command, observed_orders, run_command
from fluidsurf.solver.scene.scene import scene_from_dict
from fluidsurf.solver.stepping.simulation import Simulation

SIZES = (0.2, 0.14, 0.1, 0.07)


def initial_measures(kind: str, h: float, state=None, **initial) -> dict:
    """The measures at t = 0 of a scene on `kind` at h, after `state(x, normals) ->
    (V, v)` (if given) has set the vertex values. H in V H is the curvature recovered
    from the normals (the scheme's H at t = 0 without terms added to it)."""
    scene = scene_from_dict({"surface": {"kind": kind, "h": h}, "initial": initial,
                             "time": {"tau": 0.01, "t_end": 0.01}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    if state is not None:
        V, v = state(simulation.geometry.x, simulation.normals)
        simulation.V.x.array[:] = V
        simulation.v.x.array[:] = v.ravel()
        n = simulation.geometry.n_local
        simulation.mean_curvature.x.array[:n] = simulation.geometry.curvature(
            simulation.normals).mean
    return simulation.measures()


def test_the_killing_field_has_no_divergence_error_at_t0():
    """demos/killing.toml's v(0) = (-e_y) x X, V = 0: e(0) is the measure's own error.
    The quadratic fits reproduce every field linear in X on the fitted chart, so e(0) is
    rounding: measured 5.4e-10, 4.6e-10, 3.1e-10, 1.9e-10 at h = 0.2 ... 0.07 (|v| <= 1).
    The lumped projection gives 3.1e-2, 1.9e-2, 1.1e-2, 7.0e-3 (orders 1.35, 1.59,
    1.32; on the paper's levels 1.52, 1.26, 1.31, 1.23, docs/results.md)."""
    for h in SIZES:
        measures = initial_measures("sphere", h, velocity="killing", axis=[0.0, -1.0, 0.0])
        print(h, measures["div_error"], measures["div_error_vertex"])
        assert measures["div_error"] < 1e-8, (h, measures["div_error"])
        assert measures["div_error_vertex"] > 1e-3  # the comparison column is the old e


def rigid_translation(x, normals):
    """u = (0.3, 0.5, 1): V = u . nu, v = P u; div_S v = V H exactly (div_S u = 0)."""
    V = normals @ np.array([0.3, 0.5, 1.0])
    return V, np.array([0.3, 0.5, 1.0]) - V[:, None] * normals


def rotated_z(x, normals):
    """v = nu x e_z = nu x grad_S z, V = 0: divergence-free on any surface."""
    return np.zeros(len(x)), np.cross(normals, [0.0, 0.0, 1.0])


def rotated_harmonic(x, normals):
    """v = X x grad (x y) = nu x grad_S Y_2 on the unit sphere, V = 0: divergence-free,
    quadratic in X (so not reproduced by the fits)."""
    return np.zeros(len(x)), np.column_stack([-x[:, 0] * x[:, 2], x[:, 1] * x[:, 2],
                                              x[:, 0]**2 - x[:, 1]**2])


# (surface, state, the least observed order of div_error over SIZES). Measured (h_mean):
# translation of the sphere 1.94, 1.98, 1.94 (div_error_vertex 1.39, 2.04, 1.51);
# nu x e_z on the ellipsoid 1:0.8:0.6 1.90, 1.96, 1.93 (div_error_vertex 0.71, 2.08, 1.09);
# the rotated harmonic on the sphere 2.14, 2.46, 2.34 (div_error_vertex 1.04, 1.70, 1.10).
# The orders are against the target h; the bounds are the least measured order
# minus 0.1, so each fails with the lumped projection.
EXACT_FIELDS = [
    ("sphere", rigid_translation, 1.84),
    ("ellipsoid", rotated_z, 1.8),
    ("sphere", rotated_harmonic, 2.04),
]


@pytest.mark.parametrize("kind, state, least_order", EXACT_FIELDS,
                         ids=["sphere-translation", "ellipsoid-rotated-gradient",
                              "sphere-rotated-harmonic"])
def test_the_error_of_an_exact_field_converges_at_second_order(kind, state, least_order):
    errors, vertex_errors = [], []
    for h in SIZES:
        measures = initial_measures(kind, h, state)
        errors.append(measures["div_error"])
        vertex_errors.append(measures["div_error_vertex"])
    orders = observed_orders(SIZES, errors)
    print(kind, state.__name__, "e", errors, "orders", orders,
          "vertex", vertex_errors, observed_orders(SIZES, vertex_errors))
    assert np.all(orders >= least_order), (errors, orders)
    # The fit's e is below the lumped projection's on every level.
    assert np.all(np.array(errors) < np.array(vertex_errors)), (errors, vertex_errors)


def test_vertices_of_low_valence_take_their_neighbours_continued_fits():
    """gmsh's spheres have 2-5 vertices of valence 4 at these h, too few neighbours for
    the 5-term fit. Their gradients, continued from the neighbours' fits, are as accurate
    as the fitted ones (measured max error of grad_S of the rotated harmonic there
    4.5e-3, 2.6e-3, 1.3e-3, 4.5e-4 against 4.8e-2, 2.6e-2, 1.3e-2, 6.3e-3 at the fitted
    vertices); the linear fit of the same sums, O(h), would give 7.6e-2, 7.3e-2, 3.7e-2,
    2.0e-2."""
    for h in SIZES:
        surface = cached_surface(kind="sphere", h=h)
        geometry = surface.vertex_geometry
        x, normals = geometry.x, surface.normals
        _, v = rotated_harmonic(x, normals)
        # Row k: grad of v_k in R^3 (the Jacobian of the quadratic), then P = I - nu nu^T.
        zero = np.zeros(len(x))
        jacobian = np.stack([np.column_stack([-x[:, 2], zero, -x[:, 0]]),
                             np.column_stack([zero, x[:, 2], x[:, 1]]),
                             np.column_stack([2 * x[:, 0], -2 * x[:, 1], zero])], axis=1)
        exact = jacobian - np.einsum("nka,na,nb->nkb", jacobian, normals, normals)
        error = np.linalg.norm((geometry.fitted_vector_gradient(v, normals) - exact)
                               .reshape(-1, 9), axis=1)
        fitted = geometry.quadratic_fits(v, normals)[2]
        print(h, "unfitted", np.count_nonzero(~fitted), "max error there",
              error[~fitted].max(), "elsewhere", error[fitted].max())
        assert np.count_nonzero(~fitted) > 0
        assert error[~fitted].max() <= error[fitted].max()


@pytest.mark.slow
@pytest.mark.mpi
def test_fitted_gradients_are_the_same_on_two_ranks():
    """The fits' sums over owned cells and the continuation of low-valence vertices
    (forced at every 7th vertex, some of them next to the other rank's) give the same
    values at every vertex on 1 and 2 ranks."""
    script = [sys.executable, str(ROOT / "tests" / "mpi_gradient_fit.py"), "0.078"]
    results = []
    for prefix in ([], mpirun_command(2)):
        result = run_command(prefix + script, timeout=300)
        assert result.returncode == 0, result.stderr[-2000:]
        results.append(json.loads(result.stdout.strip().splitlines()[-1]))
    one, two = results
    assert one["unfitted"] == two["unfitted"] > 0  # gmsh's sphere has valence-4 vertices
    assert one["forced_next_to_another_rank"] == 0 < two["forced_next_to_another_rank"]
    assert sorted(one["rows"]) == sorted(two["rows"])
    a = np.array([one["rows"][key] for key in sorted(one["rows"])])
    b = np.array([two["rows"][key] for key in sorted(one["rows"])])
    np.testing.assert_allclose(b, a, rtol=0, atol=1e-12)
