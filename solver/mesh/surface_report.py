"""The surface report: mesh statistics and, where the shape is known, curvature errors.

Errors are mass-lumped L2 norms over the vertices, sqrt(sum_i m_i |f_h(x_i) - f(x_i)|^2)
with m_i the lumped vertex area, and max norms over the vertices. H and K are
reconstructed from the chosen vertex normal field by the C++ module
(B = -P sym(grad_S nu) P at the vertices, H = tr B, K = (H^2 - B:B)/2).
"""

from __future__ import annotations

import math

import numpy as np

from fluidsurf.solver.mesh.surfaces import Surface

# Keys scripts rely on, in this order (issue "foundation").
REPORT_KEYS = ("vertices", "cells", "h_max", "h_mean", "area", "volume",
               "euler_characteristic", "genus", "min_quality", "normal_source")
ERROR_KEYS = ("normal_error_l2", "H_error_l2", "H_error_max", "K_error_l2", "K_error_max")


def surface_report(surface: Surface) -> dict:
    """Measure a surface; collective on its communicator, the same dict on every rank."""
    vertex_geometry = surface.vertex_geometry
    mesh = vertex_geometry.report()
    curvature = vertex_geometry.curvature(surface.normals)
    report = {
        "kind": surface.spec.kind,
        "source": surface.spec.source,
        "vertices": mesh.vertices,
        "cells": mesh.cells,
        "h_max": mesh.h_max,
        "h_mean": mesh.h_mean,
        "area": mesh.area,
        "volume": mesh.volume,
        "euler_characteristic": mesh.euler_characteristic,
        "genus": mesh.genus,
        "min_quality": mesh.min_quality,
        "normal_source": surface.normal_source,
        "gauss_bonnet_error": vertex_geometry.integrate(curvature.gauss)
        - 2 * math.pi * mesh.euler_characteristic,
        "ranks": surface.mesh.comm.size,
    }
    if surface.exact_shape is not None:
        normal, mean, gauss = surface.exact_shape.curvature(vertex_geometry.x)
        report.update({
            "normal_error_l2": vertex_geometry.l2_norm(surface.normals - normal),
            "normal_error_max": vertex_geometry.max_norm(surface.normals - normal),
            "H_error_l2": vertex_geometry.l2_norm(curvature.mean - mean),
            "H_error_max": vertex_geometry.max_norm(curvature.mean - mean),
            "K_error_l2": vertex_geometry.l2_norm(curvature.gauss - gauss),
            "K_error_max": vertex_geometry.max_norm(curvature.gauss - gauss),
        })
    return report


def format_report(report: dict) -> str:
    """The human-readable surface report."""
    lines = [f"surface {report['source']} ({report['ranks']} rank(s))"]
    rows = [
        ("vertices", f"{report['vertices']}"),
        ("cells", f"{report['cells']}"),
        ("h_max / h_mean", f"{report['h_max']:.4e} / {report['h_mean']:.4e}"),
        ("area", f"{report['area']:.10g}"),
        ("enclosed volume", f"{report['volume']:.10g}"),
        ("Euler characteristic", f"{report['euler_characteristic']} (genus {report['genus']})"),
        ("min triangle quality", f"{report['min_quality']:.4f}"),
        ("normal source", report["normal_source"]),
        ("Gauss-Bonnet: int K - 2 pi chi", f"{report['gauss_bonnet_error']:.3e}"),
    ]
    if "H_error_l2" in report:
        rows += [
            ("normal error L2 / max",
             f"{report['normal_error_l2']:.3e} / {report['normal_error_max']:.3e}"),
            ("H error L2 / max", f"{report['H_error_l2']:.3e} / {report['H_error_max']:.3e}"),
            ("K error L2 / max", f"{report['K_error_l2']:.3e} / {report['K_error_max']:.3e}"),
        ]
    width = max(len(name) for name, _ in rows)
    lines += [f"  {name:<{width}}  {value}" for name, value in rows]
    return "\n".join(lines)


def gather_vertex_data(surface: Surface, fields: dict[str, np.ndarray]):
    """Gather the triangulation and vertex fields on rank 0 in the input numbering.

    Returns (x, cells, fields) on rank 0 and None elsewhere, the same on any number
    of ranks (vertices in the order the mesh was built from).
    """
    vertex_geometry = surface.vertex_geometry
    mesh = surface.mesh
    input_index = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)
    owned = slice(0, vertex_geometry.n_owned)
    owned_input = input_index[vertex_geometry.node_of_dof[owned]]
    cell_nodes = mesh.geometry.dofmap.array.reshape(-1, 3)[: len(vertex_geometry.owned_cells)]
    local = (owned_input, vertex_geometry.x[owned].copy(), input_index[cell_nodes],
             {name: np.asarray(values)[owned] for name, values in fields.items()})
    pieces = mesh.comm.gather(local, root=0)
    if mesh.comm.rank != 0:
        return None
    n = sum(len(piece[0]) for piece in pieces)
    x = np.empty((n, 3))
    gathered = {name: np.empty((n,) + np.asarray(values).shape[1:])
                for name, values in fields.items()}
    for indices, coordinates, _, values in pieces:
        x[indices] = coordinates
        for name in gathered:
            gathered[name][indices] = values[name]
    cells = np.concatenate([piece[2] for piece in pieces])
    return x, cells, gathered
