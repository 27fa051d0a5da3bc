"""Initial surfaces: gmsh builders, a file loader, validation, dolfinx manifold meshes
(what to build: `SurfaceSpec`, solver/scene/surface_spec.py).

Everything that builds or reads a triangulation runs on rank 0 and produces plain
arrays (x, cells, optional vertex normals). These are validated by the C++
`check_surface` *before* dolfinx sees them (dolfinx hangs on out-of-range indices and
accepts NaNs, degenerate and non-manifold triangles); a surface of several connected
components and a self-intersecting one (C++ `self_intersections`, CGAL) are refused
too. Inward-oriented surfaces are flipped with a warning, and only then is the mesh
distributed with
`dolfinx.mesh.create_mesh`. A failure on rank 0 is broadcast, so every rank raises
the same error instead of waiting in a collective call.

Files (kind = "file", `read_surface_file`): .msh through gmsh; a run's output as it is
(solver/formats/vtk.py): its surface.pvd (the last frame, or the one nearest
`frame_time`), a frame's .pvtu or a .vtu, and its state.npz (read and checked by
solver/formats/state.py); anything else meshio reads. Which frame or state was taken is
said on stderr. A file's triangles are the mesh: `h` does not apply (a run records
their mean edge length as h in scene.toml, and warns if the scene set another).

Normal sources:
    exact       the closed form of the shape (solver/exact.py);
    gmsh        gmsh's CAD normal at each node (`gmsh.model.getNormal`);
    mesh-angle  angle-weighted vertex normals of the triangulation;
    mesh-area   area-weighted vertex normals of the triangulation;
    mesh-fit    normals of a quadric fitted over each vertex's 1-ring (O(h^2); H and K
                from them converge, unlike from the weighted normals).
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import logging
import pathlib
import sys
import warnings

import numpy as np
import ufl
from dolfinx import cpp
from dolfinx import mesh as dmesh
from mpi4py import MPI

from fluidsurf import geometry
from fluidsurf.solver import exact
from fluidsurf.solver.errors import InputError, SurfaceError
from fluidsurf.solver.linear.metis import partition
from fluidsurf.solver.mesh.vertex_geometry import VertexGeometry
from fluidsurf.solver.scene.surface_spec import SurfaceSpec

log = logging.getLogger(__name__)


@dataclasses.dataclass
class RawSurface:
    """A triangulation on rank 0 before dolfinx: x (n, 3), cells (m, 3), normals or None."""

    x: np.ndarray
    cells: np.ndarray
    normals: np.ndarray | None
    check: geometry.SurfaceCheck | None = None


# -- gmsh ---------------------------------------------------------------------------


class _GmshSession:
    """gmsh initialised quietly for one build, finalised whatever happens."""

    def __enter__(self):
        import gmsh

        gmsh.initialize()
        gmsh.option.setNumber("General.Terminal", 0)
        return gmsh

    def __exit__(self, *exc):
        import gmsh

        gmsh.finalize()
        return False


def mesh_cad_surface(gmsh, h: float) -> None:
    """Triangulate the current gmsh model's CAD surfaces with edge length h (no curvature
    sizing, which would override h and spoil convergence studies)."""
    gmsh.model.occ.synchronize()
    gmsh.option.setNumber("Mesh.MeshSizeMin", h)
    gmsh.option.setNumber("Mesh.MeshSizeMax", h)
    # Curvature-based sizing overrides h; it would spoil convergence studies.
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.Algorithm", 6)
    gmsh.model.mesh.generate(2)


def _gmsh_triangles(gmsh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """All nodes and triangles of the current gmsh model: (tags, x, cells)."""
    tags, coords, _ = gmsh.model.mesh.getNodes()
    tags = np.asarray(tags, dtype=np.int64)
    x = np.asarray(coords, dtype=np.float64).reshape(-1, 3)
    element_types, _, element_nodes = gmsh.model.mesh.getElements(dim=2)
    unsupported = [t for t in element_types if t != 2]
    if unsupported:
        names = [gmsh.model.mesh.getElementProperties(t)[0] for t in unsupported]
        raise SurfaceError(f"only triangles are supported, the mesh also has {names}")
    if not len(element_types):
        raise SurfaceError("the mesh has no triangles")
    node_tags = np.asarray(element_nodes[0], dtype=np.int64)
    index_of_tag = np.full(tags.max() + 1, -1, dtype=np.int64)
    index_of_tag[tags] = np.arange(len(tags))
    cells = index_of_tag[node_tags].reshape(-1, 3)
    return tags, x, cells


def _gmsh_node_normals(gmsh, tags: np.ndarray) -> np.ndarray:
    """gmsh's CAD normal at every node, evaluated on the node's parametric coordinates.

    Nodes on a degenerate edge of the parametrisation (the poles of an OCC sphere or
    ellipsoid) give a wrong normal there, so parametric coordinates are moved into the
    interior of the parameter box by 1e-9 of its size; the normal is continuous, so
    the error is of that size.
    """
    index_of_tag = np.full(tags.max() + 1, -1, dtype=np.int64)
    index_of_tag[tags] = np.arange(len(tags))
    normals = np.full((len(tags), 3), np.nan)
    for dim, surface in gmsh.model.getEntities(2):
        node_tags, _, parametric = gmsh.model.mesh.getNodes(
            dim, surface, includeBoundary=True, returnParametricCoord=True)
        uv = np.asarray(parametric, dtype=np.float64).reshape(-1, 2)
        lower, upper = (np.asarray(b) for b in gmsh.model.getParametrizationBounds(dim, surface))
        margin = 1e-9 * (upper - lower)
        uv = np.clip(uv, lower + margin, upper - margin)
        values = np.asarray(gmsh.model.getNormal(surface, uv.ravel())).reshape(-1, 3)
        normals[index_of_tag[np.asarray(node_tags, dtype=np.int64)]] = values
    if not np.all(np.isfinite(normals)):
        raise SurfaceError("gmsh gave no normal for some nodes")
    return normals


def build_gmsh_surface(spec: SurfaceSpec) -> RawSurface:
    """Mesh the spec's shape with gmsh (rank 0 only)."""
    with _GmshSession() as gmsh:
        gmsh.model.add(spec.kind)
        occ = gmsh.model.occ
        if spec.kind == "sphere":
            occ.addSphere(0, 0, 0, spec.radius)
        elif spec.kind == "ellipsoid":
            ball = occ.addSphere(0, 0, 0, 1.0)
            occ.dilate([(3, ball)], 0, 0, 0, spec.a, spec.b, spec.c)
        elif spec.kind == "torus":
            occ.addTorus(0, 0, 0, spec.R, spec.r)
        elif spec.kind in ("perturbed-sphere", "harmonic-sphere"):
            occ.addSphere(0, 0, 0, 1.0)
        mesh_cad_surface(gmsh, spec.h)
        tags, x, cells = _gmsh_triangles(gmsh)
        normals = _gmsh_node_normals(gmsh, tags) if spec.normal_source == "gmsh" else None
    if spec.kind in ("perturbed-sphere", "harmonic-sphere"):
        direction = x / np.linalg.norm(x, axis=1)[:, None]
        x = spec.exact_shape.radius(direction)[:, None] * direction
    return RawSurface(x=x, cells=cells, normals=normals)


