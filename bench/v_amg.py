"""Benchmark: GMRES iterations per step of fieldsplit with an algebraic multigrid for
the tangential velocity's block, with or without a near-null space on that block.

fieldsplit's v* sub-solver is chosen through the scene's petsc_options (prefix
fieldsplit_v_, e.g. `--set 'solver.petsc_options={fieldsplit_v_pc_type="gamg"}'`);
this script adds what options cannot: a near-null space on v*'s diagonal block
(MatSetNearNullSpace, on an AIJ copy of it: GAMG does not take BAIJ), which GAMG reads
at its set-up (BoomerAMG ignores it):
    none      PETSc's default (GAMG: the constants of each of the block's 3 components)
    rigid     the constants of each component and the rigid rotations e_k x X (6 vectors,
              as MatNullSpaceCreateRigidBody)
    tangent   the same 6 projected onto each vertex's tangent plane (I - nu nu^T): the
              Killing fields' tangential parts, and the tangential parts of the constants
    killing   the 3 rotations' tangential parts alone
    mixed     the 3 constants (not projected) and the 3 rotations' tangential parts
All are built afresh at each step from its vertices and normals.
As bench/iterations.py, the lagged scalar LU is refreshed at every step (the counts then
depend on the preconditioner alone) unless --lag. Prints one JSON object: each step's
iterations, their median, the problem size.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/v_amg.py demos/perturbed_sphere.toml
        --set surface.h=0.1 --nullspace mixed [--steps 30] [--lag] --set
        'solver.petsc_options={fieldsplit_v_pc_type="gamg",fieldsplit_v_pc_mg_levels=4,
        fieldsplit_v_mg_levels_3_pc_type="sor"}'

(SOR on the finest level: GAMG's default point-Jacobi smoother misses the coupling of
a vertex's 3 components by the normal penalty, 60-66 iterations at h = 0.1;
docs/performance.md, 2026-12-18.)
"""

import json
import statistics

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from fluidsurf.solver.logs import quiet_logging
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping.simulation import Simulation
from step_cost import machine, scene_parser


def near_null_space(simulation: Simulation, kind: str, block: PETSc.Mat) -> PETSc.NullSpace:
    """The near-null space `kind` of v*'s block (rows: each owned vertex's 3 components,
    vertex by vertex, in the order of the geometry's owned vertices)."""
    n = simulation.geometry.n_owned
    x = simulation.geometry.x[:n]
    x = x - x.mean(axis=0)  # rotations about the centroid: better conditioned
    normals = simulation.normals[:n]
    modes = []
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1.0
        modes.append(np.tile(e, (n, 1)))
        modes.append(np.cross(e, x))
    vectors = []
    for number, mode in enumerate(modes):
        rotation = number % 2 == 1
        if kind == "killing" and not rotation:
            continue
        if kind == "tangent" or (kind in ("killing", "mixed") and rotation):
            mode = mode - np.sum(mode * normals, axis=1)[:, None] * normals
        vector = block.createVecRight()
        vector.array[:] = mode.ravel()
        vectors.append(vector)
    # Orthonormal, as MatNullSpaceCreate requires (modified Gram-Schmidt).
    basis = []
    for vector in vectors:
        for q in basis:
            vector.axpy(-vector.dot(q), q)
        norm = vector.norm()
        if norm > 1e-10 * np.sqrt(vector.getSize()):
            vector.scale(1.0 / norm)
            basis.append(vector)
    return PETSc.NullSpace().create(vectors=basis, comm=block.getComm())


def main():
    quiet_logging()
    parser = scene_parser(__doc__, steps=30)
    parser.add_argument("--nullspace", default="none",
                        choices=("none", "rigid", "tangent", "killing", "mixed"))
    parser.add_argument("--lag", action="store_true",
                        help="the scalar LU refreshed by the cost rule (the default run's)")
    args = parser.parse_args()
    scene = load_scene(args.scene, args.overrides)
    if scene.solver.method != "fieldsplit":
        parser.error("the v* block is fieldsplit's: [solver] method must be fieldsplit")
    comm = MPI.COMM_WORLD
    simulation = Simulation(scene, comm)
    solver = simulation.solver
    solver.refresh_every_step = not args.lag
    # v*'s block is BAIJ (3 x 3 vertex blocks), which PETSc 3.18's GAMG cannot coarsen
    # (no MatCreateGraph for SeqBAIJ): the multigrid is built on an AIJ copy, converted
    # before each solve, while the sweep multiplies by the BAIJ block.
    v_ksp = solver.sub_ksps[0]
    baij = v_ksp.getOperators()[0]
    block = PETSc.Mat()
    baij.convert("aij", block)  # (convert without an out matrix converts in place)
    v_ksp.setOperators(baij, block)
    solve = solver.solve
    # The solver deletes its options after the first solve; GAMG's level smoothers,
    # rebuilt at every set-up, read theirs again: v*'s options are put back each time.
    v_prefix = v_ksp.getOptionsPrefix()
    v_options = {key[len("fieldsplit_v_"):]: value
                 for key, value in (scene.solver.petsc_options or {}).items()
                 if key.startswith("fieldsplit_v_")}

    def solve_with_copy(b, x, same_matrix=False):
        if not same_matrix:
            baij.convert("aij", block)
            if args.nullspace != "none":  # of this step's vertices and normals
                block.setNearNullSpace(near_null_space(simulation, args.nullspace, block))
        options = PETSc.Options()
        for key, value in v_options.items():
            options[f"{v_prefix}{key}"] = value
        try:
            return solve(b, x, same_matrix)
        finally:
            for key in v_options:
                options.delValue(f"{v_prefix}{key}")

    solver.solve = solve_with_copy
    iterations, factorizations = [], []
    for _ in range(args.steps):
        simulation.step()
        iterations.append(simulation.last_stats.iterations)
        factorizations.append(simulation.last_stats.factorizations)
    pc = solver.sub_ksps[0].getPC()
    levels = pc.getMGLevels() if pc.getType() == "gamg" else None
    # Rows of each level's operator, coarsest first.
    level_rows = ([int(pc.getMGSmoother(level).getOperators()[0].getSize()[0])
                   for level in range(levels)] if levels else None)
    if comm.rank == 0:
        print(json.dumps({"benchmark": "fieldsplit iterations, v* sub-solver",
                          "scene": args.scene, "overrides": args.overrides,
                          "nullspace": args.nullspace, "lag": args.lag,
                          "ranks": comm.size, "v_pc": pc.getType(), "gamg_levels": levels,
                          "gamg_level_rows": level_rows,
                          "unknowns": int(simulation.A.getSize()[0]),
                          "v_block_rows": int(block.getSize()[0]),
                          "iterations": iterations,
                          "median_iterations": statistics.median(iterations),
                          "max_iterations": max(iterations),
                          "factorizations": sum(factorizations),
                          **machine()}, indent=2))


if __name__ == "__main__":
    main()
