"""The lagged-LU solver: one factorisation while the matrix changes slowly, fresh ones
(with back-off) when it does not, and always the direct solve's answer to rtol."""

import numpy as np
import pytest
from petsc4py import PETSc

from fluidsurf.solver.linear_solver import MonolithicSolver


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
    """The policy's cost model in these tests, instead of wall time (noise at this size):
    a fresh factorisation costs `factorization_cost` iterations."""
    return lambda fresh, iterations, seconds: factorization_cost * fresh + iterations


def solve_sequence(shifts, method, factorization_cost=20.0):
    n = 200
    A = matrix(n, shifts[0])
    solver = MonolithicSolver(A, method, rtol=1e-12, refactor_iterations=8,
                              step_cost=modelled_cost(factorization_cost))
    b = A.createVecLeft()
    b.setArray(np.sin(np.arange(n)))
    solutions, factorizations, iterations = [], [], []
    for shift in shifts:
        matrix(n, shift).copy(A, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        x = A.createVecRight()
        stats = solver.solve(b, x)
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


def test_lagged_lu_run_matches_the_direct_run_to_1e_8():
    """The fast path against the direct path on a short run of the Killing benchmark
    (h = 0.2, tau = 0.005, 40 steps into its transient, default rtol 1e-10): after every
    step V, v and p agree to 1e-8 relative (measured: 3.0e-9), with fewer factorisations
    than steps (measured: 19 in 40)."""
    from mpi4py import MPI

    from conftest import ROOT
    from fluidsurf.solver.scene import load_scene
    from fluidsurf.solver.simulation import Simulation

    runs = {method: Simulation(load_scene(str(ROOT / "demos" / "killing.toml"), [
        "surface.h=0.2", "time.tau=0.005", f'solver.method="{method}"']), MPI.COMM_SELF)
        for method in ("direct", "lagged-lu")}
    direct, lagged = runs["direct"], runs["lagged-lu"]
    worst = 0.0
    for _ in range(40):
        direct.step()
        lagged.step()
        for a, b in ((lagged.V, direct.V), (lagged.v, direct.v), (lagged.p, direct.p)):
            worst = max(worst, np.abs(a.x.array - b.x.array).max() / np.abs(b.x.array).max())
    print("worst relative difference", worst, "factorisations", lagged.solver.total.factorizations)
    assert worst <= 1e-8
    assert lagged.solver.total.factorizations < 40 == direct.solver.total.factorizations