# -- files --------------------------------------------------------------------------


def _truncated_header(file: pathlib.Path) -> str | None:
    """Why meshio 5.0 would hang on this file, or None.

    Its OFF and PLY readers skip blank lines up to the next significant one with
    `while True: readline()`, which at the end of the file never ends: an OFF file that
    stops after `OFF`, a PLY file without `end_header`. Both headers are at the top.
    """
    suffix = file.suffix.lower()
    if suffix not in (".off", ".ply"):
        return None
    with open(file, "rb") as stream:
        head = stream.read(1 << 16)
    lines = [line.strip() for line in head.splitlines()]
    if suffix == ".off":
        if lines and lines[0] == b"OFF" and not any(
                line and not line.startswith(b"#") for line in lines[1:]):
            return "truncated: nothing after the OFF line (expected vertex and face counts)"
    elif lines and lines[0] == b"ply" and b"end_header" not in lines:
        return "truncated: the PLY header has no end_header line"
    return None


def _meshio_read(file: pathlib.Path):
    """meshio.read, every failure a SurfaceError with the reader's words.

    meshio 5.0 prints a reader's ReadError, then calls sys.exit(1); other readers raise
    ValueError, IndexError, ... on a truncated file. What meshio prints is captured (it
    would land on the terminal before fluidsurf's message) and its first line, or the
    exception's text, kept for the message.
    """
    import meshio

    truncated = _truncated_header(file)
    if truncated:
        raise SurfaceError(truncated)
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed), contextlib.redirect_stderr(printed):
            return meshio.read(str(file))
    except (Exception, SystemExit) as error:
        said = [line.strip().removeprefix("Error: ")
                for line in printed.getvalue().splitlines() if line.strip()]
        reason = (str(error) if isinstance(error, Exception) and str(error)
                  else said[0] if said else type(error).__name__)
        raise SurfaceError(f"cannot read it as a surface mesh ({reason})") from None


