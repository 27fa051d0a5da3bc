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

import dataclasses
import math

import numpy as np
from mpi4py import MPI

from fluidsurf import geometry
from fluidsurf.solver.surface_report import gather_vertex_data
from fluidsurf.solver.surfaces import describe_self_intersections


@dataclasses.dataclass(frozen=True)
class Checks:
    """Thresholds of the surface checks (`[checks]`), from measured runs.

    Attributes:
        enabled: false turns every check off (the non-finite values too), e.g. to look at
            a run past its breakdown.
        min_quality: the smallest triangle quality q = 4 sqrt(3) |T| / sum l^2 allowed
            (1 = equilateral; `fluidsurf surface` reports the same minimum). 0 turns it off.
        max_normal_drift_deg: the largest angle allowed between the normal field of the
            scheme and the angle-weighted vertex normal of the mesh (`normal_drift_deg`).
        max_area_error: the largest |A - A0| / A0 allowed where the area is held (a
            pressure on an evolving surface, or the area penalty).
        max_volume_error: the largest |Vol - Vol0| / Vol0 allowed with [model] volume =
            "multiplier" or "penalty".
        max_curvature_mismatch: the largest ||Lap_S X - H nu|| / ||H|| allowed
            (`curvature_mismatch`, measures.csv): the triangulation's own curvature
            vector against the scheme's recovered curvature. Their parting is a
            roughness of the positions at the grid scale that the recovered curvature,
            and so the bending energy, does not see; once it is O(1) the bending energy
            no longer describes the surface (it falls below the least energy of any
            closed surface of the genus). 0 turns it off.
        warn_fraction: one warning per check once a value passes warn_fraction x a
            maximum, or a minimum / warn_fraction (1: no warnings).
        self_intersection: at every output step (`check_measures`), fail if two
            triangles that are not neighbours intersect: a fold through the surface, which
            the per-cell checks cannot see (a vertex pushed through the opposite side
            keeps its triangles' quality and orientation). Gathered on rank 0, checked by
            CGAL; measured 2026-12-18 on one process (2 shared cores): the search alone
            3.8 / 15 / 77 ms on gmsh spheres at h = 0.1 / 0.05 / 0.025 (3,086 / 12,096 /
            47,852 cells); on perturbed_sphere at the paper's h = 4.68e-2 (13,808 cells)
            gather and search 18 ms against 0.075 s per step, i.e. 2.4 % of the run
            with output.every = 10 (24 % at every = 1). false turns it off.

    Inverted triangles (a cell whose unit normal has a negative dot product with its
    normal at the previous step) and non-finite x, V, v, p are always failures.

    Why these values, measured 2026-12-18 with `OPENBLAS_NUM_THREADS=1 fluidsurf run
    SCENE --out DIR --overwrite --quiet --set surface.h=H --set time.t_end=T --set
    output.every=1 --set checks.enabled=false [--set ...]` (every step's measures.csv
    row; converged preset, normal-only mesh motion, unless said; q = minimum quality,
    drift in degrees):

    healthy runs                                        min q   max drift  area / volume
    perturbed_sphere h = 0.1, t = 5 (t = 40: the same)  0.420   3.9        6.3e-5 / -
    perturbed_sphere h = 0.15, t = 5                    0.604   8.9        6.3e-5 / -
    perturbed_sphere h = 0.2, t = 5                     0.491   11.5       5.9e-5 / -
    killing h = 0.1 / 0.15, t = 5                       0.480   0.93 / 1.0 6.9e-7 / -
    torus_evolving h = 4.68e-2, t = 1                   0.223   4.5        4.2e-6 / -
    torus_evolving h = 0.1, t = 1                       0.22    11.7       -
    no_flow h = 0.1, t = 5 (area by the penalty alone)  0.445   3.8        4.3e-2 / -
    volume_constraint h = 0.15, t = 10, "penalty"       0.672   10.1       1.7e-4 / 5.3e-2
    spontaneous_curvature / no_bending h = 0.1          0.411 / 0.480  3.9 / 1.0

    broken runs                                  first past the default    then
    perturbed_sphere h = 0.1, preset "paper"     drift 22.6 at t = 0.485   q < 0.1 at t = 1.0,
                                                 (14.2 at t = 0.466)       area +10 % at 1.3,
                                                                           +3800 % at t = 4
    the same at h = 4.68e-2 (the paper's h)      drift 21.3 at t = 0.936   sigma_S grows from
                                                                           t = 0.9, q < 0.1 at
                                                                           1.42, area 11x at 3
    perturbed_sphere h = 0.1, tau = 0.05         q 0.097 at t = 0.5        q 0.073 at t = 1.25
                                                 (0.117 at t = 0.45)       (drift <= 10.4)
    torus_evolving h = 0.1, t = 4                drift 20.1 at t = 1.333   q < 0.1 at 1.79,
                                                                           1e-4 at t = 3
    perturbed_sphere h = 0.2, t = 40             drift > 20 at t = 14.5    q < 0.3 at 15.7,
                                                                           KSP fails at 22.1

    The curvature mismatch ||Lap_S X - H nu|| / ||H|| (measured 2026-12-18, the same
    way, converged preset; docs/mesh_motion.md, "Grid-scale wrinkling"): 0.05-0.09 on
    gmsh's meshes at t = 0, the cotangent curvature's own error. Healthy runs:
    perturbed_sphere h = 0.1 0.28 at t = 4 and 0.45 at t = 40 (slowly growing; the
    quality stays 0.434), h = 0.15, tau = 0.01 0.20 at t = 1; torus_evolving h = 4.68e-2
    0.21 at t = 4; killing h = 0.1 about 0.07 at t = 10. Wrinkling runs, whose shapes are
    lost (the bending energy falls below the least of their genus): volume_constraint
    (h = 0.1, without its roughness control) 0.27 at t = 4, 0.58 at t = 6, 1 at t = 7.4;
    torus_evolving at h = 0.1 0.46 at t = 3.1, 0.72 at t = 4.7, 1 at t = 5.8;
    oblate_vesicle 0.52 at t = 8.2, 0.87 at t = 9.4, 1 at t = 9.8; the paper preset's
    breakdown passes 0.7 at t = 0.37, before its drift. max_curvature_mismatch = 1 stops
    them where the energy no longer describes the surface, and warns at 0.7.

    So min_quality = 0.1 (below the 0.3 a good run keeps; the healthy runs stay above
    0.41, the torus at t = 1 at 0.22: q = 0.1 is a sliver with a 5 degree angle)
    stops the large step, and max_normal_drift_deg = 20 (healthy: below 9 at h <= 0.15,
    11.7 for the torus at h = 0.1 and t = 1) stops the paper preset where its sigma_S
    starts to grow again, well before its area runs away, and the torus where its
    triangles start to collapse. The area and volume thresholds are backstops above
    what a penalty holds (4.3e-2 and 5.3e-2; the multipliers and the area correction
    hold 1e-5). With warn_fraction = 0.7 the warnings come at drift 14 (paper preset
    t = 0.47, torus t = 1.09) and q = 0.143 (tau = 0.05: step 9, t = 0.45).
    """

    enabled: bool = True
    min_quality: float = 0.1
    max_normal_drift_deg: float = 20.0
    max_area_error: float = 0.1
    max_volume_error: float = 0.1
    max_curvature_mismatch: float = 1.0
    warn_fraction: float = 0.7
    self_intersection: bool = True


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


def _failure(message: str):
    from fluidsurf.solver.simulation import SimulationFailure  # simulation imports the scene

    return SimulationFailure(message)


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
            "p" in simulation.fields or bool(simulation.numerics["area_penalty"]))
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
        raise _failure(f"{self._where()}: {what}")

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
