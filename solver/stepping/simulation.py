"""The time loop of the paper's scheme (Section 3.1, steps 1-5) for one scene.

Per step m:
  1-3. geometry (C++, solver/mesh/vertex_geometry.py): X^m = X^(m-1) + tau V^(m-1) nu^(m-1);
       nu^m = normalise(nu^(m-1) - tau grad_S V^(m-1)) ("evolved") or the vertex normals
       of S^m ("mesh-angle", "mesh-area", "mesh-fit"); B, H, K, ||B||^2 at the vertices
       of S^m from nu^m.
  4.   assemble the monolithic block system in (V, v*, p[, H*]) into the matrix and
       vector allocated once, solve it (solver/linear/linear_solver.py), check the solve.
  5.   v^m = v* - tau grad_S p^m, recovered at the vertices.
Measures every `output.every` steps, output as described in solver/output/run_output.py.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time

import numpy as np
import ufl
from dolfinx import fem, la
from dolfinx.cpp.fem.petsc import create_vector_block
from dolfinx.cpp.la.petsc import get_local_vectors, scatter_local_vectors
from dolfinx.fem.petsc import assemble_matrix_block, create_matrix_block
from mpi4py import MPI
from petsc4py import PETSc

from fluidsurf.forms import common
from fluidsurf.forms.curvature import implicit_curvature_row
from fluidsurf.forms.measures import measure_forms
from fluidsurf.forms.normal_velocity import energy_force, normal_velocity_row
from fluidsurf.forms.pressure import pressure_row
from fluidsurf.forms.tangential_velocity import tangential_velocity_row
from fluidsurf.forms.volume import volume_penalty_force, volume_variation_form
from fluidsurf.solver.assembly.cell_assembly import (FastAssemblyUnsupported,
                                                     InterleavedCellAssembler)
from fluidsurf.solver.errors import SimulationFailure, SolverFailure
from fluidsurf.solver.linear.linear_solver import MonolithicSolver, VertexInterleaving
from fluidsurf.solver.mesh.mesh_motion import TangentialMeshMotion
from fluidsurf.solver.mesh.surfaces import Surface, create_surface
from fluidsurf.solver.scene.scene import ResolvedNumerics, Scene
from fluidsurf.solver.stepping.time_step import StepSizeController

#: C compiler flags for FFCx's kernels (dolfinx's default: -O2): vectorised kernels, and
#: sums reassociated (-fassociative-math and the flags it needs) so that the compiler
#: vectorises the kernels' reductions too; the kernels are most of the assembly's cost
#: (docs/performance.md, "The step at the paper's resolution"). Reassociation
#: changes results at round-off only; NaN and infinity keep their meaning (no
#: -ffinite-math-only) and denormals theirs (no -ffast-math, whose flush-to-zero start-up
#: code would change the whole process's arithmetic). The flags are part of FFCx's
#: cache key, so a cache shared between machines keeps one build per flag set.
KERNEL_COMPILE_FLAGS = ["-O3", "-march=native", "-g0", "-fassociative-math", "-fno-signed-zeros",
                        "-fno-trapping-math", "-fno-math-errno"]


def compile_form(form: ufl.Form) -> fem.FormMetaClass:
    """A dolfinx form whose kernel is built with KERNEL_COMPILE_FLAGS."""
    return fem.form(form, jit_params={"cffi_extra_compile_args": KERNEL_COMPILE_FLAGS})


#: Rigid modes whose normal part (lumped L2 norm) is below this fraction of the largest are
#: left out of the rigid-mode projection (_remove_rigid_modes): on a sphere with radial
#: normals, or a surface of revolution with exact normals, a rotation about an axis moves
#: no vertex along its normal, and its column X_i x nu_i is round-off.
RIGID_MODE_CUTOFF = 1e-10


def rigid_mode_coefficients(gram: np.ndarray, net: np.ndarray) -> np.ndarray:
    """c with gram c = net, on the modes above RIGID_MODE_CUTOFF (0 on the others).

    gram = sum_i m_i r_i r_i^T (6 x 6), net = sum_i r_i F_i. The modes are scaled to unit
    norm first, so a rotation that moves the vertices little along their normals (a
    near-sphere) is resolved as well as a translation; a least-squares solve takes the
    case of modes that coincide.
    """
    scale = np.sqrt(np.maximum(np.diag(gram), 0.0))
    keep = scale > RIGID_MODE_CUTOFF * scale.max()
    coefficients = np.zeros(len(net))
    if np.any(keep):
        kept = scale[keep]
        scaled = gram[np.ix_(keep, keep)] / np.outer(kept, kept)
        coefficients[keep] = np.linalg.lstsq(scaled, net[keep] / kept, rcond=1e-12)[0] / kept
    return coefficients


def initial_tangential_velocity(scene: Scene, x: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """v(t=0) at the vertices, projected onto the tangent planes of the normal field."""
    initial = scene.initial
    if initial.velocity == "zero":
        return np.zeros_like(x)
    if initial.velocity == "killing":
        axis = np.asarray(initial.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        velocity = initial.angular_velocity * np.cross(axis, x)
    else:  # formulas checked when the scene was read, evaluated without eval
        velocity = np.column_stack([formula.evaluate(x[:, 0], x[:, 1], x[:, 2])
                                    for formula in initial.formulas()])
    return velocity - np.sum(velocity * normals, axis=1)[:, None] * normals


@dataclasses.dataclass
class StepTimes:
    geometry: float = 0.0
    assembly: float = 0.0
    solve: float = 0.0
    output: float = 0.0


class Simulation:
    """State, forms and solver of one scene; `step()` advances by tau.

    cell_assembly: assemble the matrix straight into the interleaved matrix from one C++
        cell loop (solver/assembly/cell_assembly.py; in parallel through PETSc's COO assembly);
        False uses dolfinx's block assembly and a copy (the two agree to rounding,
        tests/test_cell_assembly.py).
    """

    def __init__(self, scene: Scene, comm: MPI.Comm = MPI.COMM_WORLD,
                 surface: Surface | None = None, cell_assembly: bool = True):
        self.scene = scene
        self.comm = comm
        self.cell_assembly = cell_assembly
        self.numerics: ResolvedNumerics = scene.resolved_numerics()
        self.rigid_mode_projection = bool(self.numerics.rigid_mode_projection)
        self.surface = surface or create_surface(scene.surface, comm)
        self.geometry = self.surface.vertex_geometry
        mesh = self.mesh = self.surface.mesh

        self.scalar_space = self.geometry.scalar_space
        self.vector_space = fem.VectorFunctionSpace(mesh, ("Lagrange", 1), dim=3)
        self.tensor_space = fem.TensorFunctionSpace(mesh, ("Lagrange", 1), shape=(3, 3))
        for space in (self.vector_space, self.tensor_space):
            if not np.array_equal(space.dofmap.list.array, self.scalar_space.dofmap.list.array):
                raise RuntimeError("blocked P1 spaces do not share the scalar P1 dof layout")

        def function(space, name):
            return fem.Function(space, name=name)

        S, W, T = self.scalar_space, self.vector_space, self.tensor_space
        self.normal = function(W, "nu")
        self.shape_operator = function(T, "B")
        self.mean_curvature = function(S, "H")
        self.gauss_curvature = function(S, "K")
        self.norm_squared = function(S, "B2")
        self.V = function(S, "V")
        self.v = function(W, "v")
        self.p = function(S, "p")
        self.v_star = function(W, "v_star")
        self.H_star = function(S, "H_star")
        self.V_old = function(S, "V_old")
        self.v_old = function(W, "v_old")
        self.ale = self.numerics.mesh_motion == "ale"
        # w: the vertices' tangential velocity of the last move (ALE), in the forms on S^m.
        self.mesh_velocity = function(W, "w") if self.ale else None
        self.tangential_motion = (TangentialMeshMotion(
            self.geometry, self.numerics.mesh_relaxation_rate) if self.ale else None)
        # A callable (x, t, tau) -> the positions after the step's tangential slide, in
        # place of solver/mesh/mesh_motion.py's. It slides the mesh under either mesh_motion
        # (the ALE terms are there only with "ale"): tests of those terms use it.
        self.prescribed_mesh_motion = None

        model = scene.model
        constant = lambda value: fem.Constant(mesh, PETSc.ScalarType(value))  # noqa: E731
        self.parameters = common.Parameters(
            Re=constant(model.Re), Be=constant(model.Be), H0=constant(model.H0),
            tau=constant(scene.time.tau),
            D=constant(self.numerics.D), omega_t=constant(model.omega_t),
            omega_a=constant(model.omega_a), A0=constant(1.0), A=constant(1.0),
            omega_v=constant(model.omega_v), volume0=constant(1.0), volume=constant(1.0))
        self.sphere_curvature = constant(-2.0)
        self.choices = common.Choices(
            viscous=self.numerics.viscous,
            bending="none" if self.numerics.bending is None else self.numerics.bending,
            area_constraint=self.numerics.area_constraint,
            area_penalty=self.numerics.area_penalty,
            area_correction=self.numerics.area_correction, inertia=self.numerics.inertia,
            flow=scene.model.flow, mesh_motion=self.numerics.mesh_motion,
            quadrature_degree=self.numerics.quadrature_degree)

        # State at t = 0.
        self.normals = self.surface.normals.copy()
        self._previous_normals = np.empty_like(self.normals)  # nu^(m-1) during a move
        self.t, self.step_index = 0.0, 0
        self._update_geometry_coefficients()
        if self.rigid_mode_projection:
            # H* of "the last solve" at t = 0 is H^0: the first step's projection takes the
            # bending force at it (_remove_rigid_modes); it is also the first initial guess.
            self.H_star.x.array[:] = self.mean_curvature.x.array
        self.v_old.x.array[:] = initial_tangential_velocity(
            scene, self.geometry.x, self.normals).ravel()
        self.v.x.array[:] = self.v_old.x.array
        self.initial_positions = self.geometry.x.copy()  # a restart's check of the surface
        self._update_area_and_volume()
        self.parameters.A0.value = self.parameters.A.value
        self.parameters.volume0.value = self.parameters.volume.value
        self.volume_multiplier = 0.0

        self._build_system()
        self.tau = scene.time.tau  # the next step's size (adaptive stepping changes it)
        self.controller = None
        if scene.time.adaptive:
            self.controller = StepSizeController(scene.time.tolerance, scene.time.tau_min,
                                                 scene.time.tau_max)
            self.controller.start(self._velocity_state())
        self.times = StepTimes()
        self.last_stats = None
        self.restored_iterations = 0  # the last step's, of a restored state

    def state_arrays(self) -> tuple[dict, dict]:
        """What state.npz holds (solver/formats/state.py): the vertex arrays (n_local rows, dof
        order) and the scalars and small arrays, the same on every rank."""
        n = self.geometry.n_local
        vertex = {"x0": self.initial_positions, "nu": self.normals,
                  "V": self.V.x.array[:n], "v": self.v.x.array[: 3 * n].reshape(-1, 3),
                  "p": self.p.x.array[:n],
                  "v_star": self.v_star.x.array[: 3 * n].reshape(-1, 3),
                  "H_star": self.H_star.x.array[:n]}
        scalars = {"t": self.t, "step": self.step_index, "tau": self.tau,
                   "A0": self.parameters.A0.value, "volume0": self.parameters.volume0.value,
                   "volume_multiplier": self.volume_multiplier,
                   "ksp_its": (self.last_stats.iterations if self.last_stats
                               else self.restored_iterations)}
        counters, costs, values = self.solver.policy_state()
        scalars.update(solver=np.asarray(counters, dtype=np.int64),
                       solver_costs=np.asarray(costs, dtype=float), solver_values=values)
        if self.tangential_motion is not None:
            slide, slide_tau = self.tangential_motion.guess_state()
            vertex["slide"] = slide
            scalars["slide_tau"] = slide_tau
        if self.controller is not None:
            history = self.controller.history()
            scalars["controller_peaks"] = np.asarray(history["peaks"], dtype=float)
            previous_tau = history["previous_tau"]
            scalars["controller_previous_tau"] = math.nan if previous_tau is None else previous_tau
            for name in ("previous", "before"):
                if history[name] is not None:
                    vertex[f"controller_{name}_V"], vertex[f"controller_{name}_v"] = history[name]
        return vertex, scalars

    def restore(self, state) -> None:
        """Continue from a checked state (solver/formats/state.py read_state, of this scene: its
        surface at t = 0 is compared with the scene's, here, collectively).

        The mesh is rebuilt from the scene as before; every value the next step reads is
        taken from the state, matched through the input numbering, so that the run goes
        on as the one that wrote it would have.
        """
        from fluidsurf.solver.errors import InputError
        from fluidsurf.solver.formats.state import check_state_surface
        from fluidsurf.solver.mesh.surface_report import gather_vertex_data

        gathered = gather_vertex_data(self.surface, {"x0": self.initial_positions})
        problem = None
        if gathered is not None:
            try:
                check_state_surface(state, gathered[2]["x0"])
            except InputError as error:
                problem = str(error)
        problem = self.comm.bcast(problem, root=0)
        if problem:
            raise InputError(problem)
        index = self.geometry.input_indices()
        n = self.geometry.n_local
        self.geometry.set_coordinates(state["x"][index])
        self.normals[:] = state["nu"][index]
        self.V.x.array[:n] = state["V"][index]
        self.v.x.array[: 3 * n] = state["v"][index].ravel()
        self.p.x.array[:n] = state["p"][index]
        self.v_star.x.array[: 3 * n] = state["v_star"][index].ravel()
        self.H_star.x.array[:n] = state["H_star"][index]
        self.V_old.x.array[:] = self.V.x.array
        self.v_old.x.array[:] = self.v.x.array
        self.t, self.step_index = state.t, state.step
        # Adaptive stepping continues from the step size it had reached; a uniform run
        # steps with its scene's tau, which a restart may change (the run's count and its
        # landing on t_end are the scene's).
        self.tau = float(state["tau"]) if self.controller is not None else self.scene.time.tau
        self.parameters.A0.value = float(state["A0"])
        self.parameters.volume0.value = float(state["volume0"])
        self.volume_multiplier = float(state["volume_multiplier"])
        self.restored_iterations = int(state["ksp_its"])
        self.solver.restore_policy_state(
            [int(value) for value in state["solver"]], [float(c) for c in state["solver_costs"]],
            state.solver_values(self.comm.rank, self.comm.size))
        if self.tangential_motion is not None and "slide" in state:
            self.tangential_motion.restore_guess(state["slide"][index],
                                                 float(state["slide_tau"]))
        if self.controller is not None:
            history = {"peaks": list(state["controller_peaks"]) if "controller_peaks" in state
                       else None,
                       "previous_tau": (float(state["controller_previous_tau"])  # nan: none
                                        if "controller_previous_tau" in state else None)}
            for name in ("previous", "before"):
                key = f"controller_{name}_V"
                history[name] = ([state[key][index], state[f"controller_{name}_v"][index]]
                                 if key in state else None)
            if history["previous"] is None:
                history["previous"] = [array.copy() for array in self._velocity_state()]
            self.controller.restore_history(history)
        self._update_geometry_coefficients()
        self._update_area_and_volume()

    def _update_area_and_volume(self) -> None:
        """A, Vol and the curvature of the sphere of the same area (sigma_S) of the
        current surface, for the forms and the measures."""
        area, self.parameters.volume.value = self.geometry.area_and_volume()
        self.parameters.A.value = area
        self.sphere_curvature.value = -2.0 / math.sqrt(area / (4 * math.pi))

    # -- forms and the block system ------------------------------------------------

    def active_fields(self) -> list[str]:
        """The unknowns this scene needs, in block order."""
        if self.scene.model.surface == "fixed":
            return ["v", "p"]
        fields = ["V"] if self.scene.model.flow == "none" else ["V", "v", "p"]
        if self.choices.bending == "implicit":
            fields.append("H")
        return fields

    def active_terms(self) -> list[str]:
        """The model's terms this scene compiles (provenance.json), from its fields and choices.

        "spontaneous curvature" is listed while H0 != 0 (its terms are compiled with the
        bending force either way, H0 being a Constant).
        """
        fields, choices = self.active_fields(), self.choices
        terms = []
        if "v" in fields:
            terms += ["viscous", "normal penalty"]
            if choices.flow == "navier-stokes":
                terms.append("inertia")
        if "p" in fields:
            terms.append("inextensibility" if "V" in fields else "incompressibility")
        if "V" in fields:
            if choices.bending != "none":
                terms.append("bending")
                if self.parameters.H0.value != 0:
                    terms.append("spontaneous curvature")
            if choices.area_penalty:
                terms.append("area penalty")
            if choices.area_correction and "p" in fields:
                terms.append("area correction")
            if self.numerics.D > 0:
                terms.append("artificial diffusion")
            if self.scene.model.volume != "free":
                terms.append(f"volume {self.scene.model.volume}")
        if self.ale:
            terms.append("ALE")
        if self.energy_force is not None:
            terms.append("rigid-mode projection")
        if self.numerics.roughness_control and "V" in fields:
            terms.append("roughness control")
        return terms

    def _build_system(self):
        fields = self.active_fields()
        spaces = {"V": self.scalar_space, "v": self.vector_space, "p": self.scalar_space,
                  "H": self.scalar_space}
        unknowns = common.Unknowns(
            trial={f: ufl.TrialFunction(spaces[f]) for f in fields},
            test={f: ufl.TestFunction(spaces[f]) for f in fields})
        geometry = common.GeometryCoefficients(
            normal=self.normal, shape_operator=self.shape_operator,
            mean_curvature=self.mean_curvature, gauss_curvature=self.gauss_curvature,
            norm_squared=self.norm_squared)
        previous = common.PreviousState(normal_velocity=self.V_old, tangential_velocity=self.v_old,
                                        mesh_velocity=self.mesh_velocity)
        dx = common.measure(self.mesh, self.choices)

        def normal_row():
            a, L = normal_velocity_row(unknowns, geometry, previous, self.parameters,
                                       self.choices, dx)
            if self.scene.model.volume == "penalty":
                L += volume_penalty_force(unknowns, self.parameters, dx)
            return a, L

        builders = {
            "V": normal_row,
            "v": lambda: tangential_velocity_row(unknowns, geometry, previous, self.parameters,
                                                 self.choices, dx),
            "p": lambda: pressure_row(unknowns, geometry, self.parameters, self.choices, dx),
            "H": lambda: implicit_curvature_row(unknowns, geometry, self.parameters,
                                                self.choices, dx),
        }
        rows = {field: builders[field]() for field in fields}
        self.fields = fields
        solution = {"V": self.V, "v": self.v_star, "p": self.p, "H": self.H_star}
        self.solution_functions = [solution[f] for f in fields]
        self.field_spaces = [spaces[f] for f in fields]
        self.a = [[compile_form(rows[i][0][j]) if rows[i][0].get(j) is not None else None
                   for j in fields] for i in fields]
        self.L = [compile_form(rows[i][1]) if rows[i][1] is not None else None for i in fields]
        # The energies' force, whose rigid-mode part each step removes (_remove_rigid_modes).
        self.energy_force, self._rigid_mode_rows = None, None
        self._tension = (fem.Constant(self.mesh, PETSc.ScalarType(0.0))  # the last solve's
                         if "p" in fields and self.rigid_mode_projection  # mean pressure
                         else None)
        if "V" in fields and self.rigid_mode_projection:
            curvature = self.H_star if self.choices.bending == "implicit" else self.mean_curvature
            force = energy_force(unknowns.test["V"], geometry, self.parameters, self.choices,
                                 dx, curvature, self._tension)
            if self.scene.model.volume == "penalty":
                penalty = volume_penalty_force(unknowns, self.parameters, dx)
                force = penalty if force is None else force + penalty
            if force is not None:
                self.energy_force = compile_form(force)
                self._energy_force_values = fem.Function(self.scalar_space)
        self.maps = [(space.dofmap.index_map, space.dofmap.index_map_bs)
                     for space in self.field_spaces]
        self.A = create_matrix_block(self.a)
        self.b = create_vector_block(self.maps)
        self.x = create_vector_block(self.maps)  # ghosted, like b
        # The volume multiplier's vector c_i = nu_i . int phi_i n_h (forms/volume.py).
        self.volume_variation = None
        if self.scene.model.volume == "multiplier":
            cell_normal = ufl.CellNormal(self.mesh)
            orientation = self.comm.allreduce(fem.assemble_scalar(compile_form(
                ufl.dot(self.normal, cell_normal) * dx)), op=MPI.SUM)
            self.volume_variation = compile_form(volume_variation_form(
                ufl.TestFunction(self.vector_space),
                math.copysign(1.0, orientation) * cell_normal, dx))
            self.volume_vector = create_vector_block(self.maps)
            # Work arrays, allocated once: int phi_i n_h per vertex and component, and
            # the block-layout arrays of c (zero outside the V block).
            self._volume_variation_values = fem.Function(self.vector_space)
            self._volume_blocks = [np.zeros((m.size_local + m.num_ghosts) * bs)
                                   for m, bs in self.maps]
        solver = self.scene.solver
        self._assemble_blocks()  # the interleaved copy takes the assembled nonzero pattern
        # fieldsplit: v* apart from the scalar fields, so that each split is a range of rows.
        split = solver.method == "fieldsplit"
        split_fields = self._split_fields()
        self.interleaving = VertexInterleaving(
            self.A, [bs for _, bs in self.maps], self.geometry.n_owned,
            list(split_fields) if split else None)
        # Assembly straight into the interleaved matrix (solver/assembly/cell_assembly.py), or
        # dolfinx's block assembly and a copy each step.
        self.cell_assembler = None
        if self.cell_assembly:
            try:
                self.cell_assembler = InterleavedCellAssembler(
                    self.a, self.field_spaces, self.interleaving, self.L, split=split)
            except FastAssemblyUnsupported as reason:  # e.g. a form edited to need it
                logging.getLogger(__name__).warning(
                    "%s: the system is assembled by dolfinx's block assembly instead "
                    "(correct, but slower)", reason)
            else:
                self.interleaving.use_matrix(self.cell_assembler.matrix)
        self._assemble()
        self._volume_c, self._volume_z = self.interleaving.matrix.createVecs()
        splits = split_rows = None
        if split and self.cell_assembler is not None:
            split_rows = self.cell_assembler.split_rows
        elif split:
            splits = self.interleaving.group_rows()
        # fieldsplit's groups: v*'s unknowns per vertex and the scalar fields'.
        v_per_vertex, scalars_per_vertex = ((self.interleaving.group_width(0),
                                             self.interleaving.group_width(1)) if split else (1, 1))
        self.solver = MonolithicSolver(self.interleaving.matrix, solver.method, solver.rtol,
                                       solver.refactor_iterations, solver.petsc_options,
                                       splits=splits, scalars_per_vertex=scalars_per_vertex,
                                       split_rows=split_rows, v_per_vertex=v_per_vertex)
        self.measure_forms = {name: compile_form(form) for name, form in measure_forms(
            self.mesh, self.V, self.v, self.normal, self.mean_curvature,
            self.sphere_curvature, self.parameters.Be, dx, self.parameters.H0).items()}

    def _split_fields(self) -> tuple[list[int], list[int]]:
        """fieldsplit's two groups (block indices of the fields): v* and the scalar
        fields (each of one unknown per vertex)."""
        return ([self.fields.index("v")] if "v" in self.fields else [],
                [i for i, field in enumerate(self.fields) if field != "v"])

    def _assemble_blocks(self):
        """dolfinx's assembly of the field-blocked matrix (without the fast assembly; at
        set-up it gives the interleaved matrix its nonzero pattern)."""
        self.A.zeroEntries()
        assemble_matrix_block(self.A, self.a)
        self.A.assemble()

    def _assemble(self):
        """The step's matrix and right-hand side (in interleaved order), and the volume
        constraint's vector."""
        if self.cell_assembler is not None:
            self.cell_assembler.assemble()
            self.cell_assembler.assemble_vector(self.interleaving.rhs)
        else:
            self._assemble_blocks()
            self.interleaving.update_matrix(self.A)
            self._assemble_block_vector(self.b, self.L)
            self.interleaving.to_interleaved(self.b, self.interleaving.rhs)
        if self.volume_variation is not None:
            self._assemble_volume_vector()
        if self.energy_force is not None:
            self._remove_rigid_modes()

    def _remove_rigid_modes(self):
        """Take the rigid-mode part of the energies' force off the V row's right-hand side
        (forms/normal_velocity.py, "Rigid modes"; docs/momentum.md).

        F_i = (f, phi_i) of `energy_force` (with the uniform tension of the last solve's
        mean pressure), plus lambda c_i of the volume multiplier (the last solve's lambda);
        r_i = (nu_i, X_i x nu_i), so that the normal velocity of the rigid motion
        u + w x X at vertex i is (u, w) . r_i. The row gets -m_i r_i . c with
        (sum_i m_i r_i r_i^T) c = sum_i r_i F_i, so that the force's net force and torque,
        sum_i F_i nu_i and sum_i F_i X_i x nu_i, are zero.
        """
        n = self.geometry.n_owned
        if self._tension is not None:
            self._tension.value = (self.geometry.integrate(self.p.x.array[: self.geometry.n_local])
                                   / self.parameters.A.value)
        values = self._energy_force_values.x
        values.array[:] = 0.0
        fem.assemble_vector(values.array, self.energy_force)
        values.scatter_reverse(la.ScatterMode.add)
        force = values.array[:n]
        if self.volume_variation is not None:  # A x - lambda c = b: the force lambda c_i
            force = force + self.volume_multiplier * self._volume_blocks[self.fields.index("V")][:n]
        normals, mass = self.normals[:n], self.geometry.mass[:n]
        modes = np.hstack([normals, np.cross(self.geometry.x[:n], normals)])
        sums = self.comm.allreduce(np.concatenate(
            [modes.T @ force, ((modes.T * mass) @ modes).ravel()]), op=MPI.SUM)
        coefficients = rigid_mode_coefficients(sums[6:].reshape(6, 6), sums[:6])
        if self._rigid_mode_rows is None:  # the V row of each owned vertex, local indices
            first_vertex = self.geometry.index_map.local_range[0]
            self._rigid_mode_rows = (self.interleaving.global_index(
                first_vertex + np.arange(n), self.fields.index("V"))
                - self.interleaving.rhs.getOwnershipRange()[0])
        self.interleaving.rhs.array[self._rigid_mode_rows] -= mass * (modes @ coefficients)

    def _assemble_volume_vector(self):
        variation = self._volume_variation_values.x
        variation.array[:] = 0.0
        fem.assemble_vector(variation.array, self.volume_variation)
        variation.scatter_reverse(la.ScatterMode.add)
        n = self.geometry.n_owned
        self._volume_blocks[self.fields.index("V")][:n] = np.einsum(
            "ij,ij->i", variation.array[: 3 * n].reshape(-1, 3), self.normals[:n])
        scatter_local_vectors(self.volume_vector, self._volume_blocks, self.maps)

    def _assemble_block_vector(self, vector, forms):
        with vector.localForm() as local:
            local.set(0.0)
        blocks = get_local_vectors(vector, self.maps)
        for block, form in zip(blocks, forms):
            if form is not None:
                fem.assemble_vector(block, form)
        scatter_local_vectors(vector, blocks, self.maps)
        vector.ghostUpdate(addv=PETSc.InsertMode.ADD, mode=PETSc.ScatterMode.REVERSE)

    def _split_solution(self):
        """Copy the block solution into V, v*, p (and H*), ghosts updated."""
        self.x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        for target, values in zip(self.solution_functions, get_local_vectors(self.x, self.maps)):
            target.x.array[: len(values)] = values
            target.x.scatter_forward()

    def _initial_guess(self):
        """The last step's solution as the initial guess of the block vector."""
        blocks = [function.x.array[: (m.size_local + m.num_ghosts) * bs]
                  for function, (m, bs) in zip(self.solution_functions, self.maps)]
        scatter_local_vectors(self.x, blocks, self.maps)
        self.x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)

    # -- the geometry between steps -------------------------------------------------

    def _update_geometry_coefficients(self):
        curvature = self.geometry.curvature(self.normals)
        n = self.geometry.n_local
        self.normal.x.array[: 3 * n] = self.normals.ravel()
        self.shape_operator.x.array[: 9 * n] = curvature.shape_operator.ravel()
        self.recovered_mean_curvature = curvature.mean
        self.mean_curvature.x.array[:n] = curvature.mean
        if self.numerics.roughness_control:
            self.mean_curvature.x.array[:n] += self.geometry.grid_scale_curvature(
                self.normals, curvature.mean)
        self.gauss_curvature.x.array[:n] = curvature.gauss
        self.norm_squared.x.array[:n] = curvature.norm_squared

    def _tangential_mesh_velocity(self, tau: float) -> np.ndarray:
        """w on S^(m-1) (n_local, 3): the prescribed sliding, or the slide of least
        Dirichlet energy after the normal move (solver/mesh/mesh_motion.py)."""
        x = self.geometry.x
        if self.prescribed_mesh_motion is not None:
            return (np.asarray(self.prescribed_mesh_motion(x.copy(), self.t, tau)) - x) / tau
        n = self.geometry.n_local
        targets = x + tau * self.V_old.x.array[:n, None] * self.normals
        return self.tangential_motion.velocity(targets, tau)

    def _move_geometry(self, tau: float):
        n = self.geometry.n_local
        velocity = self.V_old.x.array[:n]
        slides = self.ale or self.prescribed_mesh_motion is not None
        mesh_velocity = self._tangential_mesh_velocity(tau) if slides else None
        if self.numerics.normal == "evolved":
            np.copyto(self._previous_normals, self.normals)
            # grad_S V^(m-1) (and B^(m-1) w) live on S^(m-1): update nu before the move.
            self.geometry.update_normals_inplace(
                self.normals, velocity, tau,
                self.shape_operator.x.array[: 9 * n].reshape(-1, 9) if self.ale else None,
                mesh_velocity if self.ale else None)
            self.geometry.move_vertices(velocity, self._previous_normals, tau, mesh_velocity)
        else:
            self.geometry.move_vertices(velocity, self.normals, tau, mesh_velocity)
        if self.ale:
            self.mesh_velocity.x.array[: 3 * n] = mesh_velocity.ravel()
        if self.numerics.normal != "evolved":
            self.normals[:] = self.geometry.mesh_normals(self.numerics.normal)
        self._update_geometry_coefficients()

    def _solve(self):
        """The monolithic solve in interleaved order, with the volume multiplier if any.

        With the multiplier the system is bordered, [A, -c; c^T, 0] [x; lambda] =
        [b; r] with r = (Vol0 - Vol)/tau (forms/volume.py); one factorisation of A
        serves both solves.
        """
        interleaving = self.interleaving
        interleaving.to_interleaved(self.x, interleaving.solution)
        self.last_stats = self.solver.solve(interleaving.rhs, interleaving.solution)
        if self.volume_variation is not None:
            # A x - lambda c = b and c.x = r:  x = y + lambda z with A y = b, A z = c,
            # so lambda = (r - c.y) / (c.z).
            c, z = self._volume_c, self._volume_z
            interleaving.to_interleaved(self.volume_vector, c)
            z.set(0.0)
            stats = self.solver.solve(c, z, same_matrix=True)
            self.last_stats.iterations += stats.iterations
            tau = self.parameters.tau.value
            r = (self.parameters.volume0.value - self.parameters.volume.value) / tau
            response = c.dot(z)
            if not (math.isfinite(response) and response != 0.0):
                raise SolverFailure(f"the volume multiplier is undetermined (c.A^-1 c = "
                                    f"{response}): no normal motion changes the volume")
            # On a sphere (H constant) the area and volume constraints coincide at first
            # order: response -> 0 and lambda and p share one force; x stays accurate.
            self.volume_multiplier = (r - c.dot(interleaving.solution)) / response
            interleaving.solution.axpy(self.volume_multiplier, z)
        interleaving.to_block(interleaving.solution, self.x)

    # -- one step -------------------------------------------------------------------

    def _velocity_state(self) -> list:
        """[V, v] at the vertices (views; the step-size controller keeps copies)."""
        n = self.geometry.n_local
        return [self.V.x.array[:n], self.v.x.array[: 3 * n].reshape(-1, 3)]

    def step(self, tau: float | None = None):
        """Advance from t^(m-1) to t^m = t^(m-1) + tau (default: self.tau, which adaptive
        stepping updates after each step); raises SimulationFailure naming step and time."""
        tau = self.tau if tau is None else tau
        self.parameters.tau.value = tau
        start = time.perf_counter()
        # A fixed surface's vertices may still slide.
        if (self.scene.model.surface == "evolving" or self.ale
                or self.prescribed_mesh_motion is not None):
            try:
                self._move_geometry(tau)
            except SolverFailure as error:  # the tangential mesh motion's solve
                raise SimulationFailure(
                    f"step {self.step_index + 1} (t = {self.t + tau:.6g}): {error}") from None
            except ValueError as error:  # the geometry module's checks: a degenerate mesh
                raise SimulationFailure(
                    f"step {self.step_index + 1} (t = {self.t + tau:.6g}): the moved surface "
                    f"is degenerate ({error}); a smaller time step may help") from None
        self._update_area_and_volume()
        geometry_done = time.perf_counter()
        self._assemble()
        assembled = time.perf_counter()
        if self.scene.solver.method != "direct":
            self._initial_guess()  # a direct solve ignores it
        step_number, t_next = self.step_index + 1, self.t + tau
        try:
            self._solve()
        except SolverFailure as error:
            raise SimulationFailure(f"step {step_number} (t = {t_next:.6g}): {error}") from None
        self._split_solution()
        if "V" not in self.fields:
            self.V.x.array[:] = 0.0
        n = self.geometry.n_local
        if "p" in self.fields:
            # Step 5: v^m = v* - tau grad_S p^m, recovered at the vertices.
            pressure_gradient = self.geometry.recover_gradient(self.p.x.array[:n])
            self.v.x.array[: 3 * n] = (self.v_star.x.array[: 3 * n].reshape(-1, 3)
                                       - tau * pressure_gradient).ravel()
        if not (np.all(np.isfinite(self.V.x.array)) and np.all(np.isfinite(self.v.x.array))):
            raise SimulationFailure(f"step {step_number} (t = {t_next:.6g}): non-finite velocity")
        self.V_old.x.array[:] = self.V.x.array
        self.v_old.x.array[:] = self.v.x.array
        solved = time.perf_counter()
        self.times.geometry += geometry_done - start
        self.times.assembly += assembled - geometry_done
        self.times.solve += solved - assembled
        self.t, self.step_index = t_next, step_number
        if self.controller is not None:
            self.tau = self.controller.next_step(self._velocity_state(), tau,
                                                 self.geometry.l2_norm)

    # -- measures ---------------------------------------------------------------------

    def measures(self) -> dict:
        """The measured functionals of the current state (global, the same on all ranks)."""
        values = {name: self.comm.allreduce(fem.assemble_scalar(form), op=MPI.SUM)
                  for name, form in self.measure_forms.items()}
        report = self.geometry.report()
        x = self.geometry.x[: self.geometry.n_owned]
        low, high = np.empty(3), np.empty(3)
        self.comm.Allreduce(x.min(axis=0) if len(x) else np.full(3, np.inf), low, op=MPI.MIN)
        self.comm.Allreduce(x.max(axis=0) if len(x) else np.full(3, -np.inf), high, op=MPI.MAX)
        drift = self.geometry.normal_drift_deg(self.normals)
        # e = || div_S v - V H ||, div_S v of the P1 field at the vertices from quadratic
        # fits over each 1-ring (O(h^2) on any mesh, exact for fields linear in X such
        # as the sphere's Killing fields; solver/mesh/gradient_fit.py), so that e measures the
        # scheme and not the recovery. div_error_vertex: div_S v from the lumped
        # projection, as the scheme recovers grad V, grad p and B (O(h): it caps e's
        # observed order near 1.3 on gmsh meshes); forms/measures.py.
        n = self.geometry.n_local
        velocity = self.v.x.array[: 3 * n].reshape(-1, 3)
        VH = self.V.x.array[:n] * self.mean_curvature.x.array[:n]
        fitted = self.geometry.fitted_vector_gradient(velocity, self.normals)
        divergence_error = self.geometry.l2_norm(np.einsum("nii->n", fitted) - VH)
        gradient = self.geometry.recover_vector_gradient(velocity)
        divergence = np.einsum("nii->n", gradient) - np.einsum(
            "ni,nij,nj->n", self.normals, gradient, self.normals)
        vertex_divergence_error = self.geometry.l2_norm(divergence - VH)
        return {
            "step": self.step_index, "t": self.t,
            "E_T": values["E_T"], "E_N": values["E_N"], "sigma_S": values["sigma_S"],
            "div_error": divergence_error,
            "area": report.area, "volume": report.volume,
            "extent_x": high[0] - low[0], "extent_y": high[1] - low[1],
            "extent_z": high[2] - low[2],
            "L_x": values["L_x"], "L_y": values["L_y"], "L_z": values["L_z"],
            "normal_drift_deg": drift,
            "min_quality": report.min_quality,
            "tau": self.tau,
            "ksp_its": (self.last_stats.iterations if self.last_stats
                        else self.restored_iterations),
            "factorizations": self.solver.total.factorizations,
            "div_error_vertex": vertex_divergence_error,
            "div_error_cellwise": math.sqrt(max(values["div_error_cellwise_squared"], 0.0)),
            "div_error_extended": math.sqrt(max(values["div_error_extended_squared"], 0.0)),
            # Be = infinity without bending: no bending energy.
            "E_helfrich": values["E_helfrich"] if self.choices.bending != "none" else 0.0,
            "volume_multiplier": self.volume_multiplier,
            "E_area_penalty": 0.5 * self.scene.model.omega_a / self.parameters.A0.value**2
            * (report.area - self.parameters.A0.value) ** 2,
        }
