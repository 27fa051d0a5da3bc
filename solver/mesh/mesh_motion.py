"""The tangential mesh velocity of mesh_motion = "ale": which way the vertices slide.

The physics fixes only the normal motion V nu of the surface; the vertices may also move
tangentially with any w, provided the equations carry the ALE terms (forms/). With the
normal motion alone the triangles follow the surface's stretching until they collapse.
After the normal move to targets Y0 = X + tau V nu, the vertices slide within the
tangent planes of the mesh's vertex normals, Y = Y0 + tau w, so that

    sum_T int_T |grad_T Y|^2 + (relaxation_rate * tau) sum_T int_Q |grad_Q Y|^2

is least: the Dirichlet energy of the step's map on the current mesh (the tangential
condition of Barrett, Garcke and Nuernberg's parametric scheme: each step's map as
conformal as the normal motion allows) plus, measured on an equilateral reference Q for
every triangle, an energy that is least on equilateral triangles of any size and pulls
the mesh towards them at `relaxation_rate` (the first term alone lets a mesh at rest
drift). Per step this is one symmetric positive definite system of two unknowns per
vertex, assembled from the C++ element systems
(fluidsurf.geometry.tangential_motion_element_systems) and solved by PETSc CG.
docs/mesh_motion.md derives the ALE terms and reports the measurements.

Any w is admissible (the ALE terms use the same w), but the system is solved tightly,
so that runs on any number of ranks, and restarted runs, agree; a failed solve raises,
naming the cause.
"""

from __future__ import annotations

import numpy as np
from dolfinx import la
from petsc4py import PETSc

from fluidsurf import geometry
from fluidsurf.solver.errors import SolverFailure
from fluidsurf.solver.linear.petsc_capi import coo_matrix, set_coo_values


