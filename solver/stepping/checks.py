"""Checks of the surface after every step: a broken surface is never a result.

A step can succeed (the linear solve converges, every value is finite) on a surface
that is no longer a usable discretisation: triangles collapse, the normal field the
scheme evolves turns away from the mesh's own, a triangle turns over, the area or
the volume that is supposed to be held runs away. `SurfaceChecker.check()`, called by
`run_scene` after every step and before the state is recorded, measures these with a
few vertex and cell array operations and one pair of reductions, and raises
`SimulationFailure` with the step, the time, the check, the value and the threshold
when a threshold of the scene's `[checks]` section is crossed. Every rank takes the
same decision (the values are reduced before deciding). Coming within `warn_fraction`
of a threshold gives one warning per check, printed by rank 0 like the progress lines
(`fluidsurf: warning: step ...`, also with --quiet) and kept in provenance.json.
`check_measures(row)`, called at every output step before the row is written, also
looks for triangles that intersect each other (the whole surface gathered on rank 0,
CGAL through the C++ `self_intersections`; the decision broadcast).
"""

from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI

from fluidsurf import geometry
from fluidsurf.solver.errors import SimulationFailure
from fluidsurf.solver.mesh.surface_report import gather_vertex_data
from fluidsurf.solver.mesh.surfaces import describe_self_intersections
from fluidsurf.solver.scene.scene import Checks


def curvature_mismatch(simulation) -> float:
    """||Lap_S X - H nu|| / ||H|| (mass-lumped L2, global): how far the triangulation's own
    curvature vector (VertexGeometry.position_curvature_vector) has parted from the
    scheme's recovered H and normal. A few per cent on a smooth gmsh mesh; it grows
    without bound when the positions wrinkle at the grid scale, which the recovered
    curvature, and so the bending energy, does not see."""
    vertex_geometry = simulation.geometry
    H = simulation.recovered_mean_curvature  # without [numerics] roughness_control's part
    difference = vertex_geometry.position_curvature_vector() - H[:, None] * simulation.normals
    scale = vertex_geometry.l2_norm(H)
    return vertex_geometry.l2_norm(difference) / scale if scale > 0 else 0.0