def _say(text: str) -> None:
    """A note on stderr (stdout may carry --json)."""
    print(f"fluidsurf: {text}", file=sys.stderr, flush=True)


def _read_state_surface(path: str) -> RawSurface:
    """The surface of a run's state.npz, read and checked by solver/formats/state.py."""
    from fluidsurf.solver.formats.state import read_state

    try:
        state = read_state(path)
    except InputError as error:
        raise SurfaceError(f"{path}: {str(error).removeprefix(f'--restart {path}: ')}") \
            from None
    _say(f"{path}: the surface of the state at step {state.step}, t = {state.t:.6g}")
    return RawSurface(x=np.asarray(state["x"], dtype=np.float64),
                      cells=np.asarray(state["cells"], dtype=np.int64), normals=None)


def _read_series_frame(path: str, frame_time: float | None):
    """The frame of a .pvd series nearest frame_time (None: the last one)."""
    from fluidsurf.solver.formats.vtk import read_frame, read_series

    frames = read_series(path)
    if not frames:
        raise SurfaceError(f"{path}: the series lists no frames")
    times = np.array([t for t, _ in frames])
    index = len(frames) - 1 if frame_time is None else int(np.argmin(np.abs(times - frame_time)))
    t, file = frames[index]
    which = ("the last" if frame_time is None
             else f"the one nearest frame_time = {frame_time:g}")
    try:
        frame = read_frame(file)
    except SurfaceError as error:
        raise SurfaceError(f"{path}: frame {pathlib.Path(file).name} (t = {t:.6g}): {error}") \
            from None
    which = "its only frame" if len(frames) == 1 else f"{which} of its {len(frames)} frames"
    _say(f"{path}: the surface at t = {t:.6g} ({pathlib.Path(file).name}), {which}")
    return frame


def read_surface_file(path: str, frame_time: float | None = None) -> RawSurface:
    """Read a closed triangulated surface: .msh through gmsh; a run's surface.pvd (the
    frame nearest frame_time, or the last), a .pvtu frame or a .vtu (solver/formats/vtk.py;
    a .vtu it cannot read goes to meshio) or its state.npz (solver/formats/state.py); other
    formats by meshio.

    Raises:
        SurfaceError: naming the file, for a missing, empty or unreadable file (whatever
            the reader raised, meshio's sys.exit included) or one without triangles.
    """
    from fluidsurf.solver.formats.vtk import read_frame

    file = pathlib.Path(path)
    if not file.is_file():
        raise SurfaceError(f"{path}: no such file")
    if file.stat().st_size == 0:
        raise SurfaceError(f"{path}: the file is empty")
    suffix = file.suffix.lower()
    if suffix == ".npz":
        return _read_state_surface(path)
    if suffix in (".pvd", ".pvtu"):
        frame = _read_series_frame(path, frame_time) if suffix == ".pvd" else read_frame(path)
        return RawSurface(x=frame["x"], cells=frame["cells"], normals=None)
    if suffix == ".vtu":
        try:
            frame = read_frame(path)
            return RawSurface(x=frame["x"], cells=frame["cells"], normals=None)
        except SurfaceError:
            pass  # not one fluidsurf reads itself (raw appended data, ...): meshio
    try:
        if file.suffix == ".msh":
            with _GmshSession() as gmsh:
                gmsh.merge(str(file))
                _, x, cells = _gmsh_triangles(gmsh)
        else:
            data = _meshio_read(file)
            blocks = [block.data for block in data.cells if block.type == "triangle"]
            others = sorted({block.type for block in data.cells} - {"triangle", "vertex", "line"})
            if others:
                raise SurfaceError(f"only triangles are supported, the file also has {others}")
            if not blocks:
                raise SurfaceError("the file has no triangles")
            x = np.asarray(data.points, dtype=np.float64)
            cells = np.concatenate(blocks).astype(np.int64)
    except SurfaceError as error:
        raise SurfaceError(f"{path}: {error}") from None
    except (Exception, SystemExit) as error:  # anything from KeyError to ReadError
        raise SurfaceError(f"{path}: cannot read it as a surface mesh "
                           f"({str(error) or type(error).__name__})") from None
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise SurfaceError(f"{path}: points have shape {x.shape}, expected (n, 3)")
    if x.shape[1] == 2:
        raise SurfaceError(f"{path}: the points are planar (2 coordinates); a closed "
                           "surface in R^3 needs 3")
    return RawSurface(x=x, cells=cells, normals=None)


