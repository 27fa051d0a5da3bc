"""Fig. 1 of Reuther, Nitschke & Voigt (2020): relaxation of a perturbed sphere.

The surface r = 1 + r0 cos(phi) sin(3 theta), r0 = 0.4, starts at rest; the Helfrich
force drives a normal velocity V, and inextensibility (div_S v = V H) forces a tangential
flow v. The figure (fig1_perturbed_sphere.png) shows snapshots of the surface coloured
by V (all frames: surface.pvd, open it in ParaView), the kinetic energies
E_T = 1/2 int |v|^2, E_N = 1/2 int V^2 and E_T + E_N against t, E_T against E_N,
sigma_S, the error measure e = ||div_S v - V H|| and the mesh checks. Re = 1, Be = 2,
h = 4.68e-2, tau = 4.9e-3 (paper Sec. 4.1), t in [0, 10].

    .venv/bin/python demos/fig1_perturbed_sphere.py [--quick] [--preset converged|paper]
        [--out DIR] [--t-end T] [--set section.key=value ...] [--overwrite] [--plot-only]

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: --quick 5 s; the full run (6,906 vertices, 2,041 steps) 3.9 and 4.5
min in two runs (232 s, 268 s), the time loop about 115-130 ms a step.

The paper's own preset blows up between t = 2 and 3 (docs/numerics.md, "Numerical presets"), and its
surface fails the surface checks before that (at t = 0.94 at the paper's h: the normal
drifts past 20 deg). `--preset paper` runs to t = 2 unless --t-end says otherwise, and
where the checks stop it the figure shows the energies up to there.
"""

import pathlib
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.errors import SimulationFailure
from fluidsurf.solver.mesh.surface_report import gather_vertex_data
from fluidsurf.solver.output.figures import (check_run_folders, demo_parser, demo_scene, demo_title,
                                             fig1_figure, run_measures, save)
from fluidsurf.solver.stepping.run import run_scene

HERE = pathlib.Path(__file__).resolve().parent
#: The times of the snapshots (the first output step at or after each, up to t_end).
SNAPSHOT_TIMES = (0.0, 0.3, 1.0)
FIGURE = "fig1_perturbed_sphere.png"


def read_snapshots(out: pathlib.Path) -> list[tuple]:
    """The snapshots the run saved (snapshots.npz): [(t, x, cells, V), ...]."""
    path = out / "snapshots.npz"
    if not path.exists():
        return []
    with np.load(path) as saved:
        return [(float(saved[f"t{i}"]), saved[f"x{i}"], saved[f"cells{i}"], saved[f"V{i}"])
                for i in range(int(saved["count"]))]


def main():
    args = demo_parser(__doc__).parse_args()
    scene, out = demo_scene(args, HERE / "perturbed_sphere.toml", "fig1")
    comm = MPI.COMM_WORLD
    check_run_folders(args, [out], "fig1", comm)
    t_end = scene.time.t_end
    pending = [t for t in SNAPSHOT_TIMES if t < t_end] + [t_end]
    snapshots = []

    def record_snapshot(simulation, row):
        if pending and simulation.t >= pending[0] - 1e-9:
            while pending and simulation.t >= pending[0] - 1e-9:
                pending.pop(0)
            n = simulation.geometry.n_local
            gathered = gather_vertex_data(simulation.surface, {"V": simulation.V.x.array[:n]})
            if gathered is not None:
                x, cells, fields = gathered
                snapshots.append((simulation.t, x, cells, fields["V"]))

    if not args.plot_only:
        try:
            run_scene(scene, str(out), comm, command=sys.argv, on_output=record_snapshot,
                      overwrite=args.overwrite)
        except SimulationFailure as failure:
            if args.preset != "paper":
                raise
            # The printed scheme breaks down: the figure shows it up to the last good state.
            if comm.rank == 0:
                print(f"fig1: the paper preset's run stopped: {failure}")
        if comm.rank == 0:
            arrays = {"count": len(snapshots)}
            for i, (t, x, cells, V) in enumerate(snapshots):
                arrays.update({f"t{i}": t, f"x{i}": x, f"cells{i}": cells, f"V{i}": V})
            np.savez(out / "snapshots.npz", **arrays)
    if comm.rank != 0:
        return

    data = run_measures(out)
    figure = fig1_figure(data, demo_title("Fig. 1, perturbed sphere", scene),
                         read_snapshots(out), scene.as_dict()["checks"])
    path = save(figure, out / FIGURE, args.dpi)

    for key in ("E_N", "E_T"):
        peak = int(np.argmax(data[key]))
        print(f"fig1: peak {key} = {data[key][peak]:.4f} at t = {data['t'][peak]:.4f}")
    area_drift = np.max(np.abs(data["area"] / data["area"][0] - 1))
    print(f"fig1: sigma_S {data['sigma_S'][0]:.4g} -> {data['sigma_S'][-1]:.4g}, "
          f"max |A/A0 - 1| = {area_drift:.2e}; figure in {path}")
    # The demo checks its own result: finite energies, and the converged preset keeps
    # the area (the paper's preset is shown as printed, whatever it does).
    assert np.all(np.isfinite(data["E_N"])) and np.all(np.isfinite(data["E_T"]))
    if args.preset == "converged":
        assert area_drift < 0.01, area_drift


if __name__ == "__main__":
    main()
