"""Fig. 1 of Reuther, Nitschke & Voigt (2020): relaxation of a perturbed sphere.

The surface r = 1 + r0 cos(phi) sin(3 theta), r0 = 0.4, starts at rest; the Helfrich
force drives a normal velocity V, and inextensibility (div_S v = V H) forces a tangential
flow v. The figure shows snapshots (here: surface.pvd, open it in ParaView), the
kinetic energies E_T = 1/2 int |v|^2, E_N = 1/2 int V^2 and E_T + E_N against t, and E_T
against E_N. Re = 1, Be = 2, h = 4.68e-2, tau = 4.9e-3 (paper Sec. 4.1).

    .venv/bin/python demos/fig1_perturbed_sphere.py [--quick] [--preset converged|paper]
        [--out DIR] [--t-end T]

The paper's own preset blows up between t = 2 and 3 (README, "Numerical presets"), and its
surface fails the surface checks before that (at t = 0.94 at the paper's h: the normal
drifts past 20 deg). `--preset paper` runs to t = 2 unless --t-end says otherwise, and
where the checks stop it the figure shows the energies up to there.
"""

import pathlib

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.figures import columns, demo_parser, demo_scene, pyplot, recorded_measures
from fluidsurf.solver.run import run_scene
from fluidsurf.solver.simulation import SimulationFailure

HERE = pathlib.Path(__file__).resolve().parent


def main():
    args = demo_parser(__doc__).parse_args()
    scene, out = demo_scene(args, HERE / "perturbed_sphere.toml", "fig1")
    try:
        rows = run_scene(scene, str(out), MPI.COMM_WORLD, overwrite=True)
    except SimulationFailure as failure:
        if args.preset != "paper":
            raise
        # The printed scheme breaks down: the figure shows it up to the last good state.
        if MPI.COMM_WORLD.rank == 0:
            print(f"fig1: the paper preset's run stopped: {failure}")
        rows = recorded_measures(out)
    if MPI.COMM_WORLD.rank != 0:
        return

    data = columns(rows)
    plt = pyplot()

    figure, axes = plt.subplots(1, 2, figsize=(10, 4))
    axes[0].plot(data["t"], data["E_T"], label=r"$E_T$")
    axes[0].plot(data["t"], data["E_N"], label=r"$E_N$")
    axes[0].plot(data["t"], data["E_T"] + data["E_N"], "k--", label=r"$E_T + E_N$")
    axes[0].set_xlabel("t"), axes[0].legend()
    axes[1].plot(data["E_N"], data["E_T"])
    axes[1].set_xlabel(r"$E_N$"), axes[1].set_ylabel(r"$E_T$")
    figure.suptitle(f"Fig. 1: perturbed sphere, preset {args.preset}")
    figure.tight_layout()
    figure.savefig(out / "fig1_energies.png", dpi=110)

    for key in ("E_N", "E_T"):
        peak = int(np.argmax(data[key]))
        print(f"fig1: peak {key} = {data[key][peak]:.4f} at t = {data['t'][peak]:.4f}")
    area_drift = np.max(np.abs(data["area"] / data["area"][0] - 1))
    print(f"fig1: sigma_S {data['sigma_S'][0]:.4g} -> {data['sigma_S'][-1]:.4g}, "
          f"max |A/A0 - 1| = {area_drift:.2e}; figure in {out / 'fig1_energies.png'}")
    # The demo checks its own result: finite energies, and the converged preset keeps
    # the area (the paper's preset is shown as printed, whatever it does).
    assert np.all(np.isfinite(data["E_N"])) and np.all(np.isfinite(data["E_T"]))
    if args.preset == "converged":
        assert area_drift < 0.01, area_drift


if __name__ == "__main__":
    main()
