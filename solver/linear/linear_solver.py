"""The monolithic linear solve: assembled block system, PETSc KSP, checks after each solve.

Methods (scene [solver] method):
    direct     MUMPS LU of every step's matrix (the reference).
    fieldsplit (the default where there is a tangential velocity) GMRES on the current
               matrix, right-preconditioned by a symmetric block Gauss-Seidel sweep
               (v*, scalars, v*; solver/linear/block_sweep.py, its blocks kept current by
               the fast assembly) over two groups of each vertex's unknowns: the
               tangential velocity v* (ILU(1), rebuilt every step; on several ranks on
               overlapping blocks, one per rank) and the scalar fields V, p, H (an
               LU, lagged like lagged-lu's below: refreshed when a lagged step
               costs more than the average step since that factorisation, or when
               GMRES does not converge within LAGGED_SPLIT_ITERATIONS). The scalar LU
               is PETSc's LU of vertex blocks in METIS's nested-dissection order
               (solver/linear/block_lu.py); on several ranks it is one per rank, on blocks
               that overlap by SCALAR_OVERLAP layers of vertices (ASM), so the scalar
               solve is exact only on one rank. The scalar block changes slowly even
               where the whole matrix does not, so its LU lags well where a lagged
               whole-system LU does not (docs/performance.md); V and p must share a
               block (the pressure is the multiplier of the area constraint: a sweep
               that separates them diverges). Each iteration is one triangular solve of
               the scalar block (hence the block LU, whose solve is the cheaper), two
               of v*'s ILU and three matrix products.
    lagged-lu  (the default with flow = "none") GMRES on the current matrix,
               right-preconditioned by a MUMPS LU of an earlier step's matrix; when
               GMRES does not converge within `refactor_iterations`, the step is solved
               again with a fresh factorisation, and the next 1, 2, 4, ... (at most
               MAX_BACKOFF) steps are factorised afresh before lagging is tried again.
               A lagged solve that converges but cost more than the average step
               since the last factorisation (that factorisation included), or needed
               all `refactor_iterations`, refreshes it at the next step: the refresh
               that keeps the average cost per step lowest while lagged steps grow
               dearer as the matrix drifts. The cost is counted, never timed: the
               floating-point operations PETSc logs in the solve (GMRES, the
               preconditioners, the block LU's factorisation and triangular solves),
               plus MUMPS's own count of its factorisation (RINFOG(3)) and 2 operations
               per factor entry (INFOG(9)) for each of its triangular solves, on the
               rank with the most. So every rank decides alike, and a run's
               trajectory does not depend on how fast the machine was at the time: two
               runs of a scene give the same numbers. Where the matrix changes slowly (the
               Killing benchmark's steady rotation) one factorisation serves many steps
               at a few iterations each; in a fast transient (the perturbed sphere's
               first peak) it falls back to a factorisation per step.
    Both GMRES methods test rtol on the unpreconditioned residual, so the answer is the
    direct solve's to that tolerance.
    petsc      only the scene's `petsc_options` (prefix-free), for experiments.
"""

from __future__ import annotations

import atexit
import dataclasses
import itertools
import weakref

import numpy as np
from mpi4py import MPI
from petsc4py import PETSc

from fluidsurf.solver.errors import SolverFailure
from fluidsurf.solver.linear.block_sweep import BlockSweep, SplitRows
from fluidsurf.solver.linear.petsc_capi import local_value_arrays


@dataclasses.dataclass
class SolveStats:
    iterations: int = 0
    factorizations: int = 0
    reason: int = 0


@dataclasses.dataclass
class _StepCost:
    """A lagged method's step: fresh factorisation or lagged, its counted cost (all its
    solves, floating-point operations) and its first solve's GMRES iterations."""
    fresh: bool
    cost: float
    iterations: int


