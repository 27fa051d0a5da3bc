"""The Python route: a scene built in code, run, read back, stepped by hand and plotted.

1. `fluidsurf.scene_from_dict` validates a scene given as nested dicts (the sections and
   keys of a scene file, docs/scenes.md and docs/runs.md);
2. `fluidsurf.run_scene` runs it to t_end into a run folder (measures.csv, surface.pvd,
   plots, scene.toml, provenance.json, state.npz);
3. `fluidsurf.load_run` reads that folder back: measures, scene, provenance, frames;
4. `fluidsurf.Simulation` steps the same scene by hand, here with a smaller time step,
   reading the measures after every step;
5. `fluidsurf.plot_runs` and solver/output/plots.py's figure functions plot both.

    .venv/bin/python demos/python_api.py [--out DIR] [--h H] [--steps N] [--overwrite]

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: 5-10 s at the defaults (h = 0.25, 10 + 20 steps).
"""

import argparse
import pathlib

import numpy as np

import fluidsurf
from fluidsurf.solver.output.plots import overlay_figure, save_figure, scene_title


def main():
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="runs/python_api", help="output folder")
    parser.add_argument("--h", type=float, default=0.25, help="edge length (default 0.25)")
    parser.add_argument("--steps", type=int, default=10, help="steps of each run (default 10)")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into an output folder that already holds the runs")
    args = parser.parse_args()
    out = pathlib.Path(args.out)
    run_folder = out / "run"

    # 1. A scene in code: the perturbed sphere of the paper's Fig. 1, coarse.
    tau = 0.01
    scene = fluidsurf.scene_from_dict({
        "surface": {"kind": "perturbed-sphere", "h": args.h, "r0": 0.4},
        "initial": {"velocity": "zero"},
        "model": {"Re": 1.0, "Be": 2.0},
        "time": {"tau": tau, "t_end": args.steps * tau},
        "output": {"every": 2},
    }, source=__file__)

    # 2. Run it (refused before any work if the folder holds a run, unless --overwrite).
    try:
        fluidsurf.run_scene(scene, str(run_folder), progress=False,
                            overwrite=args.overwrite)
    except fluidsurf.InputError as error:
        parser.error(str(error))

    # 3. Read the run back.
    run = fluidsurf.load_run(run_folder)
    peak = int(np.argmax(run.measures["E_N"]))
    print(f"python_api: {run}")
    print(f"python_api: E_N peaks at {run.measures['E_N'][peak]:.4f} (t = "
          f"{run.measures['t'][peak]:.3f}); Re = {run.scene['model']['Re']:g}; status "
          f"{run.provenance['status']}; {len(run.frame_times)} frames")
    last = run.frame(-1)
    largest = np.abs(last.point_data["V"]).max()
    print(f"python_api: last frame t = {last.time:.3f}: {len(last.x)} vertices, fields "
          f"{', '.join(sorted(last.point_data))}; max |V| = {largest:.4f}")

    # 4. The same scene stepped by hand to the same t_end, with half the time step.
    simulation = fluidsurf.Simulation(scene)
    rows = [simulation.measures()]
    for _ in range(2 * args.steps):
        simulation.step(tau / 2)
        rows.append(simulation.measures())
    print(f"python_api: by hand, {simulation.step_index} steps of {tau / 2:g} to t = "
          f"{simulation.t:.3f}: E_N {rows[-1]['E_N']:.4f}, sigma_S {rows[-1]['sigma_S']:.4f}")

    # 5. Plots: the run's own figures again, and both runs on common axes.
    written = fluidsurf.plot_runs([run_folder], out / "plots")
    figure = overlay_figure([(f"run_scene, tau = {tau:g}", run.measures),
                             (f"Simulation.step, tau = {tau / 2:g}", rows)],
                            ["E_N", "E_T", "sigma_S", "div_error"],
                            scene_title("python_api.py", run.scene))
    written.append(save_figure(figure, out / "by_hand.png"))
    print("python_api: figures " + ", ".join(str(path) for path in written))
    assert np.isclose(run.measures["E_N"][0], rows[0]["E_N"])  # the same initial state
    assert all(np.isfinite(row["E_N"]) for row in rows)


if __name__ == "__main__":
    main()
