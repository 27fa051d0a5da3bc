"""The lagged solvers (lagged-lu, and fieldsplit's lagged scalar LU): one factorisation
while the matrix changes slowly, fresh ones (with back-off) when it does not, and always
the direct solve's answer to rtol."""

import numpy as np
import pytest
from petsc4py import PETSc

from fluidsurf.solver.linear.block_lu import VertexBlockLU
from fluidsurf.solver.linear.linear_solver import MonolithicSolver


def matrix(n: int, theta: float) -> PETSc.Mat:
    """A nonsymmetric tridiagonal matrix, diagonal 4, off-diagonals 1.9 cos/sin theta:
    weakly diagonally dominant, so a preconditioner from another theta does not fit."""
    A = PETSc.Mat().createAIJ([n, n], nnz=3, comm=PETSc.COMM_SELF)
    for i in range(n):
        A.setValue(i, i, 4.0)
        if i > 0:
            A.setValue(i, i - 1, -1.9 * np.cos(theta))
        if i < n - 1:
            A.setValue(i, i + 1, 1.9 * np.sin(theta))
    A.assemble()
    return A


def modelled_cost(factorization_cost):
    """The policy's cost model in these tests, instead of the counted operations:
    a fresh factorisation costs `factorization_cost` iterations."""
    return lambda fresh, iterations, operations: factorization_cost * fresh + iterations


def two_field_matrix(n: int, theta: float) -> PETSc.Mat:
    """Two interleaved fields (even rows "v", odd rows "scalars"): within each field a
    tridiagonal matrix like `matrix`'s (off-diagonals 1.98 cos/sin theta), 0.1 between
    the fields. The v block's ILU(1) is its LU; the scalar block is what lags."""
    A = PETSc.Mat().createAIJ([n, n], nnz=5, comm=PETSc.COMM_SELF)
    for i in range(n):
        A.setValue(i, i, 4.0)
        for offset, value in ((-2, -1.98 * np.cos(theta)), (2, 1.98 * np.sin(theta)),
                              (-1, 0.1), (1, 0.1)):
            if 0 <= i + offset < n:
                A.setValue(i, i + offset, value)
    A.assemble()
    return A