def _merge_coincident_vertices(raw: RawSurface, source: str) -> RawSurface:
    """Merge vertices at identical positions (STL-like files repeat them per triangle)."""
    if not np.all(np.isfinite(raw.x)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(raw.x), axis=1))[0])
        raise SurfaceError(f"{source}: non-finite coordinates: vertex {bad} = {raw.x[bad]}")
    unique, inverse = np.unique(raw.x, axis=0, return_inverse=True)
    if len(unique) == len(raw.x):
        return raw
    cells = raw.cells
    if cells.size and (cells.min() >= 0 and cells.max() < len(raw.x)):
        cells = inverse.reshape(-1)[cells]
    warnings.warn(f"{source}: merged {len(raw.x) - len(unique)} vertices at coincident "
                  "positions", stacklevel=3)
    return RawSurface(x=unique, cells=cells, normals=None)


#: check_surface's problem codes as words for messages.
PROBLEM_NAMES = {
    "index_out_of_range": "vertex index out of range",
    "non_finite_coordinates": "non-finite coordinates",
    "coordinates_too_large": "coordinates too large",
    "degenerate_triangle": "degenerate triangle",
    "duplicate_triangle": "duplicate triangle",
    "open_surface": "open surface (boundary edges)",
    "non_manifold_edge": "non-manifold edge",
    "inconsistent_orientation": "inconsistently oriented triangles",
    "non_manifold_vertex": "non-manifold vertex",
    "empty": "no triangles",
}


def describe_self_intersections(found: geometry.SelfIntersections,
                                name_cells: bool = True) -> str | None:
    """'N pairs of triangles intersect (cells a and b, at (x, y, z))', or None if none.

    The location is the centroid of the first pair's intersection; name_cells=False
    leaves the cell indices out (a distributed mesh's gathered numbering means nothing
    to the user). A capped search says "at least N".
    """
    n = len(found.pairs)
    if not n:
        return None
    where = "(" + ", ".join(f"{c:.4g}" for c in found.points[0]) + ")"
    first, second = (int(c) for c in found.pairs[0])
    example = f"cells {first} and {second}, at {where}" if name_cells else f"one at {where}"
    if found.complete:
        return f"{n} pair{'s' if n > 1 else ''} of triangles intersect ({example})"
    return f"at least {n} pairs of triangles intersect ({example}; the search stops at {n})"


