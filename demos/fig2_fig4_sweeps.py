"""Figs. 2 and 4 of Reuther, Nitschke & Voigt (2020): Re and Be sweeps.

sigma_S = int (H - H_S)^2 against t for Re in {0.1, 0.5, 1, 2, 3} (Be = 2) and Be in
{0.25, 0.33, 0.5, 1} (Re = 1), and the power spectrum of sigma_S / <sigma_S>, for the
perturbed sphere (Fig. 2) or the Killing field (Fig. 4); next to them, for every run,
the error measure e = ||div_S v - V H|| and the mesh checks. Fig. 2 also shows "no flow"
(dashed): the normal equation alone, v = p = 0, damped Helfrich flow with the area
penalty ([model] flow = "none"). One run folder per value in --out (Re_0.1, ..., Be_1,
no_flow); the figure is fig2_sweeps.png or fig4_sweeps.png there.

    .venv/bin/python demos/fig2_fig4_sweeps.py --benchmark perturbed|killing [--quick]
        [--preset converged|paper] [--out DIR] [--t-end T] [--set section.key=value ...]
        [--overwrite] [--plot-only]

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: --quick 9 s (perturbed: 4 runs and no flow at h = 0.25 to t = 0.2),
4 s (killing); at `--set surface.h=7.8e-2` (the paper's first level, 2,501 vertices,
2,041 steps a run) 11.6 min for Fig. 2 (10 runs), 9.2 min for Fig. 4 (9 runs). At the
paper's h = 4.68e-2 a run takes 4-5 min (fig1_perturbed_sphere.py), so a sweep about
40-50 min (estimated, not run).
"""

import pathlib
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.output.figures import (check_run_folders, demo_parser, demo_scene, demo_title,
                                             run_measures, save, sweep_figure)
from fluidsurf.solver.stepping.run import run_scene

HERE = pathlib.Path(__file__).resolve().parent
RE_VALUES = (0.1, 0.5, 1.0, 2.0, 3.0)
BE_VALUES = (0.25, 0.33, 0.5, 1.0)
FIXED = {"Re": "Be = 2", "Be": "Re = 1"}


def main():
    parser = demo_parser(__doc__)
    parser.add_argument("--benchmark", default="perturbed", choices=["perturbed", "killing"])
    args = parser.parse_args()
    comm = MPI.COMM_WORLD

    figure_number = 2 if args.benchmark == "perturbed" else 4
    scene_file = HERE / ("perturbed_sphere.toml" if args.benchmark == "perturbed"
                         else "killing.toml")
    quiet = ["output.plots=false", "output.pvd_every=1000000"]
    # tau = 0.02 at h = 0.25 collapses triangles in the Be = 0.5 transient (minimum quality
    # 0.57 -> 0.083 at t = 0.12, against 0.49 with tau = 0.01), which [checks] refuses.
    quick = ["surface.h=0.25", "time.tau=0.01", "output.every=2"]
    re_values, be_values = ((0.5, 2.0), (0.5, 1.0)) if args.quick else (RE_VALUES, BE_VALUES)

    def scene_of(extra):
        return demo_scene(args, scene_file, f"fig{figure_number}", quick=quick,
                          quick_t_end=0.2, extra=quiet + extra)

    runs = []  # (sweep name or None, value, scene, folder)
    for name, values, fixed in (("Re", re_values, "model.Be=2.0"),
                                ("Be", be_values, "model.Re=1.0")):
        for value in values:
            scene, out = scene_of([fixed, f"model.{name}={value}"])
            runs.append((name, value, scene, out / f"{name}_{value:g}"))
    if args.benchmark == "perturbed":
        scene, out = scene_of(['model.flow="none"'])
        runs.append((None, None, scene, out / "no_flow"))
    base_scene, out = scene_of([])
    check_run_folders(args, [folder for *_, folder in runs], f"fig{figure_number}", comm)

    if not args.plot_only:
        for name, value, scene, folder in runs:
            rows = run_scene(scene, str(folder), comm, progress=False, command=sys.argv,
                             overwrite=args.overwrite)
            if comm.rank == 0:
                label = f"{name} = {value:g}" if name else "no flow"
                print(f"fig{figure_number}: {label}: sigma_S {rows[0]['sigma_S']:.4g} -> "
                      f"{rows[-1]['sigma_S']:.4g} at t = {rows[-1]['t']:.3g}", flush=True)
    if comm.rank != 0:
        return

    sweeps = {"Re": [], "Be": []}
    no_flow = None
    for name, value, scene, folder in runs:
        data = run_measures(folder)
        if name is None:
            no_flow = data
        else:
            sweeps[name].append((value, data))
    title = demo_title(f"Fig. {figure_number}, {args.benchmark}", base_scene, drop=("Re", "Be"))
    figure = sweep_figure(sweeps, title, {name: f"{name} sweep ({FIXED[name]})"
                                          for name in sweeps},
                          no_flow=no_flow, checks=base_scene.as_dict()["checks"])
    path = save(figure, out / f"fig{figure_number}_sweeps.png", args.dpi)
    print(f"fig{figure_number}: figure in {path}")
    for name in sweeps:
        for value, data in sweeps[name]:
            assert np.all(np.isfinite(data["sigma_S"])), (name, value)


if __name__ == "__main__":
    main()