_solver_numbers = itertools.count()
#: Lagged methods: the longest run of fresh factorisations between two attempts to lag.
MAX_BACKOFF = 32
#: fieldsplit: GMRES iterations allowed with a lagged scalar LU before it is refreshed
#: (and the step solved again), and with a fresh one before the solve has failed.
LAGGED_SPLIT_ITERATIONS = 30
FRESH_SPLIT_ITERATIONS = 200
#: fieldsplit's sub-solvers (solver/linear/block_sweep.py), preonly KSPs under the prefixes
#: fieldsplit_v_ and fieldsplit_scalars_ of the solver's (scene petsc_options override).
#: One rank: v* by ILU(1); the scalar block by PETSc's LU of vertex blocks in METIS's
#: nested-dissection order (solver/linear/block_lu.py: its triangular solve, paid every
#: iteration, is several times cheaper than MUMPS's).
SERIAL_SPLIT_OPTIONS = {
    "fieldsplit_v_pc_type": "ilu",
    "fieldsplit_v_pc_factor_levels": 1,
    "fieldsplit_scalars_pc_type": "python",
    "fieldsplit_scalars_pc_python_type": "fluidsurf.solver.linear.block_lu.VertexBlockLU",
}
#: Several ranks: v* by ILU(1) on one block per rank overlapping by one layer of vertices
#: (without the overlap, block Jacobi, the iterations grow with the ranks; with it they
#: hardly do); the scalar block likewise on one block per rank (ASM), but with
#: SCALAR_OVERLAP layers, each block solved by the one-rank block LU. 5 layers gave the
#: cheapest step of the overlaps measured on 2 ranks (fewer: more iterations and
#: refreshes), cheaper than the whole block gathered on every rank (PCREDUNDANT, which
#: repeats the whole solve on each) and than MUMPS's distributed LU (docs/performance.md,
#: "Size and ranks").
SCALAR_OVERLAP = 5
PARALLEL_SPLIT_OPTIONS = {
    "fieldsplit_v_pc_type": "asm",
    "fieldsplit_v_pc_asm_overlap": 1,
    "fieldsplit_v_sub_pc_type": "ilu",
    "fieldsplit_v_sub_pc_factor_levels": 1,
    "fieldsplit_scalars_pc_type": "asm",
    "fieldsplit_scalars_pc_asm_overlap": SCALAR_OVERLAP,
    "fieldsplit_scalars_sub_pc_type": "python",
    "fieldsplit_scalars_sub_pc_python_type": "fluidsurf.solver.linear.block_lu.VertexBlockLU",
}


