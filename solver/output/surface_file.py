"""Writing surfaces and fields (`fluidsurf surface --out`): .pvd and .vtu by fluidsurf's
VTK writer (solver/formats/vtk.py: plain triangles, each vertex once per piece, with
vertex_id), .xdmf by dolfinx, both in parallel; other meshio formats via rank 0."""

from __future__ import annotations

import pathlib

import numpy as np
from dolfinx import fem, io

from fluidsurf.solver.errors import InputError
from fluidsurf.solver.mesh.surfaces import Surface

DOLFINX_SUFFIXES = (".xdmf",)
VTK_SUFFIXES = (".pvd", ".vtu")
MESHIO_SUFFIXES = (".vtk", ".msh", ".obj", ".off", ".ply", ".stl")
SUFFIXES = DOLFINX_SUFFIXES + VTK_SUFFIXES + MESHIO_SUFFIXES


def check_output_path(path: str) -> pathlib.Path:
    """Reject an output path whose format fluidsurf cannot write, before any work."""
    target = pathlib.Path(path)
    if target.suffix not in SUFFIXES:
        raise InputError(f"--out {path}: unknown format {target.suffix!r}; allowed "
                         + ", ".join(SUFFIXES))
    if not target.parent.exists():
        raise InputError(f"--out {path}: folder {target.parent} does not exist")
    return target


def vertex_functions(surface: Surface, fields: dict[str, np.ndarray]) -> list[fem.Function]:
    """P1 functions (scalar or 3-vector) holding the given vertex fields in dof order."""
    mesh = surface.mesh
    functions = []
    for name, values in fields.items():
        values = np.asarray(values)
        if values.ndim == 1:
            space = surface.vertex_geometry.scalar_space
        else:
            space = fem.VectorFunctionSpace(mesh, ("Lagrange", 1), dim=values.shape[1])
        function = fem.Function(space, name=name)
        function.x.array[: values.size] = values.ravel()
        function.x.scatter_forward()
        functions.append(function)
    return functions


def write_surface(path: str, surface: Surface, fields: dict[str, np.ndarray]) -> None:
    """Write the surface with vertex fields (local arrays in P1 dof order); collective
    on the surface's communicator.

    .pvd: a series of one frame at t = 0 (X.pvd, X000000.pvtu, X_pR_000000.vtu, a piece
    per rank); .vtu: the whole surface in one file, vertices in the input numbering
    (vertex_id); .xdmf: dolfinx; other formats: meshio on rank 0.
    """
    target = check_output_path(path)
    mesh = surface.mesh
    if target.suffix == ".xdmf":
        functions = vertex_functions(surface, fields)
        with io.XDMFFile(mesh.comm, str(target), "w") as file:
            file.write_mesh(mesh)
            for function in functions:
                file.write_function(function)
        return
    if target.suffix == ".pvd":
        from fluidsurf.solver.formats.vtk import SurfaceSeries

        SurfaceSeries(target.parent, surface, target.stem).write(0.0, fields)
        return
    from fluidsurf.solver.mesh.surface_report import gather_vertex_data

    gathered = gather_vertex_data(surface, fields)
    if gathered is None:
        return
    x, cells, values = gathered
    if target.suffix == ".vtu":
        from fluidsurf.solver.formats.vtk import write_vtu

        write_vtu(target, x, cells, {**values, "vertex_id": np.arange(len(x))})
        return
    import meshio

    mesh = meshio.Mesh(x, [("triangle", cells)], point_data=values)
    if target.suffix == ".msh":
        # meshio maps .msh to ANSYS by default; gmsh's ASCII 2.2 is what gmsh reads back.
        meshio.write(str(target), mesh, file_format="gmsh22", binary=False)
    else:
        meshio.write(str(target), mesh)
