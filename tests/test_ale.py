"""The ALE mesh motion (numerics.mesh_motion = "ale"): its tangential velocity and the
ALE terms of the equations.

- The C++ element systems of the tangential motion against a NumPy reference, and the
  property that defines them: after the slide the discrete Laplacian of the positions
  is normal at every vertex.
- Mesh sliding: a fixed unit sphere carries its steady Killing field while its vertices
  slide with a prescribed non-rigid tangential motion. With the ALE terms the field
  stays as steady as on a static mesh and converges in h; without them (mesh_motion =
  "normal" with the same sliding) it does not.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sparse
import scipy.sparse.linalg as sparse_linalg
from mpi4py import MPI

from conftest import cached_surface, observed_orders
from fluidsurf import geometry


def stiffness_reference(x, cells):
    """P1 stiffness element matrices |T| grad phi_a . grad phi_b, (n_cells, 3, 3)."""
    p = x[cells]
    edges = np.stack([p[:, 2] - p[:, 1], p[:, 0] - p[:, 2], p[:, 1] - p[:, 0]], axis=1)
    normal = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    # grad phi_a = n x e_a / (2 |T|) with the unit normal n: |T| grad.grad = e_a.e_b / (4 |T|)
    return np.einsum("cai,cbi->cab", edges, edges) / (4 * area[:, None, None])


EQUILATERAL_STIFFNESS = (1.5 * np.eye(3) - 0.5) / np.sqrt(3.0)


def element_systems_reference(x, cells, frames, targets, shape_weight):
    K = stiffness_reference(x, cells) + shape_weight * EQUILATERAL_STIFFNESS
    F = frames.reshape(-1, 2, 3)[cells]                        # (c, a, alpha, 3)
    matrices = np.einsum("cab,caki,cbli->cakbl", K, F, F).reshape(len(cells), 36)
    rhs = -np.einsum("cab,caki,cbi->cak", K, F, targets[cells]).reshape(len(cells), 6)
    return matrices, rhs


def assembled_system(x, cells, frames, targets, shape_weight=0.0):
    matrices = np.empty((len(cells), 36))
    rhs = np.empty((len(cells), 6))
    geometry.tangential_motion_element_systems(x, cells, frames, targets, shape_weight,
                                               matrices, rhs)
    unknowns = (2 * cells[:, :, None] + np.arange(2)).reshape(-1, 6)
    rows = np.repeat(unknowns, 6, axis=1).ravel()
    columns = np.tile(unknowns, (1, 6)).ravel()
    matrix = sparse.csr_matrix((matrices.ravel(), (rows, columns)), shape=(2 * len(x),) * 2)
    vector = np.zeros(2 * len(x))
    np.add.at(vector, unknowns.ravel(), rhs.ravel())
    return matrix, vector, matrices, rhs


@pytest.fixture(scope="module")
def distorted_ellipsoid():
    """An ellipsoid mesh whose vertices are pushed about within the surface (a mesh in
    need of redistribution) and its vertex normals and frames."""
    surface = cached_surface(kind="ellipsoid", h=0.15, a=1.0, b=0.8, c=0.6)
    x = surface.vertex_geometry.x.copy()
    cells = surface.vertex_geometry.owned_cells
    rng = np.random.default_rng(7)
    normals = geometry.vertex_normals(x, cells, "angle")
    push = 0.04 * rng.standard_normal(x.shape)
    x = x + push - np.sum(push * normals, axis=1)[:, None] * normals
    normals = geometry.vertex_normals(x, cells, "angle")
    return x, cells, normals, geometry.tangent_frames(normals)


def test_tangent_frames_are_orthonormal_and_tangential(distorted_ellipsoid):
    _, _, normals, frames = distorted_ellipsoid
    t1, t2 = frames[:, :3], frames[:, 3:]
    for a, b, expected in ((t1, t1, 1), (t2, t2, 1), (t1, t2, 0), (t1, normals, 0),
                           (t2, normals, 0)):
        assert np.max(np.abs(np.sum(a * b, axis=1) - expected)) < 1e-14
    # right-handed with the normal
    assert np.max(np.abs(np.cross(t1, t2) - normals)) < 1e-14


@pytest.mark.parametrize("shape_weight", [0.0, 2.5])
def test_element_systems_match_the_numpy_reference(distorted_ellipsoid, shape_weight):
    x, cells, normals, frames = distorted_ellipsoid
    targets = x + 0.01 * normals * np.sin(3 * x[:, :1])
    _, _, matrices, rhs = assembled_system(x, cells, frames, targets, shape_weight)
    reference_matrices, reference_rhs = element_systems_reference(x, cells, frames, targets,
                                                                  shape_weight)
    assert np.max(np.abs(matrices - reference_matrices)) < 1e-12 * np.max(np.abs(matrices))
    assert np.max(np.abs(rhs - reference_rhs)) < 1e-12 * np.max(np.abs(rhs))


def test_the_shape_energy_is_least_on_equilateral_triangles():
    """int_Q |grad_Q Y|^2 = 2 |Y_T| for an equilateral Y_T of any size and orientation,
    more for any other shape of the same area."""
    def energy(corners):
        return np.einsum("i,ij,j->", corners[:, 0], EQUILATERAL_STIFFNESS, corners[:, 0]) + \
            np.einsum("i,ij,j->", corners[:, 1], EQUILATERAL_STIFFNESS, corners[:, 1])

    def area(corners):
        (a, b), (c, d) = corners[1] - corners[0], corners[2] - corners[0]
        return 0.5 * abs(a * d - b * c)

    equilateral = np.array([[0.0, 0.0], [1.0, 0.0], [0.5, np.sqrt(0.75)]])
    rotation = np.array([[np.cos(0.7), -np.sin(0.7)], [np.sin(0.7), np.cos(0.7)]])
    for scale in (0.1, 1.0, 3.0):
        corners = scale * equilateral @ rotation.T + 0.3
        assert energy(corners) == pytest.approx(2 * area(corners), rel=1e-14)
    flattened = equilateral * [1.5, 1 / 1.5]
    assert energy(flattened) > 2.1 * area(flattened)


def test_the_slide_makes_the_discrete_laplacian_normal(distorted_ellipsoid):
    """Y = targets + F a with the solved a: (K Y)_i has no tangential part at any vertex,
    while before the slide it had; and the slide improves the distorted mesh."""
    x, cells, normals, frames = distorted_ellipsoid
    targets = x.copy()
    matrix, vector, _, _ = assembled_system(x, cells, frames, targets)
    a = sparse_linalg.spsolve(matrix.tocsc(), vector).reshape(-1, 2)
    moved = targets + a[:, :1] * frames[:, :3] + a[:, 1:] * frames[:, 3:]
    stiffness = stiffness_reference(x, cells)
    rows = np.repeat(cells, 3, axis=1).ravel()
    columns = np.tile(cells, (1, 3)).ravel()
    K = sparse.csr_matrix((stiffness.ravel(), (rows, columns)), shape=(len(x),) * 2)

    def tangential_laplacian(y):
        laplacian = K @ y
        return np.hypot(np.sum(laplacian * frames[:, :3], axis=1),
                        np.sum(laplacian * frames[:, 3:], axis=1))

    before, after = tangential_laplacian(targets), tangential_laplacian(moved)
    assert np.max(after) < 1e-10 * np.max(before)


def thickened_torus_qualities(slide: bool, shape_weight: float = 0.0, steps: int = 30,
                              rest_steps: int = 0) -> tuple[float, float]:
    """Min quality after moving a torus (R, r) = (1, 0.4) along its vertex normals by 0.3
    in `steps` steps (r -> 0.7: the inner equator shrinks from 0.6 to 0.3), with or
    without the tangential slide each step, and again after `rest_steps` more steps
    without normal motion."""
    surface = cached_surface(kind="torus", h=0.1, R=1.0, r=0.4)
    x = surface.vertex_geometry.x.copy()
    cells = surface.vertex_geometry.owned_cells
    qualities = []
    for step in range(steps + rest_steps):
        normals = geometry.vertex_normals(x, cells, "angle")
        targets = x + (0.3 / steps) * normals if step < steps else x
        if slide:
            frames = geometry.tangent_frames(normals)
            matrix, vector, _, _ = assembled_system(x, cells, frames, targets, shape_weight)
            a = sparse_linalg.spsolve(matrix.tocsc(), vector).reshape(-1, 2)
            targets = targets + a[:, :1] * frames[:, :3] + a[:, 1:] * frames[:, 3:]
        x = targets
        if step + 1 in (steps, steps + rest_steps):
            qualities.append(float(geometry.triangle_qualities(x, cells).min()))
    return qualities[0], qualities[-1]


@pytest.mark.slow
def test_the_slide_keeps_the_triangles_of_a_thickening_torus():
    """Normal motion alone squeezes the triangles at the inner equator (0.81 -> 0.26
    here); the slide spreads them (0.34)."""
    assert thickened_torus_qualities(True)[0] > thickened_torus_qualities(False)[0] + 0.05


@pytest.mark.slow
def test_the_shape_energy_holds_the_triangles_of_a_surface_at_rest():
    """With the surface at rest the conformal condition alone lets the mesh drift (its
    minimum quality falls from 0.34 to 0.25 in 200 steps here); the shape energy holds
    it."""
    moved, at_rest = thickened_torus_qualities(True, 0.0, rest_steps=200)
    assert at_rest < 0.8 * moved
    moved, at_rest = thickened_torus_qualities(True, 1.0, rest_steps=200)
    assert at_rest > 0.95 * moved


# -- mesh sliding -------------------------------------------------------------------------

SLIDE_RATE = 2.0  # the sliding's angular velocity about z is SLIDE_RATE * z: not rigid


def differential_rotation(x, t, tau):
    """Rotates each vertex about the z axis by tau SLIDE_RATE z: exactly onto the sphere."""
    angle = tau * SLIDE_RATE * x[:, 2]
    cosine, sine = np.cos(angle), np.sin(angle)
    return np.column_stack([cosine * x[:, 0] - sine * x[:, 1],
                            sine * x[:, 0] + cosine * x[:, 1], x[:, 2]])


def killing_on_a_sliding_sphere(h, mesh_motion, sliding, t_end=0.5, tau=0.01):
    """Relative L2 error of v against the Killing field at t_end, and the largest angle
    (deg) between the evolved normal and the sphere's."""
    from fluidsurf.solver.scene.scene import scene_from_dict
    from fluidsurf.solver.stepping.simulation import Simulation

    scene = scene_from_dict({
        "surface": {"kind": "sphere", "h": h, "normals": "exact"},
        "initial": {"velocity": "killing", "axis": [0.0, -1.0, 0.0]},
        "model": {"surface": "fixed", "flow": "navier-stokes"},
        "numerics": {"mesh_motion": mesh_motion, "normal": "evolved"},
        "time": {"tau": tau, "t_end": t_end}, "solver": {"method": "direct"}})
    simulation = Simulation(scene, MPI.COMM_SELF)
    if sliding:
        simulation.prescribed_mesh_motion = differential_rotation
    x0 = simulation.geometry.x.copy()
    for _ in range(int(round(t_end / tau))):
        simulation.step()
    n = simulation.geometry.n_local
    x = simulation.geometry.x[:n]
    if sliding:  # the vertices did move: by up to SLIDE_RATE t_end rad about z
        assert np.max(np.linalg.norm(x - x0[:n], axis=1)) > 0.3
    exact = np.cross([0.0, -1.0, 0.0], x)
    v = simulation.v.x.array[: 3 * n].reshape(-1, 3)
    error = simulation.geometry.l2_norm(v - exact) / simulation.geometry.l2_norm(exact)
    radial = x / np.linalg.norm(x, axis=1)[:, None]
    angle = np.degrees(np.arccos(np.clip(np.sum(simulation.normals[:n] * radial, axis=1),
                                         -1.0, 1.0)))
    return error, angle.max()


