"""The C++ geometry kernels on a (possibly distributed) dolfinx surface mesh.

`fluidsurf.geometry` works on plain (x, cells) arrays and knows nothing of MPI. This
class owns the glue: the P1 vertex layout of a dolfinx manifold mesh, the cells a
rank owns, and the `dolfinx.la` vectors through which per-cell contributions on
vertices shared between ranks are summed (scatter_reverse(add), then scatter_forward
so the ghosts hold the owner's value). Because every kernel accumulates over owned
cells only and finishes per vertex after that sum, the vertex values are the same on
any number of ranks.

All per-vertex arrays here are in P1 dof order over the local (owned + ghost) dofs,
so they can be copied straight into a `fem.Function` of the scalar P1 space (or its
blocked vector version).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from dolfinx import fem, la
from mpi4py import MPI

from fluidsurf import geometry
from fluidsurf.solver.mesh import gradient_fit


@dataclasses.dataclass(frozen=True)
class MeshReport:
    """Global measures of the discrete surface (the same on every rank)."""

    vertices: int
    cells: int
    edges: int
    area: float
    volume: float
    h_max: float
    h_mean: float
    min_quality: float

    @property
    def euler_characteristic(self) -> int:
        return self.vertices - self.edges + self.cells

    @property
    def genus(self) -> int:
        """Genus of a closed connected orientable surface, chi = 2 - 2 g."""
        return (2 - self.euler_characteristic) // 2


class VertexGeometry:
    """Vertex-based geometry of a dolfinx triangle mesh in R^3.

    Args:
        mesh: a dolfinx mesh of triangles with geometric dimension 3 and P1 geometry.
    """

    def __init__(self, mesh):
        if mesh.geometry.dim != 3 or mesh.topology.dim != 2:
            raise ValueError("VertexGeometry needs a triangle mesh embedded in R^3")
        self.mesh = mesh
        self.comm = mesh.comm
        self.scalar_space = fem.FunctionSpace(mesh, ("Lagrange", 1))
        self.index_map = self.scalar_space.dofmap.index_map
        self.n_owned = self.index_map.size_local
        self.n_local = self.n_owned + self.index_map.num_ghosts

        n_owned_cells = mesh.topology.index_map(2).size_local
        cell_dofs = self.scalar_space.dofmap.list.array.reshape(-1, 3)
        self.owned_cells = np.ascontiguousarray(cell_dofs[:n_owned_cells], dtype=np.int32)

        # P1 dofs and geometry nodes coincide in practice, but nothing promises it:
        # build the map from the two cell dofmaps and fall back to copies if needed.
        cell_nodes = mesh.geometry.dofmap.array.reshape(-1, 3)
        node_of_dof = np.full(self.n_local, -1, dtype=np.int64)
        node_of_dof[cell_dofs.ravel()] = cell_nodes.ravel()
        if np.any(node_of_dof < 0):
            raise RuntimeError("a P1 dof is attached to no mesh cell")
        self.node_of_dof = node_of_dof
        self.dofs_are_nodes = bool(
            len(mesh.geometry.x) == self.n_local
            and np.array_equal(node_of_dof, np.arange(self.n_local))
        )
        self._x_copy = None if self.dofs_are_nodes else np.empty((self.n_local, 3))

        self._sum_scalar = la.vector(self.index_map, bs=1)
        self._sum_vector = la.vector(self.index_map, bs=3)
        self._sum_tensor = la.vector(self.index_map, bs=9)
        self._edge_pairs = None  # the owned cells' directed edges, for fitted gradients
        # allocated on first use: the quadric fits' moments, the fitted gradients' sums
        self._sum_fit_moments = self._sum_fit = self._sum_continued = None
        self.mass = np.empty(self.n_local)
        self.refresh()

    # -- coordinates -------------------------------------------------------------

    @property
    def x(self) -> np.ndarray:
        """Vertex coordinates (n_local, 3) in dof order (a view of the mesh if possible)."""
        if self.dofs_are_nodes:
            return self.mesh.geometry.x
        self._x_copy[:] = self.mesh.geometry.x[self.node_of_dof]
        return self._x_copy

    def input_indices(self) -> np.ndarray:
        """For each local dof, the index of its vertex in the arrays the mesh was built from."""
        input_index = np.asarray(self.mesh.geometry.input_global_indices, dtype=np.int64)
        return input_index[self.node_of_dof]

    def set_coordinates(self, x: np.ndarray) -> None:
        """Move the vertices to x (n_local, 3, dof order) and refresh the masses."""
        if self.dofs_are_nodes:
            self.mesh.geometry.x[:] = x
        else:
            self.mesh.geometry.x[self.node_of_dof] = x
        self.refresh()

    def refresh(self) -> None:
        """Recompute the lumped vertex masses after the mesh moved (and forget its
        vertex normals)."""
        self._angle_normals = None
        self._position_curvature = None
        self.mass[:] = self._vertex_sum(
            self._sum_scalar, lambda out: geometry.accumulate_lumped_mass(
                self.x, self.owned_cells, out))

    def _vertex_sum(self, vector, accumulate):
        """Zero `vector`, let `accumulate` add owned-cell contributions, sum across ranks."""
        values = vector.array
        values[:] = 0.0
        bs = vector.bs
        accumulate(values if bs == 1 else values.reshape(-1, bs))
        vector.scatter_reverse(la.ScatterMode.add)
        vector.scatter_forward()
        return values if bs == 1 else values.reshape(-1, bs)

    # -- the kernels between time steps -----------------------------------------

    def recover_gradient(self, f: np.ndarray) -> np.ndarray:
        """Lumped L2 projection of grad_S f onto P1^3 at the vertices, (n_local, 3)."""
        f = np.ascontiguousarray(f, dtype=np.float64)
        gradient_sum = self._vertex_sum(
            self._sum_vector, lambda out: geometry.accumulate_scalar_gradient(
                self.x, self.owned_cells, f, out))
        return gradient_sum / self.mass[:, None]

    def recover_vector_gradient(self, field: np.ndarray) -> np.ndarray:
        """Lumped L2 projection of grad_S of a P1^3 field at the vertices, (n_local, 3, 3).

        Row i is the gradient of component i (the layout of accumulate_vector_gradient).
        """
        field = np.ascontiguousarray(field, dtype=np.float64)
        gradient_sum = self._vertex_sum(
            self._sum_tensor, lambda out: geometry.accumulate_vector_gradient(
                self.x, self.owned_cells, field, out))
        return (gradient_sum / self.mass[:, None]).reshape(-1, 3, 3)

    def fitted_vector_gradient(self, field: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """grad_S of a P1^3 field at the vertices from quadratic least-squares fits over
        each vertex's 1-ring, (n_local, 3, 3), row i the gradient of component i, tangent
        to the fitted surface. O(h^2) on any mesh, where the lumped projection
        (recover_vector_gradient) is O(h). `normals` only orient the fits' planes: their
        error is absorbed by the fitted height (solver/mesh/gradient_fit.py)."""
        frames, coefficients, fitted = self.quadratic_fits(field, normals)
        gradients = gradient_fit.chart_gradients(coefficients, frames)
        if self.comm.allreduce(int(np.count_nonzero(~fitted)), op=MPI.SUM):
            gradients = self.continue_fits(frames, coefficients, fitted, gradients)
        return gradients

    def quadratic_fits(self, field: np.ndarray, normals: np.ndarray):
        """The 1-ring fits of fitted_vector_gradient: the frames (n_local, 6), the
        coefficients (n_local, 5, 4) and whether each vertex has a fit (n_local,)."""
        if self._edge_pairs is None:
            self._edge_pairs = gradient_fit.EdgePairs(self.owned_cells, self.n_local)
            self._sum_fit = la.vector(self.index_map, bs=gradient_fit.FIELD_COLUMNS)
            self._sum_continued = la.vector(self.index_map,
                                            bs=gradient_fit.CONTINUATION_COLUMNS)
        field = np.ascontiguousarray(field, dtype=np.float64)
        normals = np.ascontiguousarray(normals, dtype=np.float64)
        frames = geometry.tangent_frames(normals)
        x = self.x
        moments = self._fit_moments(normals)
        field_sums = self._vertex_sum(self._sum_fit, lambda out: gradient_fit.
                                      accumulate_field_sums(x, self._edge_pairs, frames,
                                                            field, out))
        coefficients, fitted = gradient_fit.solve_fits(moments, field_sums)
        return frames, coefficients, fitted

    def _fit_moments(self, normals: np.ndarray) -> np.ndarray:
        """The quadric fits' moments (n_local + ghosts, MOMENT_COLUMNS), summed across
        ranks, in the frames of `normals` (contiguous float64)."""
        if self._sum_fit_moments is None:
            self._sum_fit_moments = la.vector(self.index_map, bs=gradient_fit.MOMENT_COLUMNS)
        return self._vertex_sum(self._sum_fit_moments, lambda out: geometry.
                                accumulate_quadric_fit(self.x, self.owned_cells, normals, out))

    def continue_fits(self, frames, coefficients, fitted, gradients) -> np.ndarray:
        """`gradients` with those of the vertices without a fit replaced by their fitted
        neighbours' continued to them (solver/mesh/gradient_fit.py)."""
        continued = self._vertex_sum(
            self._sum_continued, lambda out: gradient_fit.accumulate_continued_gradients(
                self.x, self._edge_pairs, frames, coefficients, fitted, out))
        gradients = gradients.copy()
        gradient_fit.finish_continued_gradients(gradients, fitted, continued)
        return gradients

    def vertex_normals(self, weighting: str = "angle") -> np.ndarray:
        """Unit vertex normals of the triangulation, weighted by angle or area (a copy).

        The angle-weighted ones are kept until the mesh moves: a step's checks, the next
        step's slide and the normal fit all ask for them on the same mesh.
        """
        if weighting == "angle" and self._angle_normals is not None:
            return self._angle_normals.copy()
        normals = self._vertex_sum(
            self._sum_vector, lambda out: geometry.accumulate_vertex_normals(
                self.x, self.owned_cells, weighting, out)).copy()
        geometry.normalize_rows_inplace(normals)
        if weighting == "angle":
            self._angle_normals = normals.copy()
        return normals

    def mesh_normals(self, source: str) -> np.ndarray:
        """The vertex normals of the triangulation named as in [surface] normals and
        [numerics] normal: "mesh-angle" | "mesh-area" (weighted averages of the triangle
        normals) | "mesh-fit" (fitted_normals)."""
        if source == "mesh-fit":
            return self.fitted_normals()
        if source in ("mesh-angle", "mesh-area"):
            return self.vertex_normals(source.removeprefix("mesh-"))
        raise ValueError(f"not a mesh normal source: {source!r}")

    def normal_drift_deg(self, normals: np.ndarray) -> float:
        """The largest angle (deg) between `normals` and the angle-weighted vertex normals
        of the mesh, over all vertices (global)."""
        cosine = np.clip(np.sum(self.vertex_normals("angle") * normals, axis=1), -1.0, 1.0)
        return self.max_norm(np.degrees(np.arccos(cosine)))

    def ring_average(self, values: np.ndarray) -> np.ndarray:
        """The area-weighted average over each vertex's triangles of the triangle means of
        a vertex field, (n_local,): a low-pass that keeps smooth fields to about O(h^2)
        (L2 orders 1.8 and 1.7 on gmsh spheres, tests/test_roughness.py) and removes the
        grid-scale part."""
        values = np.asarray(values, dtype=np.float64)
        x, cells = self.x, self.owned_cells

        def accumulate(out):
            corners = [x[cells[:, k]] for k in range(3)]
            area = 0.5 * np.linalg.norm(np.cross(corners[1] - corners[0],
                                                 corners[2] - corners[0]), axis=1)
            weighted_mean = values[cells].mean(axis=1) * area / 3.0
            out += np.bincount(cells.ravel(), weights=np.repeat(weighted_mean, 3),
                               minlength=len(out))

        # sum_T |T|/3 mean_T(f) over the vertex's triangles, divided by its lumped mass
        return self._vertex_sum(self._sum_scalar, accumulate) / self.mass

    def fitted_mean_curvature(self, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The mean curvature H = tr B at each vertex of its 1-ring quadric fit through
        the vertex (the height fit of quadratic_fits in the frames of `normals`), and
        whether the vertex has a fit (valence 5 or more), both (n_local,); H is NaN
        where there is none.

        For the graph height(u, w) = a u^2 + b u w + c w^2 + d u + e w over the tangent
        plane, H = ((1 + e^2) 2a - 2 d e b + (1 + d^2) 2c) / (1 + d^2 + e^2)^(3/2) at
        u = w = 0 (unit sphere, outward normals: -2), solved and evaluated per vertex in
        C++ (geometry.fitted_mean_curvatures_from_moments). Exact on a quadric, O(h^2) on
        gmsh's spheres whatever the mesh's irregularity, and, unlike the recovered H,
        it moves with the vertex's own height above its neighbours: a roughness of the
        positions at the grid scale shows in it.
        """
        moments = self._fit_moments(np.ascontiguousarray(normals, dtype=np.float64))
        return geometry.fitted_mean_curvatures_from_moments(moments)

    def grid_scale_curvature(self, normals: np.ndarray, recovered_mean: np.ndarray) -> np.ndarray:
        """The grid-scale part of the fitted mean curvature, H_fit - ring_average(H_fit),
        (n_local,), with H_fit the recovered mean curvature where a vertex has no fit:
        what [numerics] roughness_control adds to the recovered H. On a smooth surface
        it is O(h^2) (tests/test_roughness.py); on a surface rough at the grid scale it is
        the curvature of that roughness, which the recovered H does not see."""
        fitted_mean, fitted = self.fitted_mean_curvature(normals)
        fitted_mean = np.where(fitted, fitted_mean, recovered_mean)
        return fitted_mean - self.ring_average(fitted_mean)

    def position_curvature_vector(self) -> np.ndarray:
        """The mean-curvature vector of the triangulation itself, H nu = Lap_S X, at the
        vertices, (n_local, 3): the P1 Laplace-Beltrami of the positions, mass-lumped,
        (H nu, psi) = -(grad_S X, grad_S psi) (cotangent weights).

        The scheme's curvature is recovered from the gradient of a normal field averaged
        over each vertex's triangles, which does not see a roughness of the positions at
        the grid scale; this one does (it grows with the roughness like its second
        difference), so the two parting measures how rough the surface has become.
        Pointwise it is only O(1) accurate on an irregular mesh (a few per cent in L2 on
        gmsh's meshes). Kept until the mesh moves (a step's checks and measures row both
        ask for it on the same mesh); the array returned is read-only.
        """
        if self._position_curvature is not None:
            return self._position_curvature
        x, cells = self.x, self.owned_cells

        def accumulate(out):
            corners = [x[cells[:, k]] for k in range(3)]
            opposite = [corners[2] - corners[1], corners[0] - corners[2],
                        corners[1] - corners[0]]
            twice_area = np.linalg.norm(np.cross(opposite[2], -opposite[1]), axis=1)
            # the P1 stiffness on a triangle: (grad phi_i . grad phi_j) |T| = e_i . e_j / (4 |T|)
            rows = np.empty((len(cells), 3, 3))
            for i in range(3):
                rows[:, i] = -sum((np.einsum("ij,ij->i", opposite[i], opposite[j])
                                   / (2.0 * twice_area))[:, None] * corners[j]
                                  for j in range(3))
            flat = cells.ravel()
            for component in range(3):
                out[:, component] += np.bincount(flat, weights=rows[:, :, component].ravel(),
                                                 minlength=len(out))

        self._position_curvature = (self._vertex_sum(self._sum_vector, accumulate)
                                    / self.mass[:, None])
        self._position_curvature.flags.writeable = False
        return self._position_curvature

    def fitted_normals(self, passes: int = 2) -> np.ndarray:
        """Vertex normals from a quadric fit over each vertex's 1-ring, O(h^2) accurate.

        Starts from the angle-weighted normals; each pass sums the least-squares moments
        of the owned cells across ranks and solves per vertex (fluidsurf.geometry).
        """
        normals = self.vertex_normals("angle")
        for _ in range(passes):
            moments = self._fit_moments(normals)
            normals = np.ascontiguousarray(geometry.fitted_normals_from_moments(normals, moments))
        return normals

    def curvature(self, normals: np.ndarray) -> geometry.Curvature:
        """Shape operator, H, K and ||B||^2 at the vertices from the vertex normal field."""
        normals = np.ascontiguousarray(normals, dtype=np.float64)
        gradient_sum = self._vertex_sum(
            self._sum_tensor, lambda out: geometry.accumulate_vector_gradient(
                self.x, self.owned_cells, normals, out))
        return geometry.curvature_from_gradient(normals, gradient_sum, self.mass)

    def move_vertices(self, normal_velocity: np.ndarray, normals: np.ndarray, tau: float,
                      mesh_velocity: np.ndarray | None = None):
        """X <- X + tau V nu (+ tau w, the tangential slide of the ALE motion), written into
        the mesh geometry, then masses refreshed (once)."""
        moved = self.mesh.geometry.x if self.dofs_are_nodes else self.x.copy()
        geometry.move_vertices_inplace(moved, normal_velocity, normals, tau)
        if mesh_velocity is not None:
            geometry.move_vertices_tangentially_inplace(
                moved, np.ascontiguousarray(mesh_velocity, dtype=np.float64), tau)
        if not self.dofs_are_nodes:
            self.mesh.geometry.x[self.node_of_dof] = moved
        self.refresh()

    def update_normals_inplace(self, normals: np.ndarray, normal_velocity: np.ndarray,
                               tau: float, shape_operator: np.ndarray | None = None,
                               mesh_velocity: np.ndarray | None = None) -> None:
        """nu <- normalise(nu - tau grad_S V), grad_S V recovered on the current mesh; with
        a mesh_velocity w (and the shape operator B, n_local x 9) the update of vertices
        that also slide, nu <- normalise(nu - tau (grad_S V + B w))."""
        normal_velocity = np.ascontiguousarray(normal_velocity, dtype=np.float64)
        gradient_sum = self._vertex_sum(
            self._sum_vector, lambda out: geometry.accumulate_scalar_gradient(
                self.x, self.owned_cells, normal_velocity, out))
        if mesh_velocity is None:
            geometry.update_normals_inplace(normals, gradient_sum, self.mass, tau)
        else:
            geometry.update_normals_ale_inplace(normals, gradient_sum, self.mass,
                                                shape_operator, mesh_velocity, tau)

    # -- global measures -----------------------------------------------------------

    def report(self) -> MeshReport:
        """Vertices, cells, edges, area, volume, h_max, h_mean, min quality (global)."""
        local = geometry.measure_mesh(self.x, self.owned_cells)
        topology = self.mesh.topology
        topology.create_entities(1)
        sums = self.comm.allreduce(
            np.array([local.area, local.volume, local.edge_length_sum, local.edge_count]),
            op=MPI.SUM)
        h_max = self.comm.allreduce(local.edge_length_max, op=MPI.MAX)
        quality = local.min_quality if local.n_cells else np.inf
        min_quality = self.comm.allreduce(quality, op=MPI.MIN)
        return MeshReport(
            vertices=topology.index_map(0).size_global,
            cells=topology.index_map(2).size_global,
            edges=topology.index_map(1).size_global,
            area=float(sums[0]), volume=float(sums[1]),
            h_max=float(h_max), h_mean=float(sums[2] / sums[3]),
            min_quality=float(min_quality))

    def area_and_volume(self) -> tuple[float, float]:
        """Area and enclosed volume of the surface (global; one reduction, per step)."""
        local = geometry.measure_mesh(self.x, self.owned_cells)
        area, volume = self.comm.allreduce(np.array([local.area, local.volume]), op=MPI.SUM)
        return float(area), float(volume)

    def l2_norm(self, values: np.ndarray) -> float:
        """Mass-lumped L2 norm sqrt(sum_i m_i |values_i|^2) over the owned vertices."""
        values = np.asarray(values)[: self.n_owned]
        squares = values**2 if values.ndim == 1 else np.sum(values**2, axis=1)
        return float(np.sqrt(self.comm.allreduce(
            float(np.dot(self.mass[: self.n_owned], squares)), op=MPI.SUM)))

    def max_norm(self, values: np.ndarray) -> float:
        """max_i |values_i| over all vertices (global)."""
        values = np.asarray(values)[: self.n_owned]
        magnitude = np.abs(values) if values.ndim == 1 else np.linalg.norm(values, axis=1)
        local = float(magnitude.max()) if len(magnitude) else 0.0
        return float(self.comm.allreduce(local, op=MPI.MAX))

    def integrate(self, values: np.ndarray) -> float:
        """Mass-lumped integral sum_i m_i values_i of a vertex field (global)."""
        return float(self.comm.allreduce(
            float(np.dot(self.mass[: self.n_owned], np.asarray(values)[: self.n_owned])),
            op=MPI.SUM))