def cell_normals(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(x1 - x0) x (x2 - x0) per cell, (n_cells, 3): twice the area times the unit normal.

    Not normalised: the sign of a dot product, all the inversion check needs, is the
    same (a collapsed cell gives 0, which the quality check catches).
    """
    x0 = x[cells[:, 0]]
    e1, e2 = x[cells[:, 1]] - x0, x[cells[:, 2]] - x0
    normals = np.empty_like(e1)
    normals[:, 0] = e1[:, 1] * e2[:, 2] - e1[:, 2] * e2[:, 1]
    normals[:, 1] = e1[:, 2] * e2[:, 0] - e1[:, 0] * e2[:, 2]
    normals[:, 2] = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    return normals


class SurfaceChecker:
    """The checks of `checks` on one simulation; `check()` after every step (collective).

    The area check applies where the area is held (an evolving surface with a pressure,
    or the area penalty), the volume check with [model] volume != "free", the quality,
    drift and inversion checks on an evolving surface (a fixed one is checked once).
    """

    def __init__(self, checks: Checks, simulation):
        self.checks = checks
        self.simulation = simulation
        self.comm = simulation.comm
        scene = simulation.scene
        self.evolving = scene.model.surface == "evolving"
        self.area_held = self.evolving and (
            "p" in simulation.fields or bool(simulation.numerics.area_penalty))
        self.volume_held = scene.model.volume != "free"
        self.warned: set[str] = set()
        self.warnings: list[str] = []
        self._previous_normals = None  # the owned cells' normals at the last call
        self._flipped_local = np.empty(0, dtype=np.int64)
        self._geometry_checked = False
        self._intersections_checked = False

    # -- the values ------------------------------------------------------------------

    def measure(self) -> dict:
        """The checked values of the current state (global, the same on every rank).

        min_quality, normal_drift_deg, area_error, volume_error (relative) and inverted
        (the number of cells turned over since the last call).
        """
        simulation = self.simulation
        vertex_geometry = simulation.geometry
        x, cells = vertex_geometry.x, vertex_geometry.owned_cells
        mesh = geometry.measure_mesh(x, cells)
        normals = cell_normals(x, cells)
        self._flipped_local = np.empty(0, dtype=np.int64)
        if self._previous_normals is not None:
            self._flipped_local = np.flatnonzero(
                np.einsum("ij,ij->i", normals, self._previous_normals) < 0)
        inverted = len(self._flipped_local)
        self._previous_normals = normals
        drift = vertex_geometry.normal_drift_deg(simulation.normals)  # global already
        quality = mesh.min_quality if mesh.n_cells else np.inf
        sums = np.array([mesh.area, mesh.volume, inverted], dtype=float)
        largest = np.array([-quality, drift])
        self.comm.Allreduce(MPI.IN_PLACE, sums, op=MPI.SUM)
        self.comm.Allreduce(MPI.IN_PLACE, largest, op=MPI.MAX)
        area0 = simulation.parameters.A0.value
        volume0 = simulation.parameters.volume0.value
        return {"min_quality": float(-largest[0]), "normal_drift_deg": float(largest[1]),
                "area_error": abs(sums[0] - area0) / area0,
                "volume_error": abs(sums[1] - volume0) / abs(volume0),
                "inverted": int(sums[2]),
                "curvature_mismatch": curvature_mismatch(simulation)}

    # -- the decision ----------------------------------------------------------------

    def check(self) -> dict:
        """Measure and decide: raise SimulationFailure past a threshold, warn near one.

        Returns the measured values ({} when the checks are off).
        """
        checks = self.checks
        if not checks.enabled:
            return {}
        nonfinite = self._count_nonfinite()  # first: the geometry kernels may refuse NaN
        if nonfinite:
            self._fail(f"{nonfinite} non-finite value(s) in x, V, v, p or the normals")
        if not self.evolving and self._geometry_checked:
            return {"nonfinite": 0}  # a fixed surface does not change
        values = {**self.measure(), "nonfinite": 0}
        self._geometry_checked = True
        if values["inverted"]:
            where = self._inverted_cell()
            self._fail(f"{values['inverted']} triangle(s) turned over since the last step "
                       f"(one at {where})")
        fraction = checks.warn_fraction
        self._minimum("min_quality", "minimum triangle quality", values["min_quality"],
                      checks.min_quality, fraction)
        self._maximum("max_normal_drift_deg", "normal drift", values["normal_drift_deg"],
                      checks.max_normal_drift_deg, fraction, unit=" deg")
        if self.area_held:
            self._maximum("max_area_error", "relative area error |A - A0|/A0",
                          values["area_error"], checks.max_area_error, fraction)
        if checks.max_curvature_mismatch > 0:
            self._maximum("max_curvature_mismatch", "curvature mismatch ||Lap_S X - H nu|| / "
                          "||H|| (grid-scale roughness)", values["curvature_mismatch"],
                          checks.max_curvature_mismatch, fraction)
        if self.volume_held:
            self._maximum("max_volume_error", "relative volume error |Vol - Vol0|/Vol0",
                          values["volume_error"], checks.max_volume_error, fraction)
        return values

    def check_measures(self, row: dict) -> None:
        """At an output step (collective): a measures row with non-finite energies or area
        is a failure, and so is a surface whose triangles intersect each other
        ([checks] self_intersection; a fixed surface is checked once)."""
        if not self.checks.enabled:
            return
        if not all(math.isfinite(row[k]) for k in ("E_N", "E_T", "area")):
            self._fail("non-finite measures (E_N, E_T or the area)")
        if self.checks.self_intersection and (self.evolving or not self._intersections_checked):
            found = self._self_intersections()
            self._intersections_checked = True
            if found:
                self._fail(f"the surface intersects itself: {found} ([checks] "
                           "self_intersection = true)")

    def _self_intersections(self) -> str | None:
        """The self-intersections of the whole current surface, described (the same on
        every rank), or None: gathered and searched on rank 0, the answer broadcast."""
        gathered = gather_vertex_data(self.simulation.surface, {})
        found = None
        if self.comm.rank == 0:
            x, cells, _ = gathered
            try:
                found = describe_self_intersections(geometry.self_intersections(x, cells),
                                                    name_cells=False)
            except ValueError as error:  # e.g. a non-finite vertex: still one decision
                found = f"the self-intersection search failed ({error})"
        return self.comm.bcast(found, root=0)

    def _where(self) -> str:
        simulation = self.simulation
        return f"step {simulation.step_index} (t = {simulation.t:.6g})"

    def _fail(self, what: str):
        raise SimulationFailure(f"{self._where()}: {what}")

    def _warn(self, key: str, message: str):
        if key in self.warned:
            return
        self.warned.add(key)
        self.warnings.append(message)
        if self.comm.rank == 0:
            print(f"fluidsurf: warning: {message}", flush=True)

    def _minimum(self, key, name, value, threshold, fraction):
        if value < threshold:
            self._fail(f"{name} {value:.3g} below [checks] {key} = {threshold:g}")
        if threshold > 0 and value < threshold / fraction:
            self._warn(key, f"{self._where()}: {name} {value:.3g} is near [checks] {key} = "
                            f"{threshold:g} (warning below {threshold / fraction:.3g})")

    def _maximum(self, key, name, value, threshold, fraction, unit=""):
        if value > threshold:
            self._fail(f"{name} {value:.3g}{unit} above [checks] {key} = {threshold:g}")
        if value > threshold * fraction:
            self._warn(key, f"{self._where()}: {name} {value:.3g}{unit} is near [checks] {key} "
                            f"= {threshold:g} (warning above {threshold * fraction:.3g})")

    # -- helpers ---------------------------------------------------------------------

    def _count_nonfinite(self) -> int:
        """Non-finite entries of x, V, v, p and the normals (global)."""
        simulation = self.simulation
        n = simulation.geometry.n_local
        local = sum(int(np.count_nonzero(~np.isfinite(values))) for values in (
            simulation.geometry.x, simulation.V.x.array[:n], simulation.v.x.array[: 3 * n],
            simulation.p.x.array[:n], simulation.normals))
        return int(self.comm.allreduce(local, op=MPI.SUM))

    def _inverted_cell(self) -> str:
        """The centroid of one turned-over cell (of the lowest rank that has one)."""
        vertex_geometry = self.simulation.geometry
        x, cells = vertex_geometry.x, vertex_geometry.owned_cells
        flipped = self._flipped_local
        rank = self.comm.allreduce(self.comm.rank if len(flipped) else self.comm.size,
                                   op=MPI.MIN)
        centroid = x[cells[flipped[0]]].mean(axis=0) if self.comm.rank == rank else None
        centroid = self.comm.bcast(centroid, root=rank)
        return "(" + ", ".join(f"{c:.4g}" for c in centroid) + ")"