@pytest.mark.slow
def test_killing_field_stays_steady_on_a_sliding_mesh():
    sizes = (0.2, 0.14, 0.1)
    static = [killing_on_a_sliding_sphere(h, "normal", sliding=False)[0] for h in sizes]
    ale = [killing_on_a_sliding_sphere(h, "ale", sliding=True) for h in sizes]
    without = [killing_on_a_sliding_sphere(h, "normal", sliding=True) for h in sizes]
    ale_errors = [error for error, _ in ale]
    print("static", static, "ale", ale, "without ALE terms", without)
    # As steady as on the static mesh, converging in h.
    assert all(e_ale <= 1.5 * e_static for e_ale, e_static in zip(ale_errors, static))
    assert np.all(observed_orders(sizes, ale_errors) > 1.0)
    # The evolved normal follows the sliding vertices (its ALE term), converging.
    ale_angles = [angle for _, angle in ale]
    assert ale_angles[-1] < 0.2
    assert np.all(observed_orders(sizes, ale_angles) > 1.5)
    # Without the ALE terms the nodal values ride along with the vertices: an O(1)
    # error that refining does not remove.
    without_errors = [error for error, _ in without]
    assert min(without_errors) > 10 * ale_errors[-1]
    assert without_errors[-1] > 0.8 * without_errors[0]
    assert min(angle for _, angle in without) > 10.0
