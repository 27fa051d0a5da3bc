"""Run a scene: the time loop with output, progress, and failure handling.

A failing step (KSP not converged, non-finite solution, or a surface that fails the
scene's [checks]: solver/checks.py, run after every step) stops the run with an error
that names the step, the time and the cause; the output written so far and the last
good state (state.npz, from the last output step before the failure: a state that
fails a check is never recorded) stay in the folder, and provenance.json records
status "failed" with the error.
"""

from __future__ import annotations

import sys
import time

from mpi4py import MPI

from fluidsurf.solver.checks import SurfaceChecker
from fluidsurf.solver.run_output import RunOutput, check_output_folder
from fluidsurf.solver.scene import Scene
from fluidsurf.solver.simulation import Simulation, SimulationFailure


def _progress_line(row: dict, per_step: float, remaining_steps: int, area0: float) -> str:
    eta = per_step * remaining_steps
    return (f"step {row['step']:6d}  t {row['t']:8.4f}  E_N {row['E_N']:.4e}  "
            f"E_T {row['E_T']:.4e}  sigma_S {row['sigma_S']:.4e}  "
            f"dA/A0 {row['area'] / area0 - 1:+.2e}  drift {row['normal_drift_deg']:5.2f} deg  "
            f"its {row['ksp_its']:3d}  {1e3 * per_step:7.1f} ms/step  ETA {eta:7.1f} s")


def run_scene(scene: Scene, out_dir: str, comm: MPI.Comm = MPI.COMM_WORLD,
              progress: bool = True, command: list[str] | None = None,
              on_output=None, overwrite: bool = False,
              restart: str | None = None) -> list[dict]:
    """Run `scene` to t_end writing into out_dir; returns the measure rows.

    on_output(simulation, row), if given, is called (collectively) at every output step,
    e.g. by a demo that records slices of the surface. An out_dir that already holds a
    run is refused (before any work) unless overwrite is set. restart: a state.npz of an
    earlier run of the same scene to continue from (to the same t_end).
    """
    check_output_folder(out_dir, overwrite)
    start = time.perf_counter()
    simulation = Simulation(scene, comm)
    if restart:
        simulation.restore(restart)
    checker = SurfaceChecker(scene.checks, simulation)
    output = RunOutput(out_dir, simulation, command, checker)
    settings = scene.output
    pvd_every = settings.pvd_every or settings.every
    n_steps = max(1, int(round(scene.time.t_end / scene.time.tau)))
    talk = progress and comm.rank == 0

    def record():
        written = time.perf_counter()
        row = simulation.measures()
        checker.check_measures(row)  # before anything of this state is written
        row["wall_s"] = time.perf_counter() - start
        output.write_measures(row)
        if simulation.step_index % pvd_every == 0:
            output.write_surface()
        if settings.checkpoint:
            output.write_state()
        if on_output is not None:
            on_output(simulation, row)
        simulation.times.output += time.perf_counter() - written
        return row

    area0 = simulation.parameters.A0.value
    adaptive = scene.time.adaptive
    if talk:
        stepping = (f"adaptive steps from tau = {scene.time.tau:g} (tolerance "
                    f"{scene.time.tolerance:g})" if adaptive
                    else f"{n_steps} steps of tau = {scene.time.tau:g}")
        print(f"fluidsurf: {scene.source}: {simulation.A.getSize()[0]} unknowns "
              f"({', '.join(simulation.fields)}), {stepping}, "
              f"preset {simulation.numerics['preset']}, {comm.size} rank(s)", flush=True)
    loop_start, first_step = None, simulation.step_index
    t_end = scene.time.t_end

    def finished() -> bool:
        if adaptive:  # time-based: the last step is shortened to end at t_end
            return simulation.t >= t_end * (1 - 1e-12)
        return simulation.step_index >= n_steps

    try:
        checker.check()  # the initial (or restored) surface
        row = record()
        loop_start = time.perf_counter()
        while not finished():
            simulation.step(min(simulation.tau, t_end - simulation.t) if adaptive else None)
            checker.check()  # raises on a broken surface, before it is recorded
            if simulation.step_index % settings.every == 0 or finished():
                row = record()
                per_step = (time.perf_counter() - loop_start) / (simulation.step_index - first_step)
                remaining = ((t_end - simulation.t) / simulation.tau if adaptive
                             else n_steps - simulation.step_index)
                if talk:
                    print(_progress_line(row, per_step, int(remaining), area0), flush=True)
    except SimulationFailure as error:
        output.close("failed", time.perf_counter() - start, str(error))
        raise
    except BaseException as error:  # KeyboardInterrupt included: keep what we have
        output.close("interrupted", time.perf_counter() - start, repr(error))
        raise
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
