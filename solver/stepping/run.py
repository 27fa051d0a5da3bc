"""Run a scene: the time loop with output, progress, and failure handling.

How a run ends (provenance.json "status", the exit code of `fluidsurf run`):

    done         t_end reached (the last step is shortened to land on it)          0
    failed       a step failed: KSP not converged, non-finite values, a surface   3
                 that fails the scene's [checks] (solver/stepping/checks.py, after every
                 step), or an adaptive run past [time] max_steps
    interrupted  SIGINT (Ctrl-C) or SIGTERM (timeout, kill, a scheduler, mpirun   130 / 143
                 passing on Ctrl-C): the step in progress is finished and recorded
    (bad input: refused before any work, nothing written)                         2

A failed or interrupted run keeps its output: measures.csv, the surface frames and
their .pvd index, the plots and provenance.json (with the step, t and the error) agree
with each other, and state.npz is the last good state (a state that fails a check is
never recorded; an interrupted run records the step it reached). A second signal
stops at once, keeping the output of the last output step.
"""

from __future__ import annotations

import pathlib
import signal
import sys
import threading
import time

from mpi4py import MPI

from fluidsurf.solver.errors import RunInterrupted, SimulationFailure
from fluidsurf.solver.formats.state import check_state_scene, read_state
from fluidsurf.solver.output.run_output import RunOutput, check_output_folder
from fluidsurf.solver.scene.scene import Scene, step_count
from fluidsurf.solver.stepping.checks import SurfaceChecker, curvature_mismatch
from fluidsurf.solver.stepping.simulation import Simulation


def _progress_line(row: dict, per_step: float, remaining_steps: int, area0: float) -> str:
    eta = per_step * remaining_steps
    return (f"step {row['step']:6d}  t {row['t']:8.4f}  E_N {row['E_N']:.4e}  "
            f"E_T {row['E_T']:.4e}  sigma_S {row['sigma_S']:.4e}  "
            f"dA/A0 {row['area'] / area0 - 1:+.2e}  drift {row['normal_drift_deg']:5.2f} deg  "
            f"its {row['ksp_its']:3d}  {1e3 * per_step:7.1f} ms/step  ETA {eta:7.1f} s")


