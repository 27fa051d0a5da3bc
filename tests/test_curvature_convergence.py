"""Curvature reconstruction against closed forms under refinement (observed orders).

H and K are reconstructed by the C++ module from a vertex normal field
(B = -P sym(grad_S nu) P at the vertices); errors are mass-lumped L2 norms over the
vertices (solver/surface_report.py). Three gmsh refinements each.
"""

import math

import numpy as np
import pytest

from conftest import cached_surface, observed_orders
from fluidsurf.solver.surface_report import surface_report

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
    ("sphere", 1.7), ("ellipsoid", 1.7), ("torus", 1.4)])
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


# Mesh-estimated normals: what they reach is stated here and asserted. The vertex
# normal of a triangulation is itself only a first/second-order approximation and its
# differences enter B, so H and K converge slower than with exact normals.
MESH_NORMAL_ORDERS = {("sphere", "H"): 1.7, ("sphere", "K"): 1.7,
                      ("ellipsoid", "H"): 0.5, ("ellipsoid", "K"): 0.5,
                      ("torus", "H"): 0.5, ("torus", "K"): 0.5}


@pytest.mark.parametrize("shape", ["sphere", "ellipsoid", "torus"])
@pytest.mark.parametrize("quantity", ["H", "K"])
def test_order_with_mesh_normals(shape, quantity):
    sizes, results = reports(shape, "mesh-angle")
    h_mean = [r["h_mean"] for r in results]
    errors = [r[f"{quantity}_error_l2"] for r in results]
    orders = observed_orders(h_mean, errors)
    print(shape, quantity, "mesh-angle errors", errors, "orders", orders)
    assert np.all(orders >= MESH_NORMAL_ORDERS[shape, quantity]), (errors, orders)


@pytest.mark.parametrize("shape, chi", [("sphere", 2), ("torus", 0), ("ellipsoid", 2)])
def test_gauss_bonnet(shape, chi):
    """int K dS -> 2 pi chi: the error falls under refinement and ends below 0.5 %."""
    sizes, results = reports(shape, "exact")
    assert all(r["euler_characteristic"] == chi for r in results)
    assert all(r["genus"] == (2 - chi) // 2 for r in results)
    errors = [abs(r["gauss_bonnet_error"]) for r in results]
    print(shape, "Gauss-Bonnet errors", errors)
    assert errors[-1] < errors[0]
    assert errors[-1] < 0.005 * 4 * math.pi