class TangentialMeshMotion:
    """w from the least energy of the step's map (module docstring).

    Args:
        vertex_geometry: the VertexGeometry of the surface mesh (solver/mesh/vertex_geometry.py).
        relaxation_rate: the rate (per unit time) of the pull towards equilateral
            triangles; a step's weight of that energy is relaxation_rate * tau.
        rtol: relative residual of the CG solve. The scheme is consistent with any w,
            but a loose solve would make runs on different numbers of ranks, or a
            restarted run, differ by its error.
    """

    def __init__(self, vertex_geometry, relaxation_rate: float, rtol: float = 1e-10):
        self.geometry = vertex_geometry
        self.relaxation_rate = relaxation_rate
        comm = vertex_geometry.comm
        cells = vertex_geometry.owned_cells
        index_map = vertex_geometry.index_map
        global_vertex = np.asarray(index_map.local_to_global(
            np.arange(vertex_geometry.n_local, dtype=np.int32)), dtype=np.int64)
        # Unknown 2 k + alpha: tangent coordinate alpha of vertex k (global numbering).
        local_unknowns = (2 * cells[:, :, None] + np.arange(2)).reshape(-1, 6)
        global_unknowns = (2 * global_vertex[cells][:, :, None] + np.arange(2)).reshape(-1, 6)
        self._local_unknowns = local_unknowns.astype(np.intp)
        rows = np.repeat(global_unknowns, 6, axis=1).ravel()
        columns = np.tile(global_unknowns, (1, 6)).ravel()
        owned = 2 * vertex_geometry.n_owned
        self.matrix = coo_matrix(comm, ((owned, None), (owned, None)), rows, columns)
        self.matrix.setBlockSize(2)
        self._element_matrices = np.zeros((len(cells), 36))
        self._element_rhs = np.zeros((len(cells), 6))

        self._rhs_sum = la.vector(index_map, bs=2)
        self._solution = la.vector(index_map, bs=2)
        self.rhs = self.matrix.createVecRight()
        self.coordinates = self.matrix.createVecRight()
        self.ksp = PETSc.KSP().create(comm)
        self.ksp.setOptionsPrefix("mesh_motion_")
        self.ksp.setType(PETSc.KSP.Type.CG)
        # Block Jacobi (one block a rank) with incomplete Cholesky of fill level 2: the
        # system is SPD like a vector Laplacian; docs/performance.md has the measured
        # alternatives (GAMG's Chebyshev smoother made CG report an indefinite
        # preconditioner on it).
        self.ksp.getPC().setType(PETSc.PC.Type.BJACOBI)
        options = PETSc.Options()
        options.setValue("mesh_motion_sub_pc_type", "icc")
        options.setValue("mesh_motion_sub_pc_factor_levels", 2)
        self.ksp.setTolerances(rtol=rtol, atol=0.0, max_it=500)
        self.ksp.setInitialGuessNonzero(True)
        self.ksp.setFromOptions()
        self.ksp.setOperators(self.matrix)
        self.iterations = 0  # CG iterations of the last solve
        self._last_tau = None

    def velocity(self, targets: np.ndarray, tau: float) -> np.ndarray:
        """w (n_local, 3): the tangential slide from `targets` (the normally moved
        vertices, n_local x 3) divided by tau, tangential to the mesh's vertex normals."""
        vertex_geometry = self.geometry
        x = vertex_geometry.x
        normals = vertex_geometry.vertex_normals("angle")
        frames = geometry.tangent_frames(normals)
        geometry.tangential_motion_element_systems(
            x, vertex_geometry.owned_cells, frames, np.ascontiguousarray(targets),
            self.relaxation_rate * tau, self._element_matrices, self._element_rhs)
        set_coo_values(self.matrix, self._element_matrices.ravel())
        self.matrix.assemble()
        rhs = self._rhs_sum.array
        rhs[:] = np.bincount(self._local_unknowns.ravel(), self._element_rhs.ravel(),
                             minlength=len(rhs))
        self._rhs_sum.scatter_reverse(la.ScatterMode.add)
        owned = 2 * vertex_geometry.n_owned
        self.rhs.array[:] = rhs[:owned]
        # The last step's slide, rescaled to this step's tau, starts CG.
        scale = 0.0 if self._last_tau is None else tau / self._last_tau
        self.coordinates.array[:] = scale * self._solution.array[:owned]
        self.ksp.solve(self.rhs, self.coordinates)
        reason = self.ksp.getConvergedReason()
        if reason < 0:
            raise SolverFailure(f"the tangential mesh motion's CG did not converge (reason "
                                f"{reason}) after {self.ksp.getIterationNumber()} iterations")
        self.iterations = self.ksp.getIterationNumber()
        self._last_tau = tau
        solution = self._solution.array
        solution[:owned] = self.coordinates.array
        self._solution.scatter_forward()
        if not np.all(np.isfinite(solution)):
            raise SolverFailure("the tangential mesh motion is not finite")
        a = solution.reshape(-1, 2)
        slide = a[:, :1] * frames[:, :3] + a[:, 1:] * frames[:, 3:]
        # A slide within the tangent planes of a curved surface changes the enclosed
        # volume at second order in its length; an offset along the normals by the
        # same amount everywhere gives it back, so that the slide leaves the volume
        # (and so a volume constraint) as the normal motion made it.
        _, targets_volume = self._global_area_and_volume(targets)
        area, slid_volume = self._global_area_and_volume(targets + slide)
        offset = (targets_volume - slid_volume) / area
        return (slide + offset * normals) / tau

    def guess_state(self) -> tuple[np.ndarray, float]:
        """The last slide (n_local x 2, in the tangent frames) and its tau, with which
        the next solve starts (nan before the first): a restart's state keeps them."""
        slide = self._solution.array.reshape(-1, 2)
        return slide, (float("nan") if self._last_tau is None else self._last_tau)

    def restore_guess(self, slide: np.ndarray, tau: float) -> None:
        """Start the next solve as the run that wrote guess_state() would have."""
        self._solution.array[:] = np.asarray(slide, dtype=float).ravel()
        self._last_tau = None if tau != tau else tau

    def _global_area_and_volume(self, x: np.ndarray) -> tuple[float, float]:
        local = geometry.measure_mesh(x, self.geometry.owned_cells)
        area, volume = self.geometry.comm.allreduce(np.array([local.area, local.volume]))
        return float(area), float(volume)