class StopSignals:
    """SIGINT and SIGTERM while a run is on: before the time loop they stop it at once;
    in the loop the first is held until the step in progress is done (`requested`), a
    second stops it at once. The previous handlers come back on exit."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.received = 0      # the first held signal's number
        self.deferred = False  # in the time loop: hold the first signal
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for number in self.SIGNALS:
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def __exit__(self, *exc):
        for number, handler in self._previous.items():
            signal.signal(number, handler)
        return False

    def _handle(self, number, frame):
        if self.deferred and not self.received:
            self.received = number
            return
        raise RunInterrupted(number, f"stopped by {signal.Signals(number).name}")

    def requested(self, comm: MPI.Comm) -> int:
        """The signal held on any rank (0: none): every rank stops at the same step."""
        if comm.size == 1:
            return self.received
        return comm.allreduce(self.received, op=MPI.MAX)


def run_scene(scene: Scene, out_dir: str, comm: MPI.Comm = MPI.COMM_WORLD,
              progress: bool = True, command: list[str] | None = None,
              on_output=None, overwrite: bool = False,
              restart: str | None = None) -> list[dict]:
    """Run `scene` to t_end writing into out_dir; returns the measure rows.

    on_output(simulation, row), if given, is called (collectively) at every output step,
    e.g. by a demo that records slices of the surface. An out_dir that already holds a
    run is refused (before any work) unless overwrite is set; with it, the earlier run's
    files are removed. restart: a state.npz of an earlier run of the same scene to
    continue from (checked against the scene before any work; t_end may be later).
    Raises SimulationFailure (status "failed") or RunInterrupted (status "interrupted")
    after closing the output.
    """
    state = None
    if restart:
        state = read_state(restart)
        check_state_scene(state, scene)
    check_output_folder(out_dir, overwrite, comm)
    with StopSignals() as stop:
        return _run(scene, out_dir, comm, progress, command, on_output, overwrite, state, stop)


def _run(scene, out_dir, comm, progress, command, on_output, overwrite, state, stop):
    start = time.perf_counter()
    simulation = Simulation(scene, comm)
    if state is not None:
        simulation.restore(state)
    checker = SurfaceChecker(scene.checks, simulation)
    # From here a signal is held to the end of the step, so that the output it stops
    # is consistent.
    stop.deferred = True
    output = RunOutput(out_dir, simulation, command, checker, overwrite=overwrite)
    settings = scene.output
    pvd_every = settings.pvd_every or settings.every
    timing = scene.time
    t_end, tau, adaptive = timing.t_end, timing.tau, timing.adaptive
    talk = progress and comm.rank == 0
    # A step that would pass t_end by less than this lands on it instead.
    landing = 1e-9 * tau

    def finished() -> bool:
        return simulation.t >= t_end - landing

    def next_tau() -> float | None:
        """The step's size: the scene's (None), or shortened to land on t_end. A step that
        ends within `landing` of t_end is not changed, so that a run to t_end takes the
        same steps as the first part of a longer run."""
        size = simulation.tau if adaptive else tau
        if simulation.t + size > t_end + landing:
            return t_end - simulation.t
        return None

    def record(last: bool = False):
        """Measures, frame and state of the current step (every output step; `last`: the
        run ends here, which always gets a frame)."""
        written = time.perf_counter()
        row = simulation.measures()
        row["curvature_mismatch"] = curvature_mismatch(simulation)
        checker.check_measures(row)  # before anything of this state is written
        row["wall_s"] = time.perf_counter() - start
        output.write_measures(row)
        if simulation.step_index % pvd_every == 0 or finished() or last:
            output.write_surface()
        if settings.checkpoint:
            output.write_state()
        if on_output is not None:
            on_output(simulation, row)
        simulation.times.output += time.perf_counter() - written
        return row

    area0 = simulation.parameters.A0.value
    if talk:
        stepping = (f"adaptive steps from tau = {tau:g} (tolerance {timing.tolerance:g})"
                    if adaptive else f"{step_count(timing)} steps of tau = {tau:g}")
        print(f"fluidsurf: {scene.source}: {simulation.A.getSize()[0]} unknowns "
              f"({', '.join(simulation.fields)}), {stepping}, "
              f"preset {simulation.numerics.preset}, {comm.size} rank(s)", flush=True)
        if tau > t_end:
            print(f"fluidsurf: tau = {tau:g} is larger than t_end = {t_end:g}: one step of "
                  f"{t_end:g}", flush=True)
    loop_start, first_step = None, simulation.step_index
    recorded_step = None
    try:
        checker.check()  # the initial (or restored) surface
        row = record()
        recorded_step = simulation.step_index
        loop_start = time.perf_counter()
        while not finished():
            if stop.requested(comm):
                break
            if adaptive and simulation.step_index - first_step >= timing.max_steps:
                raise SimulationFailure(
                    f"step {simulation.step_index} (t = {simulation.t:.6g}): adaptive stepping "
                    f"took [time] max_steps = {timing.max_steps} steps and t_end = {t_end:g} is "
                    f"not reached (tau = {simulation.tau:.3g}); raise max_steps or tau_min")
            simulation.step(next_tau())
            checker.check()  # raises on a broken surface, before it is recorded
            if simulation.step_index % settings.every == 0 or finished():
                row = record()
                recorded_step = simulation.step_index
                per_step = (time.perf_counter() - loop_start) / (simulation.step_index - first_step)
                remaining = (t_end - simulation.t) / simulation.tau
                if talk:
                    print(_progress_line(row, per_step, int(remaining), area0), flush=True)
        number = stop.requested(comm) if not finished() else 0
        if number:
            # The step reached is recorded, so that the measures, the frames and the
            # state agree.
            if recorded_step != simulation.step_index:
                record(last=True)
            elif simulation.step_index % pvd_every:
                output.write_surface()
            raise RunInterrupted(number, f"stopped by {signal.Signals(number).name}")
    except SimulationFailure as error:
        output.close("failed", time.perf_counter() - start, str(error))
        raise
    except RunInterrupted as interruption:
        message = (f"{interruption} at step {simulation.step_index} "
                   f"(t = {simulation.t:.6g})")
        state = (f"; continue with --restart {pathlib.Path(out_dir) / 'state.npz'}"
                 if settings.checkpoint else "")
        output.close("interrupted", time.perf_counter() - start, message,
                     announce=f"fluidsurf: run interrupted: {message}; output in {out_dir}{state}")
        raise RunInterrupted(interruption.signal_number, message, reported=True) from None
    except BaseException as error:  # anything else: keep what we have
        output.close("interrupted", time.perf_counter() - start, repr(error))
        raise
    finally:
        stop.deferred = False
    output.close("done", time.perf_counter() - start)
    if talk:
        times = simulation.times
        steps = max(simulation.step_index - first_step, 1)
        print(f"fluidsurf: done in {time.perf_counter() - start:.1f} s; per step: geometry "
              f"{1e3 * times.geometry / steps:.1f} ms, assembly {1e3 * times.assembly / steps:.1f} "
              f"ms, solve {1e3 * times.solve / steps:.1f} ms; output total {times.output:.1f} s; "
              f"{simulation.solver.total.factorizations} factorisation(s). Output in {out_dir}",
              file=sys.stdout, flush=True)
    return output.rows