class VertexInterleaving:
    """The block system renumbered so that the unknowns of each vertex are adjacent,
    within groups of fields.

    dolfinx's block matrix numbers a rank's dofs field by field (all V, then all v*, ...).
    MUMPS factorises the same matrix faster in vertex-interleaved order (the same
    fill-reducing ordering options; docs/performance.md); a single mixed space would
    interleave too, but its cell-dense sparsity (every field coupled to every other)
    makes the factorisation dearer still. The permutation only reorders each rank's owned
    dofs, so it costs one copy of the matrix values a step and no communication.

    groups: lists of field indices (block order); each rank's rows hold the first
    group's unknowns vertex by vertex, then the next group's (default: one group of all
    fields). fieldsplit groups v* apart from the scalar fields: each group is then a
    contiguous range of a rank's rows, so that serially its row block is a slice of the
    CSR arrays (solver/assembly/cell_assembly.py), and a block that is extracted (the scalar
    block at its LU's refreshes; every block without the fast assembly) comes out
    faster than the same rows spread through every vertex (docs/performance.md).
    """

    def __init__(self, A: PETSc.Mat, block_sizes: list[int], n_owned: int,
                 groups: list[list[int]] | None = None):
        groups = groups or [list(range(len(block_sizes)))]
        if sorted(f for group in groups for f in group) != list(range(len(block_sizes))):
            raise ValueError(f"the groups {groups} do not hold each of the "
                             f"{len(block_sizes)} fields once")
        self.block_sizes = list(block_sizes)
        self.groups = [list(group) for group in groups]
        # Field f's component c at a rank's owned vertex i (of n) has the local index
        # n * _group_start[f] + i * _group_width[f] + _place[f] + c.
        self._group_start, self._group_width, self._place = {}, {}, {}
        self._group_spans = []  # per group: (start, width), in unknowns per vertex
        start = 0
        for group in groups:
            width = sum(block_sizes[f] for f in group)
            place = 0
            for f in group:
                self._group_start[f], self._group_width[f], self._place[f] = start, width, place
                place += block_sizes[f]
            self._group_spans.append((start, width))
            start += width
        self.n_owned = n_owned
        comm = A.getComm().tompi4py()
        # Every rank's first vertex and owned vertices (the fast assembly numbers other
        # ranks' vertices too).
        counts = np.asarray(comm.allgather(n_owned))
        self._rank_vertex_starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self._rank_vertex_counts = counts
        new_of_old = [self._local_index(np.arange(n_owned), f)[:, None] + np.arange(bs)
                      for f, bs in enumerate(block_sizes)]
        # order[k]: the block system's local index of the k-th interleaved unknown.
        self.order = np.argsort(np.concatenate([x.ravel() for x in new_of_old])).astype(
            PETSc.IntType)
        start = A.getOwnershipRange()[0]
        self.rows = PETSc.IS().createGeneral(start + self.order, comm=A.getComm())
        # PETSc 3.18's MPIAIJ submatrix is wrong for an unsorted permutation when the
        # row and column IS are the same object, and with MAT_REUSE_MATRIX (products
        # off by 20 % on 2 ranks; tests/test_solver.py compares 1 and 2 ranks): use an
        # equal but separate column IS, and copy a fresh submatrix's values each step.
        self.columns = self.rows.duplicate()
        self.matrix = A.createSubMatrix(self.rows, self.columns)
        # Serial: a CSR matrix on arrays of our own, so that values (the CSR value array)
        # can be assembled into directly (solver/assembly/cell_assembly.py). None in parallel.
        self.values = None
        if A.getComm().getSize() == 1:
            indptr, indices, values = self.matrix.getValuesCSR()
            self.matrix.destroy()
            self.matrix = PETSc.Mat().createAIJWithArrays(
                A.getSize(), (indptr, indices, values), comm=PETSc.COMM_SELF)
            self.matrix.assemble()
            self.values = values
        self.rhs, self.solution = self.matrix.createVecs()

    def _local_index(self, vertices: np.ndarray, field: int, n_owned: int | None = None):
        """The local index of field's first component at owned vertices (numbered from 0
        on a rank with n_owned vertices, default this one)."""
        n = self.n_owned if n_owned is None else n_owned
        return (n * self._group_start[field] + vertices * self._group_width[field]
                + self._place[field])

    def global_index(self, vertices: np.ndarray, field: int) -> np.ndarray:
        """The global interleaved index of field's first component at vertices given by
        their global numbers (owned by any rank)."""
        vertices = np.asarray(vertices, dtype=np.int64)
        rank = np.searchsorted(self._rank_vertex_starts, vertices, side="right") - 1
        starts = self._rank_vertex_starts[rank]
        row_starts = sum(self.block_sizes) * starts  # a rank's rows: its vertices' unknowns
        return row_starts + self._local_index(vertices - starts, field,
                                              self._rank_vertex_counts[rank])

    def group_positions(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of global interleaved rows (of any rank): the group each is in, and its index
        in the group's own numbering (the group's rows of rank 0, then rank 1, ...: the
        numbering of a matrix of the group's rows alone)."""
        rows = np.asarray(rows, dtype=np.int64)
        vertex_starts = self._rank_vertex_starts
        row_starts = sum(self.block_sizes) * vertex_starts
        rank = np.searchsorted(row_starts, rows, side="right") - 1
        local, counts = rows - row_starts[rank], self._rank_vertex_counts[rank]
        group, index = np.full(rows.shape, -1), np.zeros(rows.shape, dtype=np.int64)
        for g, (start, width) in enumerate(self._group_spans):
            inside = (local >= counts * start) & (local < counts * (start + width))
            group[inside] = g
            index[inside] = (width * vertex_starts[rank[inside]]
                             + local[inside] - counts[inside] * start)
        return group, index

    def group_width(self, group: int) -> int:
        """A group's unknowns per vertex (consecutive in the group's numbering)."""
        return self._group_spans[group][1]

    def group_sizes(self, group: int) -> tuple[int, int]:
        """A group's (local, global) number of rows."""
        width = self.group_width(group)
        return width * self.n_owned, width * int(self._rank_vertex_counts.sum())

    def field_rows(self, fields) -> PETSc.IS:
        """The owned rows of the interleaved matrix that hold the given fields' unknowns
        (global indices, sorted; a stride IS where they are contiguous)."""
        local = np.sort(np.concatenate([
            (self._local_index(np.arange(self.n_owned), f)[:, None]
             + np.arange(self.block_sizes[f])).ravel() for f in fields]))
        start = self.matrix.getOwnershipRange()[0]
        comm = self.matrix.getComm()
        contiguous = len(local) > 0 and local[-1] - local[0] == len(local) - 1
        if comm.tompi4py().allreduce(contiguous, op=MPI.LAND):  # IS creation is collective
            return PETSc.IS().createStride(len(local), start + int(local[0]), 1, comm=comm)
        return PETSc.IS().createGeneral((start + local).astype(PETSc.IntType), comm=comm)

    def group_rows(self) -> tuple[PETSc.IS, ...]:
        """Each group's owned rows (field_rows of its fields)."""
        return tuple(self.field_rows(group) for group in self.groups)

    def use_matrix(self, matrix: PETSc.Mat) -> None:
        """Take another matrix of the same interleaved layout as the one to solve with
        (the parallel fast assembly's); the submatrix built here is released."""
        if matrix is self.matrix:
            return
        if (matrix.getSizes() != self.matrix.getSizes()
                or matrix.getOwnershipRange() != self.matrix.getOwnershipRange()):
            raise ValueError("the matrix does not have the interleaved layout")
        self.matrix.destroy()
        self.matrix = matrix

    def update_matrix(self, A: PETSc.Mat) -> None:
        """Copy the block matrix's values into the interleaved one."""
        fresh = A.createSubMatrix(self.rows, self.columns)
        fresh.copy(self.matrix, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
        fresh.destroy()

    def to_interleaved(self, block: PETSc.Vec, interleaved: PETSc.Vec) -> None:
        """Owned entries of a block vector -> an interleaved vector."""
        interleaved.array[:] = block.array_r[self.order]

    def to_block(self, interleaved: PETSc.Vec, block: PETSc.Vec) -> None:
        """An interleaved vector -> the owned entries of a block vector."""
        block.array[self.order] = interleaved.array_r


#: One-rank solvers not yet destroyed. PETSc objects still alive when the interpreter
#: finalises are destroyed later, by PetscFinalize; a python PC (solver/linear/block_lu.py, the
#: one-rank default) in them then calls into a finalised interpreter and crashes the
#: exit. So they go before it. Not on several ranks: a destroy is collective there, and
#: the ranks' garbage collectors free objects in different orders (a rank destroying
#: its solver while the other runs petsc4py's collective garbage clean-up deadlocks);
#: petsc4py's own clean-up, while Python still runs, serves them.
_live_solvers: weakref.WeakSet = weakref.WeakSet()


@atexit.register
def _destroy_live_solvers() -> None:
    for solver in list(_live_solvers):
        solver.destroy()


class MonolithicSolver:
    """A KSP for the block matrix A, set up once and reused every step.

    Scene PETSc options go into the global options database under a prefix of this
    solver's own (MUMPS reads its mat_mumps_* options only at the first factorisation),
    so they never leak into another solver of the same process.
    """

    def __init__(self, A: PETSc.Mat, method: str = "lagged-lu", rtol: float = 1e-10,
                 refactor_iterations: int = 4, petsc_options: dict | None = None,
                 prefix: str | None = None, step_cost=None,
                 splits: tuple[PETSc.IS, PETSc.IS] | None = None, scalars_per_vertex: int = 1,
                 split_rows: SplitRows | None = None, v_per_vertex: int = 1):
        """splits (fieldsplit only): the rows of the tangential velocity and of the
        scalar fields, `v_per_vertex` and `scalars_per_vertex` consecutive rows per
        vertex (with v_per_vertex > 1 v*'s blocks are kept in vertex blocks:
        SplitRows.extract);
        split_rows: their blocks kept current by the assembly (its groups are then the
        splits; without it the blocks are extracted from A at every set-up)."""
        prefix = prefix or f"fluidsurf{next(_solver_numbers)}_"
        self.A = A
        self.method = method
        self.split_rows = self._scalar_block = None  # fieldsplit's
        self._owns_split_rows = False
        self.sub_ksps: tuple[PETSc.KSP, ...] = ()  # fieldsplit's: v*'s, the scalar fields'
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
            # A lagged attempt stops at refactor_iterations: past that a fresh
            # factorisation is cheaper than more iterations.
            _set_gmres(ksp, rtol, refactor_iterations)
            pc.setType("lu")
            pc.setFactorSolverType("mumps")
        elif method == "fieldsplit":
            if split_rows is not None:
                splits = split_rows.groups
            if splits is None or min(split.getSize() for split in splits) == 0:
                raise ValueError("fieldsplit needs the rows of the tangential velocity and "
                                 "of at least one scalar field")
            _set_gmres(ksp, rtol, FRESH_SPLIT_ITERATIONS)
            if split_rows is None:
                per_vertex = None if v_per_vertex == 1 else (v_per_vertex, scalars_per_vertex)
                split_rows, self._owns_split_rows = SplitRows.extract(A, splits, per_vertex), True
            self.split_rows = split_rows
            # The scalar block is copied out only when its LU is refreshed (a few steps
            # in a transient), not every step.
            self._scalar_block = split_rows.scalar_block()
            self.sub_ksps = tuple(
                self._sub_ksp(A.getComm(), f"{prefix}fieldsplit_{name}_", operator)
                for name, operator in (("v", split_rows.v_block), ("scalars", self._scalar_block)))
            pc.setType("python")
            pc.setPythonContext(BlockSweep(split_rows, *self.sub_ksps))
        options = PETSc.Options()
        defaults = {}
        if method == "fieldsplit":
            serial = A.getComm().getSize() == 1
            block_lu_prefix = "fieldsplit_scalars_" if serial else "fieldsplit_scalars_sub_"
            defaults = {**(SERIAL_SPLIT_OPTIONS if serial else PARALLEL_SPLIT_OPTIONS),
                        f"{block_lu_prefix}pc_vertex_block_size": scalars_per_vertex}
        # Kept until the first solve has read them (sub-solvers and MUMPS read theirs at
        # their first set-up), then deleted: PETSc's options database holds 512.
        self._option_names = [f"{prefix}{key}" for key in {**defaults, **(petsc_options or {})}]
        for key, value in {**defaults, **(petsc_options or {})}.items():
            options[f"{prefix}{key}"] = value
        ksp.setFromOptions()
        for sub_ksp in self.sub_ksps:
            sub_ksp.setFromOptions()
        self.ksp = ksp
        self._fresh_ksp = None
        # The PC whose factorisation lags (lagged-lu: the whole system's LU; fieldsplit:
        # the scalar block's) and the iteration limit of a lagged attempt.
        self._lagged_pc, self._attempt_limit = pc, refactor_iterations
        if method == "fieldsplit":
            self._lagged_pc = self.sub_ksps[1].getPC()
            self._attempt_limit = LAGGED_SPLIT_ITERATIONS
        if method == "lagged-lu":
            # Steps with a fresh factorisation solve exactly with it: a preonly KSP on
            # the same PC, which saves GMRES's residuals and matrix products.
            fresh = PETSc.KSP().create(A.getComm())
            fresh.setType("preonly")
            fresh.setPC(pc)
            fresh.setOperators(A)
            self._fresh_ksp = fresh
        self._factored = False
        # lagged-lu: A's values when it was last factorised (a restart factorises them).
        self._held_values: np.ndarray | None = None
        self._direct_steps_left = 0   # lagged methods: steps to factorise before lagging again
        self._backoff = 1
        #: Lagged methods: factorise afresh at every step (a new matrix), not by the cost
        #: rule. For benchmarks of the preconditioner itself (bench/iterations.py): the
        #: iterations then do not depend on measured times.
        self.refresh_every_step = False
        # Lagged methods: cost and steps since the last fresh factorisation (included). The
        # cost of a solve is its counted operations (_counted_cost) unless
        # `step_cost(fresh, iterations, operations)` models it (tests of the policy).
        self._cycle_cost, self._cycle_steps = 0.0, 0
        self._step: _StepCost | None = None  # the step being solved, booked at the next
        self._step_cost = step_cost or (lambda fresh, iterations, operations: operations)
        self._comm = A.getComm().tompi4py()
        if self._comm.size == 1:
            _live_solvers.add(self)

    @staticmethod
    def _sub_ksp(comm, prefix: str, operator: PETSc.Mat) -> PETSc.KSP:
        """A preonly KSP on operator under prefix (its PC from the options there)."""
        ksp = PETSc.KSP().create(comm)
        ksp.setOptionsPrefix(prefix)
        ksp.setType("preonly")
        ksp.setOperators(operator)
        return ksp

    def destroy(self) -> None:
        """Release the PETSc objects (also done at exit)."""
        # A caller may still hold one of the python PCs (ksp.getPC()), which then
        # outlives this destroy and, at exit, PetscFinalize: its Python implementation
        # would be called in a finalised interpreter (a segfault). Dropping it now
        # (PCSetType destroys the old type) leaves such a PC harmless.
        for ksp in (self.ksp, *self.sub_ksps):
            # (a KSP destroyed before, by an earlier destroy, has no handle)
            if ksp.handle and ksp.getPC().getType() == PETSc.PC.Type.PYTHON:
                ksp.getPC().setType(PETSc.PC.Type.NONE)
        for obj in (self._lagged_pc, self._fresh_ksp, self.ksp, *self.sub_ksps,
                    self._scalar_block):
            if obj is not None:
                obj.destroy()
        if self._owns_split_rows:
            self.split_rows.destroy()
        self.sub_ksps, self._owns_split_rows = (), False
        _live_solvers.discard(self)

    def _close_step(self) -> None:
        """Book the finished step (all its solves) in its factorisation's cycle: a fresh
        step opens a cycle; a lagged step that cost more than the cycle's average step
        (itself included), or needed all `_attempt_limit` iterations (the next attempt
        would likely fail), refreshes the factorisation at the next step. Deciding on
        the whole step counts the volume multiplier's second solve on both sides."""
        step, self._step = self._step, None
        if step is None:
            return
        if step.fresh:
            self._cycle_cost, self._cycle_steps = step.cost, 1
            return
        self._cycle_cost += step.cost
        self._cycle_steps += 1
        if (step.cost > self._cycle_cost / self._cycle_steps
                or step.iterations >= self._attempt_limit):
            self._direct_steps_left = max(self._direct_steps_left, 1)

    def _counted_cost(self, operations_before: float, fresh: bool, iterations: int) -> float:
        """The operations of one solve since PETSc's count was operations_before, with
        MUMPS's (which PETSc does not count) added, on the rank with the most."""
        operations = PETSc.Log.getFlops() - operations_before
        pc = self._lagged_pc
        if self.method == "lagged-lu" and pc.getFactorSolverType() == "mumps":
            factor = pc.getFactorMatrix()
            if fresh:
                operations += factor.getMumpsRinfog(3)
            operations += 2.0 * factor.getMumpsInfog(9) * (iterations + 1)
        if self._comm.size > 1:
            operations = self._comm.allreduce(operations, op=MPI.MAX)
        return operations

    # -- what a restart carries (solver/formats/state.py) ------------------------------------

    def policy_state(self) -> tuple[list[int], list[float], np.ndarray | None]:
        """Everything the next steps' decisions and results depend on: the counters
        (integers), the cycle's costs (floats), and this rank's values of the matrix the
        held factorisation was computed from (None: nothing held, or a method without
        one). A new solver given them (restore_policy_state) factorises those values
        and goes on exactly as this one would."""
        step = self._step
        counters = [self._direct_steps_left, self._backoff, self.total.iterations,
                    self.total.factorizations, int(self._factored), self._cycle_steps,
                    int(step is not None), int(step is not None and step.fresh),
                    step.iterations if step is not None else 0]
        costs = [self._cycle_cost, step.cost if step is not None else 0.0]
        values = None
        if self._factored and self.method == "fieldsplit":
            values = _values_of(self._scalar_block)
        elif self._factored and self.method == "lagged-lu":
            values = self._held_values
        return counters, costs, values

    def restore_policy_state(self, counters: list[int], costs: list[float],
                             values: np.ndarray | None) -> None:
        """Continue from policy_state() of the solver of the run that wrote a state.
        values None with a held factorisation (a state written on another number of
        ranks): factorise afresh at the next step instead, which is not bit-exact."""
        (self._direct_steps_left, self._backoff, self.total.iterations,
         self.total.factorizations, factored, self._cycle_steps, pending, fresh,
         iterations) = counters
        self._cycle_cost = costs[0]
        self._step = _StepCost(bool(fresh), costs[1], iterations) if pending else None
        if not factored or self.method not in ("fieldsplit", "lagged-lu"):
            return
        if values is None:
            self._direct_steps_left = max(self._direct_steps_left, 1)
            return
        held = self._scalar_block if self.method == "fieldsplit" else self.A
        parts = local_value_arrays(held)
        if sum(len(part) for part in parts) != len(values):
            raise ValueError(f"the held factorisation's matrix has "
                             f"{sum(len(part) for part in parts)} values on this rank, the "
                             f"state {len(values)}")
        offset = 0
        for part in parts:
            part[:] = values[offset: offset + len(part)]
            offset += len(part)
        held.stateIncrease()
        # Factorised now, so that the next step's counted cost is a lagged step's, as in
        # the run that wrote the state (lagged-lu: A is assembled anew each step).
        self._lagged_pc.setReusePreconditioner(False)
        if self.method == "lagged-lu":
            self._held_values = values.copy()
            self._lagged_pc.setUp()
        else:
            self.sub_ksps[1].setUp()
        self._factored = True

    def _hold_values(self) -> None:
        """lagged-lu: keep A's values as they are factorised (policy_state)."""
        if self.method == "lagged-lu":
            self._held_values = _values_of(self.A)

    def _solve_once(self, b, x, ksp=None):
        ksp = ksp or self.ksp
        ksp.solve(b, x)
        return ksp.getConvergedReason(), max(ksp.getIterationNumber(), 1)

    def _solve_lagged(self, b, x, lagging: bool, attempt: bool):
        """One solve of lagged-lu or fieldsplit: with the held factorisation (lagging)
        or a fresh one; an attempt (lagging on a new matrix) has the lower limit."""
        if self.method == "fieldsplit":
            if not lagging:
                self.split_rows.scalar_block(self._scalar_block)
            self.ksp.setTolerances(
                max_it=self._attempt_limit if attempt else FRESH_SPLIT_ITERATIONS)
            return self._solve_once(b, x)
        return self._solve_once(b, x, None if lagging else self._fresh_ksp)

    def solve(self, b: PETSc.Vec, x: PETSc.Vec, same_matrix: bool = False) -> SolveStats:
        """Solve A x = b (x holds the initial guess); raises SolverFailure.

        same_matrix: A has not changed since the last solve (a second right-hand side
        in the same step), so a lagged method neither refactorises nor counts an attempt.
        """
        try:
            return self._solve(b, x, same_matrix)
        finally:
            options = PETSc.Options()
            for name in self._option_names:
                options.delValue(name)
            self._option_names = []

    def _solve(self, b: PETSc.Vec, x: PETSc.Vec, same_matrix: bool) -> SolveStats:
        stats = SolveStats()
        pc = self._lagged_pc
        if self.method in ("lagged-lu", "fieldsplit"):
            if not same_matrix:
                self._close_step()
            lagging = self._factored and (same_matrix or (self._direct_steps_left == 0
                                                          and not self.refresh_every_step))
            pc.setReusePreconditioner(lagging)
            if not lagging:
                stats.factorizations += 1
                self._direct_steps_left = max(self._direct_steps_left - 1, 0)
                self._hold_values()
            attempt = lagging and not same_matrix
            guess = x.copy() if attempt else None  # for a retry after a failed attempt
            start = PETSc.Log.getFlops()
            reason, its = self._solve_lagged(b, x, lagging, attempt)
            stats.iterations += its
            cost = self._step_cost(not lagging, its,
                                   self._counted_cost(start, not lagging, its))
            if same_matrix:
                self._step.cost += cost  # a second right-hand side of this step
            else:
                self._step = _StepCost(fresh=not lagging, cost=cost, iterations=its)
            if attempt:
                if reason <= 0:
                    # The lagged factorisation no longer fits: refactorise and solve again,
                    # and factorise afresh for the next `backoff` steps before trying to
                    # lag again (doubling while it keeps failing: in a fast transient
                    # the matrix changes too much from step to step to be worth it).
                    pc.setReusePreconditioner(False)
                    stats.factorizations += 1
                    self._hold_values()
                    guess.copy(x)
                    start = PETSc.Log.getFlops()
                    reason, its = self._solve_lagged(b, x, False, False)
                    stats.iterations += its
                    self._step = _StepCost(fresh=True, iterations=its, cost=self._step_cost(
                        True, its, self._counted_cost(start, True, its)))
                    self._direct_steps_left = self._backoff
                    self._backoff = min(2 * self._backoff, MAX_BACKOFF)
                else:
                    self._backoff = 1
                guess.destroy()
            self._factored = True
        else:
            reason, its = self._solve_once(b, x)
            stats.iterations += its
            stats.factorizations += 0 if same_matrix else 1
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


def _values_of(matrix: PETSc.Mat) -> np.ndarray:
    """A copy of this rank's values of an AIJ / BAIJ matrix, in PETSc's storage order."""
    return np.concatenate([part.copy() for part in local_value_arrays(matrix)])


def _set_gmres(ksp: PETSc.KSP, rtol: float, max_it: int) -> None:
    """GMRES, right-preconditioned (so rtol is on the true residual), from the guess in x."""
    ksp.setType("gmres")
    ksp.setGMRESRestart(200)
    ksp.setPCSide(PETSc.PC.Side.RIGHT)
    ksp.setNormType(PETSc.KSP.NormType.UNPRECONDITIONED)
    ksp.setTolerances(rtol=rtol, atol=1e-50, max_it=max_it)
    ksp.setInitialGuessNonzero(True)


def _reason_name(reason: int) -> str:
    for name in dir(PETSc.KSP.ConvergedReason):
        if not name.startswith("_") and getattr(PETSc.KSP.ConvergedReason, name) == reason:
            return name
    return "unknown"
