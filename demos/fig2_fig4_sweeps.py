"""Figs. 2 and 4 of Reuther, Nitschke & Voigt (2020): Re and Be sweeps.

sigma_S = int (H - H_S)^2 against t for Re in {0.1, 0.5, 1, 2, 3} (Be = 2) and Be in
{0.25, 0.33, 0.5, 1} (Re = 1), and the power spectrum of sigma_S / <sigma_S>, for the
perturbed sphere (Fig. 2) or the Killing field (Fig. 4). Fig. 2 also shows "no flow"
(dashed): the normal equation alone, v = p = 0, damped Helfrich flow with the area
penalty ([model] flow = "none").

    .venv/bin/python demos/fig2_fig4_sweeps.py --benchmark perturbed|killing [--quick]
        [--preset converged|paper] [--out DIR] [--t-end T]
"""

import pathlib

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.analysis import power_spectrum
from fluidsurf.solver.figures import demo_parser, demo_scene, pyplot
from fluidsurf.solver.run import run_scene

HERE = pathlib.Path(__file__).resolve().parent
RE_VALUES = (0.1, 0.5, 1.0, 2.0, 3.0)
BE_VALUES = (0.25, 0.33, 0.5, 1.0)


def main():
    parser = demo_parser(__doc__)
    parser.add_argument("--benchmark", default="perturbed", choices=["perturbed", "killing"])
    args = parser.parse_args()

    figure_number = 2 if args.benchmark == "perturbed" else 4
    scene_file = HERE / ("perturbed_sphere.toml" if args.benchmark == "perturbed" else "killing.toml")
    quiet = ["output.plots=false", "output.pvd_every=1000000"]
    # tau = 0.02 at h = 0.25 collapses triangles in the Be = 0.5 transient (minimum quality
    # 0.57 -> 0.083 at t = 0.12, against 0.49 with tau = 0.01), which [checks] refuses.
    quick = ["surface.h=0.25", "time.tau=0.01", "output.every=2"]
    re_values, be_values = ((0.5, 2.0), (0.5, 1.0)) if args.quick else (RE_VALUES, BE_VALUES)

    sweeps = {"Re": [], "Be": []}
    for name, values, fixed in (("Re", re_values, "model.Be=2.0"),
                                ("Be", be_values, "model.Re=1.0")):
        for value in values:
            scene, out = demo_scene(args, scene_file, f"fig{figure_number}", quick=quick,
                                    quick_t_end=0.2,
                                    extra=quiet + [fixed, f"model.{name}={value}"])
            rows = run_scene(scene, str(out / f"{name}_{value:g}"), MPI.COMM_WORLD,
                             progress=False, overwrite=True)
            t = np.array([row["t"] for row in rows])
            sigma = np.array([row["sigma_S"] for row in rows])
            sweeps[name].append((value, t, sigma))
            if MPI.COMM_WORLD.rank == 0:
                print(f"fig{figure_number}: {name} = {value:g}: sigma_S {sigma[0]:.4g} -> "
                      f"{sigma[-1]:.4g} at t = {t[-1]:.3g}", flush=True)
    no_flow = None
    if args.benchmark == "perturbed":
        scene, out = demo_scene(args, scene_file, f"fig{figure_number}", quick=quick,
                                quick_t_end=0.2, extra=quiet + ['model.flow="none"'])
        rows = run_scene(scene, str(out / "no_flow"), MPI.COMM_WORLD, progress=False,
                         overwrite=True)
        no_flow = (np.array([row["t"] for row in rows]), np.array([row["sigma_S"] for row in rows]))
    if MPI.COMM_WORLD.rank != 0:
        return

    plt = pyplot()
    figure, axes = plt.subplots(2, 2, figsize=(11, 8))
    for row, name in enumerate(("Re", "Be")):
        for value, t, sigma in sweeps[name]:
            axes[row, 0].semilogy(t, np.maximum(sigma, 1e-16), label=f"{name} = {value:g}")
            frequencies, power = power_spectrum(t, sigma)
            if len(frequencies):
                axes[row, 1].loglog(frequencies, power, label=f"{name} = {value:g}")
        if no_flow is not None:
            axes[row, 0].semilogy(no_flow[0], np.maximum(no_flow[1], 1e-16), "k--",
                                  label="no flow")
        axes[row, 0].set_xlabel("t"), axes[row, 0].set_ylabel(r"$\sigma_S$")
        axes[row, 0].legend()
        axes[row, 1].set_xlabel("frequency"), axes[row, 1].set_ylabel("power")
    figure.suptitle(f"Fig. {figure_number}: {args.benchmark}, preset {args.preset}")
    figure.tight_layout()
    path = out / f"fig{figure_number}_sweeps.png"
    figure.savefig(path, dpi=110)
    print(f"fig{figure_number}: figure in {path}")
    for name in sweeps:
        for value, t, sigma in sweeps[name]:
            assert np.all(np.isfinite(sigma)), (name, value)


if __name__ == "__main__":
    main()