def validate_surface(raw: RawSurface, source: str) -> RawSurface:
    """Check a triangulation before dolfinx; flip inward ones, drop unused vertices.

    Raises:
        SurfaceError: naming the source and the first problem found (index out of
            range, non-finite or too large coordinates, degenerate or duplicate
            triangles, open, non-manifold or inconsistently oriented surfaces; then
            triangles that intersect each other, named by their 0-based indices in the
            input's order; then several connected components).
    """
    cells = np.asarray(raw.cells)
    if cells.ndim != 2 or cells.shape[1] != 3:
        raise SurfaceError(f"{source}: cells have shape {cells.shape}, expected (m, 3)")
    too_large = np.iinfo(np.int32).max
    if cells.size and (cells.max() > too_large or cells.min() < -too_large):
        bad = int(np.flatnonzero(np.any((cells > too_large) | (cells < -too_large), axis=1))[0])
        raise SurfaceError(f"{source}: vertex index out of range: cell {bad} = "
                           f"{cells[bad].tolist()}, allowed [0, {len(raw.x) - 1}]")
    x = np.ascontiguousarray(raw.x, dtype=np.float64)
    cells = np.ascontiguousarray(cells, dtype=np.int32)
    check = geometry.check_surface(x, cells)
    if not check.ok:
        name = PROBLEM_NAMES.get(check.problem, check.problem)
        raise SurfaceError(f"{source}: {name}: {check.message}")
    try:
        intersections = describe_self_intersections(geometry.self_intersections(x, cells))
    except ValueError as error:  # not expected after check_surface: still named
        raise SurfaceError(f"{source}: cannot search it for self-intersections ({error})") \
            from None
    if intersections:
        of = f" of {check.n_components} connected components" if check.n_components > 1 else ""
        raise SurfaceError(f"{source}: self-intersecting surface{of}: {intersections}")
    if check.n_components != 1:
        raise SurfaceError(f"{source}: {check.n_components} connected components; fluidsurf "
                           "simulates one closed surface (put each component in a file of "
                           "its own)")
    normals = raw.normals
    if check.n_unreferenced_vertices:
        used = np.zeros(len(x), dtype=bool)
        used[cells.ravel()] = True
        renumber = np.cumsum(used) - 1
        warnings.warn(f"{source}: dropped {check.n_unreferenced_vertices} vertices that no "
                      "triangle uses", stacklevel=2)
        x, cells = np.ascontiguousarray(x[used]), np.ascontiguousarray(renumber[cells], np.int32)
        normals = None if normals is None else normals[used]
    if check.inward:
        warnings.warn(f"{source}: the triangles are oriented inward (enclosed volume "
                      f"{check.signed_volume:.6g} < 0); flipped them", stacklevel=2)
        cells = np.ascontiguousarray(cells[:, ::-1])
    if normals is not None:
        mesh_normals = geometry.vertex_normals(x, cells, "angle")
        if np.mean(np.sum(mesh_normals * normals, axis=1)) < 0:
            normals = -normals
    return RawSurface(x=x, cells=cells, normals=normals, check=check)


def build_raw_surface(spec: SurfaceSpec) -> RawSurface:
    """Build or read the spec's triangulation and validate it (rank 0 only)."""
    if spec.kind == "file":
        raw = _merge_coincident_vertices(read_surface_file(spec.path, spec.frame_time),
                                         spec.source)
    else:
        raw = build_gmsh_surface(spec)
    return validate_surface(raw, spec.source)


# -- dolfinx ------------------------------------------------------------------------


@dataclasses.dataclass
class Surface:
    """A dolfinx manifold mesh with its vertex geometry and initial vertex normals.

    Attributes:
        spec: what was built.
        mesh: the dolfinx mesh (triangles in R^3), serial or distributed.
        vertex_geometry: the C++ kernels on this mesh (P1 dof order).
        normals: initial unit vertex normals (n_local, 3) in P1 dof order.
        normal_source: where the normals came from (exact | gmsh | mesh-angle | mesh-area).
        exact_shape: the closed form, or None.
        mean_edge_length: of the triangulation as built or read (t = 0), on every rank.
    """

    spec: SurfaceSpec
    mesh: object
    vertex_geometry: VertexGeometry
    normals: np.ndarray
    normal_source: str
    exact_shape: exact.ExactShape | None
    mean_edge_length: float | None = None


def warn_ignored_h(spec: SurfaceSpec, mean_edge_length: float) -> None:
    """Warn that a scene's h does not apply to a file surface (unless it is the file's
    own mean edge length, as in a run's scene.toml)."""
    given = spec.given_h
    if spec.kind != "file" or given is None:
        return
    if abs(given - mean_edge_length) <= 1e-6 * mean_edge_length:
        return
    warnings.warn(f"{spec.source}: [surface] h = {given!r} is ignored for a file surface: its "
                  f"triangles are the mesh (mean edge length {mean_edge_length:.6g}, which "
                  "scene.toml records as h)", stacklevel=2)


