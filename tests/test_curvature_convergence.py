"""Curvature reconstruction against closed forms under refinement (observed orders).

H and K are reconstructed by the C++ module from a vertex normal field
(B = -P sym(grad_S nu) P at the vertices); errors are mass-lumped L2 norms over the
vertices (solver/mesh/surface_report.py). Three gmsh refinements each.
"""

import math

import numpy as np
import pytest

from conftest import cached_surface, observed_orders
from fluidsurf.solver.mesh.surface_report import surface_report

SIZES = (0.2, 0.1, 0.05)
SHAPES = {
    "sphere": dict(kind="sphere"),
    "ellipsoid": dict(kind="ellipsoid", a=1.0, b=0.8, c=0.6),
    "torus": dict(kind="torus", R=1.0, r=0.4),
}
TORUS_SIZES = (0.1, 0.05, 0.025)


def reports(shape: str, normals: str, sizes=None):
    sizes = sizes or (TORUS_SIZES if shape == "torus" else SIZES)
    return sizes, [surface_report(cached_surface(h=h, normals=normals, **SHAPES[shape]))
                   for h in sizes]


@pytest.mark.parametrize("shape, minimum_order", [
    ("sphere", 1.7), ("ellipsoid", 1.7), pytest.param("torus", 1.4, marks=pytest.mark.slow)])
@pytest.mark.parametrize("quantity", ["H", "K"])
def test_order_with_exact_normals(shape, minimum_order, quantity):
    sizes, results = reports(shape, "exact")
    h_mean = [r["h_mean"] for r in results]
    errors = [r[f"{quantity}_error_l2"] for r in results]
    orders = observed_orders(h_mean, errors)
    print(shape, quantity, "errors", errors, "orders", orders)
    assert np.all(orders >= minimum_order), (errors, orders)


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid", "torus"])
def test_gmsh_cad_normals_are_exact(shape):
    """gmsh's CAD normal at the nodes agrees with the closed form (poles included)."""
    _, results = reports(shape, "gmsh", sizes=(0.1,))
    assert results[0]["normal_error_max"] < 1e-7


# Mesh-estimated normals: what they reach, measured and asserted.
# - mesh-fit (quadric over the 1-ring): normals about O(h^2) in L2, H and K from them
#   converge at about order 1.5-1.9 (measured 1.15-1.87 per refinement step; the few
#   valence-4 vertices fall back to a plane fit and cap the max-norm order near 1).
# - mesh-angle (angle-weighted): normals converge at about order 1.2-1.5 in L2, but the
#   curvature reconstructed from them does not converge (the gradient of an O(h) normal
#   error is O(1)): H errors 0.13, 0.093, 0.075, 0.065 on the sphere for h = 0.2 ... 0.025.
@pytest.mark.parametrize("shape", ["sphere", "ellipsoid",
                                   pytest.param("torus", marks=pytest.mark.slow)])
@pytest.mark.parametrize("quantity", ["normal", "H", "K"])
def test_order_with_fitted_mesh_normals(shape, quantity):
    sizes, results = reports(shape, "mesh-fit")
    h_mean = [r["h_mean"] for r in results]
    errors = [r[f"{quantity}_error_l2"] for r in results]
    orders = observed_orders(h_mean, errors)
    print(shape, quantity, "mesh-fit errors", errors, "orders", orders)
    # Measured per step: normals 1.41-2.03, H and K 1.15-1.87 (sphere h = 0.1 -> 0.05
    # is the slow step for both).
    assert np.all(orders >= (1.3 if quantity == "normal" else 1.0)), (errors, orders)
    assert np.mean(orders) >= (1.7 if quantity == "normal" else 1.4), (errors, orders)


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid",
                                   pytest.param("torus", marks=pytest.mark.slow)])
def test_angle_weighted_normals_converge_but_their_curvature_does_not(shape):
    sizes, results = reports(shape, "mesh-angle")
    h_mean = [r["h_mean"] for r in results]
    normal_orders = observed_orders(h_mean, [r["normal_error_l2"] for r in results])
    H_orders = observed_orders(h_mean, [r["H_error_l2"] for r in results])
    print(shape, "mesh-angle normal orders", normal_orders, "H orders", H_orders)
    assert np.all(normal_orders >= 1.1)
    # Measured on the last refinement step: 0.33 (sphere), 0.68 (ellipsoid), 0.28 (torus).
    assert H_orders[-1] < 0.9


@pytest.mark.parametrize("shape, chi", [("sphere", 2),
                                        pytest.param("torus", 0, marks=pytest.mark.slow),
                                        ("ellipsoid", 2)])
def test_gauss_bonnet(shape, chi):
    """int K dS -> 2 pi chi: the error falls under refinement and ends below 0.5 %."""
    sizes, results = reports(shape, "exact")
    assert all(r["euler_characteristic"] == chi for r in results)
    assert all(r["genus"] == (2 - chi) // 2 for r in results)
    errors = [abs(r["gauss_bonnet_error"]) for r in results]
    print(shape, "Gauss-Bonnet errors", errors)
    assert errors[-1] < errors[0]
    assert errors[-1] < 0.005 * 4 * math.pi