def solve_sequence(shifts, method, factorization_cost=20.0, build=matrix, second_rhs=False):
    """Solve A(shift) x = b for each shift in turn (and, with second_rhs, a second
    right-hand side with the same matrix, as the volume multiplier does): the solutions,
    and per step the factorisations and the first solve's iterations."""
    n = 200
    A = build(n, shifts[0])
    splits = None
    if method == "fieldsplit":
        splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                                comm=PETSc.COMM_SELF) for slot in (0, 1))
    solver = MonolithicSolver(A, method, rtol=1e-12, refactor_iterations=8,
                              step_cost=modelled_cost(factorization_cost), splits=splits)
    b = A.createVecLeft()
    b.setArray(np.sin(np.arange(n)))
    solutions, factorizations, iterations = [], [], []
    for shift in shifts:
        build(n, shift).copy(A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        x = A.createVecRight()
        stats = solver.solve(b, x)
        if second_rhs:
            solver.solve(b, A.createVecRight(), same_matrix=True)
        solutions.append(x.array.copy())
        factorizations.append(stats.factorizations)
        iterations.append(stats.iterations)
    return solutions, factorizations, iterations


def test_slow_changes_reuse_one_factorisation_and_match_the_direct_solve():
    shifts = [0.3 + 1e-4 * k for k in range(10)]
    lagged, factorizations, iterations = solve_sequence(shifts, "lagged-lu")
    direct, _, _ = solve_sequence(shifts, "direct")
    print("iterations per step", iterations)
    assert factorizations == [1] + [0] * 9
    assert max(iterations[1:]) < 8  # below refactor_iterations: measured 3-4
    for a, b in zip(lagged, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


def test_fast_changes_fall_back_to_fresh_factorisations_with_back_off():
    """Each step turns the off-diagonals by a radian: a lagged LU never fits within 8
    iterations. After each failed attempt the next 1, 2, 4, ... steps are factorised
    afresh."""
    shifts = [float(k) for k in range(12)]
    lagged, factorizations, iterations = solve_sequence(shifts, "lagged-lu")
    direct, _, _ = solve_sequence(shifts, "direct")
    print("iterations per step", iterations)
    # Failed attempts (8 lagged iterations, then the fresh factorisation's) at steps 1,
    # 3, 6 and 11; fresh factorisations in between: 2 (back-off 1), 4-5 (2), 7-10 (4).
    attempts = [k for k, its in enumerate(iterations) if its > 8]
    assert attempts == [1, 3, 6, 11]
    assert factorizations == [1] * 12
    for a, b in zip(lagged, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.parametrize("factorization_cost, pattern", [(20.0, [1, 0, 0, 0]), (2.0, [1, 0])])
def test_a_drifting_matrix_is_refreshed_before_an_attempt_fails(factorization_cost, pattern):
    """The off-diagonals turn by 0.02 a step, so the lagged iterations grow (6, 7, 8).
    A dear factorisation (20 iterations) is kept until an attempt needs all 8 allowed
    iterations; a cheap one (2) as soon as a lagged step costs more than the average
    step since it. Either way no attempt fails, and the answers are the direct ones."""
    shifts = [0.3 + 2e-2 * k for k in range(16)]
    lagged, factorizations, iterations = solve_sequence(shifts, "lagged-lu", factorization_cost)
    direct, _, _ = solve_sequence(shifts, "direct")
    print("iterations per step", iterations)
    assert factorizations == pattern * (16 // len(pattern))
    assert max(iterations) <= 8
    for a, b in zip(lagged, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


def test_the_refresh_rule_counts_a_second_right_hand_side_in_its_step():
    """With the volume multiplier's second solve a lagged step pays its iterations twice
    and a fresh one its factorisation once (the fresh LU solves the second in one
    iteration). At a factorisation cost of 8 iterations and the drift of the test above
    (lagged iterations 6, 7, 8) the cheapest cycle then refreshes every second step
    (10 + 12 over 2 steps against 10 + 12 + 13 + 15 over 4); without the second solve
    every fourth (9 + 6 + 7 + 8 over 4 against 9 + 6 over 2)."""
    shifts = [0.3 + 2e-2 * k for k in range(16)]
    _, single, _ = solve_sequence(shifts, "lagged-lu", 8.0)
    _, double, _ = solve_sequence(shifts, "lagged-lu", 8.0, second_rhs=True)
    assert single == [1, 0, 0, 0] * 4
    assert double == [1, 0] * 8


def test_fieldsplit_lags_the_scalar_lu_while_the_matrix_changes_slowly():
    shifts = [0.3 + 1e-4 * k for k in range(10)]
    split, factorizations, iterations = solve_sequence(shifts, "fieldsplit",
                                                       build=two_field_matrix)
    direct, _, _ = solve_sequence(shifts, "direct", build=two_field_matrix)
    print("iterations per step", iterations)
    assert factorizations == [1] + [0] * 9
    for a, b in zip(split, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


def test_refresh_every_step_factorises_each_new_matrix_once():
    """The benchmarks' setting (bench/iterations.py): a fresh scalar LU for every new
    matrix, none for a second right-hand side of the same step, where the cost rule
    would lag the slowly changing matrix."""
    n = 40
    A = two_field_matrix(n, 0.3)
    splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                            comm=PETSc.COMM_SELF) for slot in (0, 1))
    solver = MonolithicSolver(A, "fieldsplit", rtol=1e-12, splits=splits)
    solver.refresh_every_step = True
    b = A.createVecLeft()
    b.set(1.0)
    factorizations = []
    for k in range(4):
        two_field_matrix(n, 0.3 + 1e-4 * k).copy(
            A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        factorizations.append(solver.solve(b, A.createVecRight()).factorizations)
        factorizations.append(solver.solve(b, A.createVecRight(), same_matrix=True).factorizations)
    assert factorizations == [1, 0] * 4


def test_a_second_destroy_is_harmless():
    """destroy drops the python PCs' implementation first (solver/linear/linear_solver.py): on
    an already destroyed solver there is nothing left to drop."""
    n = 40
    A = two_field_matrix(n, 0.3)
    splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                            comm=PETSc.COMM_SELF) for slot in (0, 1))
    solver = MonolithicSolver(A, "fieldsplit", splits=splits)
    b, x = A.createVecs()
    b.set(1.0)
    solver.solve(b, x)
    solver.destroy()
    solver.destroy()
    assert not solver.ksp.handle


def test_fieldsplit_solves_a_failed_attempt_again_with_a_fresh_scalar_lu():
    """A radian a step: the lagged scalar LU needs about LAGGED_SPLIT_ITERATIONS, and at
    some steps more; those steps are solved again after a fresh factorisation (their
    iterations are the failed attempt's plus the fresh solve's), and all answers are the
    direct ones."""
    from fluidsurf.solver.linear.linear_solver import LAGGED_SPLIT_ITERATIONS

    shifts = [float(k) for k in range(12)]
    split, factorizations, iterations = solve_sequence(shifts, "fieldsplit",
                                                       build=two_field_matrix)
    direct, _, _ = solve_sequence(shifts, "direct", build=two_field_matrix)
    print("iterations per step", iterations, "factorisations", factorizations)
    retried = [k for k, its in enumerate(iterations) if its > LAGGED_SPLIT_ITERATIONS]
    assert retried and all(factorizations[k] == 1 for k in retried)
    for a, b in zip(split, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


def test_fieldsplit_refreshes_a_drifting_scalar_lu_by_cost():
    """0.02 a step: the lagged iterations grow (5, 6, 7, ...); the scalar LU is refreshed
    once a lagged step costs more than the average step since it, before any attempt
    fails."""
    from fluidsurf.solver.linear.linear_solver import LAGGED_SPLIT_ITERATIONS

    shifts = [0.3 + 2e-2 * k for k in range(16)]
    split, factorizations, iterations = solve_sequence(shifts, "fieldsplit",
                                                       build=two_field_matrix)
    direct, _, _ = solve_sequence(shifts, "direct", build=two_field_matrix)
    print("iterations per step", iterations, "factorisations", factorizations)
    assert 1 < sum(factorizations) < 16
    assert max(iterations) < LAGGED_SPLIT_ITERATIONS
    for a, b in zip(split, direct):
        assert np.linalg.norm(a - b) <= 1e-10 * np.linalg.norm(b)


@pytest.mark.parametrize("method, scene", [("lagged-lu", "killing"), ("fieldsplit", "killing"),
                                           ("fieldsplit", "perturbed_sphere")])
def test_fast_run_matches_the_direct_run_to_1e_8(method, scene):
    """The fast paths against the direct path on short runs (h = 0.2, tau = 0.005, 40
    steps, default rtol: 1e-10 lagged-lu, 1e-12 fieldsplit): the Killing benchmark's
    transient and the perturbed sphere's start. After every step V, v and p agree to
    1e-8 relative (measured: lagged-lu 3.0e-9 with 19 factorisations; fieldsplit with
    the block LU 2.1e-9 and 1 on Killing, 2.9e-10 and 6 on the perturbed sphere;
    fieldsplit at rtol 1e-10 drifted to 2e-7), with fewer factorisations than steps."""
    from mpi4py import MPI

    from conftest import ROOT
    from fluidsurf.solver.scene.scene import load_scene
    from fluidsurf.solver.stepping.simulation import Simulation

    runs = {name: Simulation(load_scene(str(ROOT / "demos" / f"{scene}.toml"), [
        "surface.h=0.2", "time.tau=0.005", f'solver.method="{name}"']), MPI.COMM_SELF)
        for name in ("direct", method)}
    direct, fast = runs["direct"], runs[method]
    worst = 0.0
    for _ in range(40):
        direct.step()
        fast.step()
        for a, b in ((fast.V, direct.V), (fast.v, direct.v), (fast.p, direct.p)):
            worst = max(worst, np.abs(a.x.array - b.x.array).max() / np.abs(b.x.array).max())
    print("worst relative difference", worst, "factorisations", fast.solver.total.factorizations)
    assert worst <= 1e-8
    assert fast.solver.total.factorizations < 40 == direct.solver.total.factorizations


def test_solvers_read_their_options_and_leave_none_behind():
    """Each solver's options (fieldsplit's sub-solvers, a scene's petsc_options) live
    under its own prefix until its first solve has read them: PETSc's options database
    holds 512, which a test session's hundreds of solvers would otherwise exhaust."""
    n = 40
    splits = tuple(PETSc.IS().createGeneral(np.arange(slot, n, 2, dtype=PETSc.IntType),
                                            comm=PETSc.COMM_SELF) for slot in (0, 1))
    before = len(PETSc.Options().getAll())
    for _ in range(80):  # 80 x 8 options would overflow the database
        A = two_field_matrix(n, 0.3)
        solver = MonolithicSolver(A, "fieldsplit", splits=splits,
                                  petsc_options={"fieldsplit_v_pc_type": "sor"})
        b = A.createVecLeft()
        b.set(1.0)
        solver.solve(b, A.createVecRight())
    velocity, scalars = solver.sub_ksps
    assert velocity.getPC().getType() == "sor"  # the override
    assert scalars.getPC().getType() == "python"
    assert isinstance(scalars.getPC().getPythonContext(), VertexBlockLU)
    assert len(PETSc.Options().getAll()) == before
