"""Fig. 3 of Reuther, Nitschke & Voigt (2020): relaxation of a Killing field on the sphere.

The unit sphere starts with the rigid rotation v = (-z, 0, x) = (-e_y) x X and V = 0.
The flow flattens the sphere along the rotation axis y, the shape overshoots and
oscillates. The figure shows the slice z = 0 (through the axis) of the geometry over t in [0, 10] (grey
scale: time), the x and y extents against t, and sigma_S; the paper's EOC table for
e = ||div_S v - V H|| is made by demos/convergence.py.
Re = 1, Be = 2, h = 4.68e-2, tau = 4.9e-3 (paper Sec. 4.2).

    .venv/bin/python demos/fig3_killing.py [--quick] [--preset converged|paper]
        [--out DIR] [--t-end T]
"""

import pathlib

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.analysis import slice_segments
from fluidsurf.solver.figures import columns, demo_parser, demo_scene, pyplot
from fluidsurf.solver.run import run_scene
from fluidsurf.solver.surface_report import gather_vertex_data

HERE = pathlib.Path(__file__).resolve().parent


def main():
    parser = demo_parser(__doc__)
    parser.add_argument("--slices", type=int, default=20, help="contours in [0, 10]")
    args = parser.parse_args()
    scene, out = demo_scene(args, HERE / "killing.toml", "fig3")
    slice_times = list(np.linspace(0, min(10.0, scene.time.t_end), args.slices))
    contours = []

    def record_slice(simulation, row):
        if slice_times and simulation.t >= slice_times[0] - 1e-12:
            slice_times.pop(0)
            gathered = gather_vertex_data(simulation.surface, {})
            if gathered is not None:
                x, cells, _ = gathered
                contours.append((simulation.t, slice_segments(x, cells, axis=2)))

    rows = run_scene(scene, str(out), MPI.COMM_WORLD, on_output=record_slice,
                     overwrite=True)
    if MPI.COMM_WORLD.rank != 0:
        return

    data = columns(rows)
    plt = pyplot()
    from matplotlib.collections import LineCollection

    figure, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for index, (t, segments) in enumerate(contours):
        grey = 0.85 * (1 - index / max(len(contours) - 1, 1))
        axes[0].add_collection(LineCollection(segments[:, :, [0, 1]], colors=[(grey,) * 3],
                                              linewidths=0.8))
    axes[0].set_aspect("equal"), axes[0].autoscale()
    axes[0].set_xlabel("x"), axes[0].set_ylabel("y"), axes[0].set_title("slice z = 0")
    axes[1].plot(data["t"], data["extent_x"] / 2, label="x extent / 2")
    axes[1].plot(data["t"], data["extent_y"] / 2, label="y extent / 2")
    axes[1].set_xlabel("t"), axes[1].legend()
    axes[2].semilogy(data["t"], np.maximum(data["sigma_S"], 1e-16))
    axes[2].set_xlabel("t"), axes[2].set_ylabel(r"$\sigma_S$")
    figure.suptitle(f"Fig. 3: Killing field, preset {args.preset}")
    figure.tight_layout()
    figure.savefig(out / "fig3_killing.png", dpi=110)

    momentum = np.sqrt(data["L_x"] ** 2 + data["L_y"] ** 2 + data["L_z"] ** 2)
    print(f"fig3: extents at t = {data['t'][-1]:.3g}: x {data['extent_x'][-1]:.4f}, "
          f"y {data['extent_y'][-1]:.4f}, z {data['extent_z'][-1]:.4f}; |L| "
          f"{momentum[0]:.4f} -> {momentum[-1]:.4f}; E_T {data['E_T'][0]:.4f} -> "
          f"{data['E_T'][-1]:.4f}; figure in {out / 'fig3_killing.png'}")
    assert np.all(np.isfinite(data["E_T"]))
    # The rotation about y flattens the sphere: y shrinks while x grows (paper Fig. 3).
    assert data["extent_y"][-1] < data["extent_y"][0] < data["extent_x"][-1]


if __name__ == "__main__":
    main()