def surface_domain() -> ufl.Mesh:
    """The UFL domain of a P1 triangle mesh in R^3 (geometric dimension 3)."""
    return ufl.Mesh(ufl.VectorElement("Lagrange", ufl.Cell("triangle", geometric_dimension=3), 1))


def _partition_cells(comm, parts: int, graph, ghosting: bool):
    """dolfinx's graph partitioner for `create_cell_partitioner`: each cell's rank, from
    the dual graph of the cells (global indices). The cells are all on rank 0, where the
    surface is made, so METIS partitions the whole graph there: the same partition in
    every run, where dolfinx's default (PT-SCOTCH) draws a different one each time (at
    3,086 cells on two ranks 1,512 / 1,574, 1,543 / 1,543, 1,544 / 1,542 in three runs),
    and with it different rounding and GMRES iterations.

    ghosting (dolfinx 0.5's cell partitioner always asks for it): each cell's owner
    followed by the other ranks of its neighbours, as dolfinx's own partitioners
    return; dolfinx relies on them to find the vertices the ranks share even without
    ghost cells (owners alone left 59 vertices of a torus duplicated on two ranks)."""
    indptr, indices = graph.offsets, graph.array
    n = graph.num_nodes
    if len(indices) and indices.max() >= n:
        raise RuntimeError("the cells to partition are not all on one rank")
    owner = partition(indptr, indices, parts)
    if not ghosting:
        return cpp.graph.AdjacencyList_int32(owner)
    cell = np.repeat(np.arange(n, dtype=np.int64), np.diff(indptr))
    other = owner[indices] != owner[cell]
    # Each cell's distinct other ranks (sorted), after its owner.
    ghosts = np.unique(cell[other] * parts + owner[indices][other])
    ghost_cell, ghost_rank = np.divmod(ghosts, parts)
    counts = 1 + np.bincount(ghost_cell, minlength=n)
    offsets = np.concatenate([[0], np.cumsum(counts)]).astype(np.int32)
    destinations = np.empty(offsets[-1], dtype=np.int32)
    destinations[offsets[:-1]] = owner
    ghost_place = offsets[ghost_cell] + 1 + (np.arange(len(ghost_cell))
                                             - np.searchsorted(ghost_cell, ghost_cell))
    destinations[ghost_place] = ghost_rank
    return cpp.graph.AdjacencyList_int32(destinations, offsets)


def create_surface(spec: SurfaceSpec, comm: MPI.Comm = MPI.COMM_WORLD) -> Surface:
    """Build the spec's surface on rank 0 and distribute it as a dolfinx mesh.

    Raises:
        SurfaceError / InputError: on every rank, if rank 0 found a problem.
    """
    raw, failure, mean_edge_length = None, None, None
    if comm.rank == 0:
        try:
            raw = build_raw_surface(spec)
            measures = geometry.measure_mesh(raw.x, raw.cells)
            mean_edge_length = measures.edge_length_sum / measures.edge_count
        except (SurfaceError, InputError) as error:
            failure = error
    failure, mean_edge_length = comm.bcast((failure, mean_edge_length), root=0)
    if failure is not None:
        raise failure

    if comm.rank == 0:
        cells, x = raw.cells.astype(np.int64), raw.x
    else:
        cells, x = np.empty((0, 3), dtype=np.int64), np.empty((0, 3), dtype=np.float64)
    mesh = dmesh.create_mesh(comm, cells, x, surface_domain(), ghost_mode=dmesh.GhostMode.none,
                             partitioner=cpp.mesh.create_cell_partitioner(_partition_cells))
    vertex_geometry = VertexGeometry(mesh)

    source = spec.normal_source
    if source == "exact":
        normals = spec.exact_shape.normal(vertex_geometry.x)
    elif source == "gmsh":
        all_normals = comm.bcast(raw.normals if comm.rank == 0 else None, root=0)
        node_input_index = np.asarray(mesh.geometry.input_global_indices, dtype=np.int64)
        normals = all_normals[node_input_index[vertex_geometry.node_of_dof]]
    else:
        normals = vertex_geometry.mesh_normals(source)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    return Surface(spec=spec, mesh=mesh, vertex_geometry=vertex_geometry, normals=normals,
                   normal_source=source, exact_shape=spec.exact_shape,
                   mean_edge_length=float(mean_edge_length))
