"""Fig. 3 of Reuther, Nitschke & Voigt (2020): relaxation of a Killing field on the sphere.

The unit sphere starts with the rigid rotation v = (-z, 0, x) = (-e_y) x X and V = 0.
The flow flattens the sphere along the rotation axis y, the shape overshoots and
oscillates. The figure (fig3_killing.png) shows the slice z = 0 (through the axis) of the
surface over t in [0, 10] (colour: time), the half extents against t, sigma_S, the error
measure e = ||div_S v - V H|| and the mesh checks; the paper's EOC table for e is made by
demos/convergence.py. Re = 1, Be = 2, h = 4.68e-2, tau = 4.9e-3 (paper Sec. 4.2).

    .venv/bin/python demos/fig3_killing.py [--quick] [--preset converged|paper]
        [--out DIR] [--t-end T] [--slices N] [--set section.key=value ...] [--overwrite]
        [--plot-only]

Runtime, one process on the development machine (2 cores shared with other jobs),
measured 2026-12-18: --quick 5 s; the full run (6,906 vertices, 2,041 steps) 4.8 min
(291 s).
"""

import pathlib
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.mesh.surface_report import gather_vertex_data
from fluidsurf.solver.output.analysis import slice_segments
from fluidsurf.solver.output.figures import (check_run_folders, demo_parser, demo_scene, demo_title,
                                             fig3_figure, run_measures, save)
from fluidsurf.solver.stepping.run import run_scene

HERE = pathlib.Path(__file__).resolve().parent
FIGURE = "fig3_killing.png"


def save_slices(path: pathlib.Path, contours) -> None:
    arrays = {"count": len(contours)}
    for i, (t, segments) in enumerate(contours):
        arrays.update({f"t{i}": t, f"segments{i}": segments})
    np.savez(path, **arrays)


def read_slices(path: pathlib.Path) -> list[tuple]:
    if not path.exists():
        return []
    with np.load(path) as saved:
        return [(float(saved[f"t{i}"]), saved[f"segments{i}"]) for i in range(int(saved["count"]))]


def main():
    parser = demo_parser(__doc__)
    parser.add_argument("--slices", type=int, default=20, help="contours in [0, 10]")
    args = parser.parse_args()
    scene, out = demo_scene(args, HERE / "killing.toml", "fig3")
    comm = MPI.COMM_WORLD
    check_run_folders(args, [out], "fig3", comm)
    slice_times = list(np.linspace(0, min(10.0, scene.time.t_end), args.slices))
    contours = []

    def record_slice(simulation, row):
        if slice_times and simulation.t >= slice_times[0] - 1e-12:
            while slice_times and simulation.t >= slice_times[0] - 1e-12:
                slice_times.pop(0)
            gathered = gather_vertex_data(simulation.surface, {})
            if gathered is not None:
                x, cells, _ = gathered
                contours.append((simulation.t, slice_segments(x, cells, axis=2)))

    if not args.plot_only:
        run_scene(scene, str(out), comm, command=sys.argv, on_output=record_slice,
                  overwrite=args.overwrite)
        if comm.rank == 0:
            save_slices(out / "slices.npz", contours)
    if comm.rank != 0:
        return

    data = run_measures(out)
    figure = fig3_figure(read_slices(out / "slices.npz"), data,
                         demo_title("Fig. 3, Killing field", scene), scene.as_dict()["checks"])
    path = save(figure, out / FIGURE, args.dpi)

    momentum = np.sqrt(data["L_x"] ** 2 + data["L_y"] ** 2 + data["L_z"] ** 2)
    print(f"fig3: extents at t = {data['t'][-1]:.3g}: x {data['extent_x'][-1]:.4f}, "
          f"y {data['extent_y'][-1]:.4f}, z {data['extent_z'][-1]:.4f}; |L| "
          f"{momentum[0]:.4f} -> {momentum[-1]:.4f}; E_T {data['E_T'][0]:.4f} -> "
          f"{data['E_T'][-1]:.4f}; figure in {path} (preset {args.preset})")
    assert np.all(np.isfinite(data["E_T"]))
    # The rotation about y flattens the sphere: y shrinks while x grows (paper Fig. 3).
    assert data["extent_y"][-1] < data["extent_y"][0] < data["extent_x"][-1]


if __name__ == "__main__":
    main()
