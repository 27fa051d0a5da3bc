"""The monolithic linear solve: assembled block system, PETSc KSP, checks after each solve.

Methods (scene [solver] method):
    direct     MUMPS LU of every step's matrix (robust reference, slow).
    lagged-lu  GMRES on the current matrix, right-preconditioned by a MUMPS LU of an
               earlier step's matrix; refactorised when GMRES needs more than
               `refactor_iterations` iterations or fails. The matrix changes slowly
               from step to step, so one factorisation serves many steps; rtol is on
               the unpreconditioned residual, so the answer matches the direct solve
               to that tolerance.
    petsc      only the scene's `petsc_options` (prefix-free), for experiments.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
from petsc4py import PETSc


class SolverFailure(RuntimeError):
    """The linear solve did not converge or gave a non-finite solution."""


@dataclasses.dataclass
class SolveStats:
    iterations: int = 0
    factorizations: int = 0
    reason: int = 0


_solver_numbers = itertools.count()


class MonolithicSolver:
    """A KSP for the block matrix A, set up once and reused every step.

    Scene PETSc options go into the global options database under a prefix of this
    solver's own (MUMPS reads its mat_mumps_* options only at the first factorisation),
    so they never leak into another solver of the same process.
    """

    def __init__(self, A: PETSc.Mat, method: str = "lagged-lu", rtol: float = 1e-10,
                 refactor_iterations: int = 30, petsc_options: dict | None = None,
                 prefix: str | None = None):
        prefix = prefix or f"fluidsurf{next(_solver_numbers)}_"
        self.A = A
        self.method = method
        self.refactor_iterations = refactor_iterations
        self.total = SolveStats()
        ksp = PETSc.KSP().create(A.getComm())
        ksp.setOptionsPrefix(prefix)
        ksp.setOperators(A)
        pc = ksp.getPC()
        if method == "direct":
            ksp.setType("preonly")
            pc.setType("lu")
            pc.setFactorSolverType("mumps")
        elif method == "lagged-lu":
            ksp.setType("gmres")
            ksp.setGMRESRestart(200)
            ksp.setPCSide(PETSc.PC.Side.RIGHT)
            ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
            ksp.setTolerances(rtol=rtol, atol=1e-50, max_it=4 * refactor_iterations + 50)
            ksp.setInitialGuessNonzero(True)
            pc.setType("lu")
            pc.setFactorSolverType("mumps")
        options = PETSc.Options()
        for key, value in (petsc_options or {}).items():
            options[f"{prefix}{key}"] = value
        ksp.setFromOptions()
        self.ksp = ksp
        self._factored = False

    def _solve_once(self, b, x):
        self.ksp.solve(b, x)
        return self.ksp.getConvergedReason(), self.ksp.getIterationNumber()

    def solve(self, b: PETSc.Vec, x: PETSc.Vec) -> SolveStats:
        """Solve A x = b (x holds the initial guess); raises SolverFailure."""
        stats = SolveStats()
        pc = self.ksp.getPC()
        if self.method == "lagged-lu":
            refactor = not self._factored
            pc.setReusePreconditioner(not refactor)
            if refactor:
                stats.factorizations += 1
            guess = x.copy()
            reason, its = self._solve_once(b, x)
            stats.iterations += its
            if (reason <= 0 or its > self.refactor_iterations) and not refactor:
                # The lagged factorisation no longer fits: refactorise and solve again.
                pc.setReusePreconditioner(False)
                stats.factorizations += 1
                guess.copy(x)
                reason, its = self._solve_once(b, x)
                stats.iterations += its
            self._factored = True
            guess.destroy()
        else:
            reason, its = self._solve_once(b, x)
            stats.iterations += max(its, 1)
            stats.factorizations += 1
        stats.reason = reason
        self.total.iterations += stats.iterations
        self.total.factorizations += stats.factorizations
        if reason <= 0:
            raise SolverFailure(f"KSP did not converge (reason {reason}: "
                                f"{_reason_name(reason)}) after {stats.iterations} iterations")
        if not np.all(np.isfinite(x.array_r)):
            raise SolverFailure("the solution has non-finite entries (MUMPS reports success "
                                "with NaNs on a singular or overflowing system)")
        return stats


def _reason_name(reason: int) -> str:
    for name in dir(PETSc.KSP.ConvergedReason):
        if not name.startswith("_") and getattr(PETSc.KSP.ConvergedReason, name) == reason:
            return name
    return "unknown"
