"""Run under mpirun (and serially) by tests/test_divergence_measure.py: the fitted
gradients (solver/mesh/gradient_fit.py) on a sphere at every vertex, the same on any number
of ranks. Prints one JSON line (rank 0): per input vertex index the 9 entries of the
fitted gradient of grad_S z, the fitted divergence of the rotated harmonic
nu x grad_S (x y), and the 9 entries of grad_S z where every 7th vertex (by input index)
takes its neighbours' continued gradients as a vertex of low valence does; and the
number of vertices without a fit and of those 7th vertices next to another rank's."""

import json
import sys

import numpy as np
from mpi4py import MPI

from fluidsurf.solver.mesh import gradient_fit
from fluidsurf.solver.mesh.surfaces import create_surface
from fluidsurf.solver.scene.surface_spec import SurfaceSpec

comm = MPI.COMM_WORLD
surface = create_surface(SurfaceSpec(kind="sphere", h=float(sys.argv[1])), comm)
geometry = surface.vertex_geometry
x, normals = geometry.x, surface.normals
field = np.eye(3)[2] - normals[:, 2:3] * normals
gradient = geometry.fitted_vector_gradient(field, normals)
harmonic = np.column_stack([-x[:, 0] * x[:, 2], x[:, 1] * x[:, 2], x[:, 0]**2 - x[:, 1]**2])
divergence = np.einsum("nii->n", geometry.fitted_vector_gradient(harmonic, normals))

# The method's steps with every 7th vertex treated as one without a fit.
frames, coefficients, fitted = geometry.quadratic_fits(field, normals)
forced = geometry.input_indices() % 7 == 0
continued_gradient = geometry.continue_fits(
    frames, coefficients, fitted & ~forced, gradient_fit.chart_gradients(coefficients, frames))
pairs = geometry._edge_pairs

n = geometry.n_owned
unfitted = int(np.count_nonzero(~fitted[:n]))
across = len(np.unique(pairs.i[(pairs.i < n) & forced[pairs.i] & (pairs.j >= n)]))
rows = dict(zip(geometry.input_indices()[:n].tolist(),
                np.column_stack([gradient.reshape(-1, 9), divergence,
                                 continued_gradient.reshape(-1, 9)])[:n].tolist()))
gathered = comm.gather(rows, root=0)
unfitted, across = comm.allreduce(np.array([unfitted, across]), op=MPI.SUM)
if comm.rank == 0:
    merged = {}
    for part in gathered:
        merged.update(part)
    print(json.dumps({"unfitted": int(unfitted), "forced_next_to_another_rank": int(across),
                      "rows": merged}))
