"""ParaView output of the surface, written and read without dolfinx: VTK XML files.

A series (a run's `surface`, or `fluidsurf surface --out X.pvd`), per frame k:

    NAME_pR_KKKKKK.vtu   rank R's piece: the triangles it owns and the vertices they use
    NAMEKKKKKK.pvtu      written by rank 0: the frame, listing each rank's piece once
    NAME.pvd             the collection of frames with their times, rewritten after every
                         frame through a temporary file and os.replace, so that an
                         interrupted or killed run's index lists every frame written

Each piece is a VTK XML UnstructuredGrid (version 1.0) of plain triangles (VTK_TRIANGLE
= 5), every array inline base64 binary, uncompressed, little-endian, with UInt64 size
headers: the variant that VTK, ParaView and meshio (Debian 12's python3-meshio) all
read. Point data are float64 in the piece's vertex order, plus the integer `vertex_id`,
each vertex's index in the input numbering (the order of the arrays the mesh was built
from: the same on any number of ranks, the order of state.npz); cell data `rank`, the
rank that owns the triangle; field data `TimeValue`, the frame's time. Vertices on the
boundary between two pieces appear in both. (meshio cannot read a piece without cells,
which a rank that owns none writes; VTK and fluidsurf can.)

Reading (`read_frame`, `read_series`) parses with xml.etree.ElementTree and numpy only:
no eval, no pickles. It reads this module's files, pieces of other VTK XML writers in
ascii, binary or base64-appended form (uncompressed or zlib; not raw appended data),
and the older dolfinx output (Lagrange triangles, each piece listed once per field).
A malformed file is a SurfaceError naming the file.
"""

from __future__ import annotations

import base64
import math
import os
import pathlib
import xml.etree.ElementTree as ElementTree
import zlib
from xml.sax.saxutils import quoteattr

import numpy as np

from fluidsurf.solver.errors import SurfaceError

VTK_TRIANGLE = 5
VTK_LAGRANGE_TRIANGLE = 69  # dolfinx's P1 triangle: read as a triangle

#: VTK XML type names and the numpy types they are written and read as (little-endian).
VTK_TYPES = {"Float32": "<f4", "Float64": "<f8", "Int8": "<i1", "Int16": "<i2",
             "Int32": "<i4", "Int64": "<i8", "UInt8": "<u1", "UInt16": "<u2",
             "UInt32": "<u4", "UInt64": "<u8"}
_WRITE_TYPES = {"f": "Float64", "i": "Int64", "u": "Int64", "b": "UInt8"}

HEADER = '<?xml version="1.0"?>\n'
FILE_ATTRIBUTES = 'version="1.0" byte_order="LittleEndian" header_type="UInt64"'


# -- writing ------------------------------------------------------------------------------


def _binary(values: np.ndarray) -> str:
    """Base64 of a UInt64 byte count followed by the values' little-endian bytes."""
    data = np.ascontiguousarray(values).tobytes()
    return base64.b64encode(np.uint64(len(data)).tobytes() + data).decode("ascii")


def _vtk_type(values: np.ndarray) -> tuple[str, np.ndarray]:
    """The VTK type name an array is written as, and the array in that type."""
    kind = values.dtype.kind
    if kind not in _WRITE_TYPES:
        raise TypeError(f"cannot write an array of type {values.dtype} to VTK")
    name = "Int32" if values.dtype == np.int32 else _WRITE_TYPES[kind]
    return name, values.astype(VTK_TYPES[name], copy=False)


def data_array(values, name: str | None = None, tuples: bool = False) -> str:
    """One <DataArray> element (float arrays as Float64, integers as Int64 or Int32);
    a 2-D array's columns are its components."""
    values = np.asarray(values)
    vtk_type, values = _vtk_type(values)
    attributes = f'type="{vtk_type}"'
    if name is not None:
        attributes += f" Name={quoteattr(name)}"
    if values.ndim == 2:
        attributes += f' NumberOfComponents="{values.shape[1]}"'
    if tuples:
        attributes += f' NumberOfTuples="{len(values)}"'
    return f'<DataArray {attributes} format="binary">{_binary(values)}</DataArray>\n'


def _topology_xml(cells: np.ndarray) -> str:
    """<Cells> of triangles (connectivity and offsets as Int32 where they fit)."""
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    small = 3 * len(cells) < 2**31 and (not cells.size or cells.max() < 2**31)
    cells = cells.astype(np.int32 if small else np.int64)
    offsets = 3 * np.arange(1, len(cells) + 1, dtype=cells.dtype)
    types = np.full(len(cells), VTK_TRIANGLE, dtype=np.uint8)
    return ("<Cells>\n" + data_array(cells.ravel(), "connectivity")
            + data_array(offsets, "offsets") + data_array(types, "types") + "</Cells>\n")


def _arrays_xml(arrays: dict) -> str:
    return "".join(data_array(values, name) for name, values in arrays.items())


def _piece_xml(x: np.ndarray, n_cells: int, points: str, topology: str, cell_data: str,
               time: float | None) -> str:
    """A .vtu's text from its parts: the <DataArray>s of the point data (`points`) and of
    the cell data, and the <Cells> element (`topology`)."""
    field = ""
    if time is not None:
        field = ("<FieldData>\n" + data_array(np.array([float(time)]), "TimeValue", True)
                 + "</FieldData>\n")
    return (f'{HEADER}<VTKFile type="UnstructuredGrid" {FILE_ATTRIBUTES}>\n<UnstructuredGrid>\n'
            f'{field}<Piece NumberOfPoints="{len(x)}" NumberOfCells="{n_cells}">\n'
            f"<PointData>\n{points}</PointData>\n<CellData>\n{cell_data}</CellData>\n"
            f"<Points>\n{data_array(np.asarray(x, dtype=np.float64).reshape(-1, 3))}</Points>\n"
            f"{topology}</Piece>\n</UnstructuredGrid>\n</VTKFile>\n")


def write_vtu(path, x, cells, point_data: dict | None = None, cell_data: dict | None = None,
              time: float | None = None) -> None:
    """Write one .vtu: triangles `cells` (m, 3) on vertices `x` (n, 3), point data (n,) or
    (n, k) arrays, cell data (m,) arrays, and the time as field data TimeValue."""
    cells = np.asarray(cells).reshape(-1, 3)
    text = _piece_xml(np.asarray(x), len(cells), _arrays_xml(point_data or {}),
                      _topology_xml(cells), _arrays_xml(cell_data or {}), time)
    with open(path, "w") as file:
        file.write(text)


def _pvtu_xml(point_arrays: list[tuple[str, str, int]], sources: list[str]) -> str:
    def declare(vtk_type, name, components):
        text = f'<PDataArray type="{vtk_type}"'
        if name is not None:
            text += f" Name={quoteattr(name)}"
        if components > 1:
            text += f' NumberOfComponents="{components}"'
        return text + "/>\n"

    pieces = "".join(f"<Piece Source={quoteattr(source)}/>\n" for source in sources)
    return (f'{HEADER}<VTKFile type="PUnstructuredGrid" {FILE_ATTRIBUTES}>\n'
            '<PUnstructuredGrid GhostLevel="0">\n<PPointData>\n'
            + "".join(declare(*array) for array in point_arrays)
            + "</PPointData>\n<PCellData>\n" + declare("Int32", "rank", 1)
            + "</PCellData>\n<PPoints>\n" + declare("Float64", None, 3) + "</PPoints>\n"
            + pieces + "</PUnstructuredGrid>\n</VTKFile>\n")


def pvd_xml(frames: list[tuple[float, str]]) -> str:
    """A .pvd collection of (time, file) frames (times in full precision)."""
    rows = "".join(f'<DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(name)}/>\n'
                   for t, name in frames)
    return f'{HEADER}<VTKFile type="Collection" version="1.0">\n<Collection>\n{rows}' \
           "</Collection>\n</VTKFile>\n"


def write_pvd(path, frames: list[tuple[float, str]]) -> None:
    """Write a .pvd atomically: a temporary file beside it, then os.replace."""
    path = pathlib.Path(path)
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(pvd_xml(frames))
    os.replace(temporary, path)


class SurfaceSeries:
    """A .pvd series of a distributed surface with vertex fields; `write` is collective.

    Args:
        directory: the folder of the files (it must exist on every rank's file system).
        surface: a Surface (solver/mesh/surfaces.py): its mesh, vertex geometry and partition.
        name: the files' stem (`surface` gives surface.pvd, surface000000.pvtu,
            surface_p0_000000.vtu).

    Each rank's piece holds its owned cells and the vertices (P1 dofs) they use,
    in dof order; the topology, vertex_id and rank arrays are encoded once.
    """

    def __init__(self, directory, surface, name: str = "surface"):
        geometry = surface.vertex_geometry
        self.comm = surface.mesh.comm
        self.geometry = geometry
        self.directory = pathlib.Path(directory)
        self.name = name
        cells = np.asarray(geometry.owned_cells, dtype=np.int64).reshape(-1, 3)
        self.used = np.unique(cells)  # the dofs the owned cells use, owned ones first
        local_cells = np.searchsorted(self.used, cells)
        self.vertex_id = geometry.input_indices()[self.used]
        self.n_cells = len(cells)
        self._topology = _topology_xml(local_cells)
        self._cell_data = data_array(np.full(self.n_cells, self.comm.rank, dtype=np.int32),
                                     "rank")
        self._vertex_id = data_array(self.vertex_id, "vertex_id")
        self.frames: list[tuple[float, str]] = []  # (t, .pvtu name), on every rank

    def piece_name(self, rank: int, number: int) -> str:
        return f"{self.name}_p{rank}_{number:06d}.vtu"

    def write(self, t: float, fields: dict[str, np.ndarray]) -> str:
        """Write frame t: fields are vertex arrays (n_local,) or (n_local, k) in P1 dof
        order (a Function's x.array[:n_local], reshaped); returns the .pvtu's name.

        Raises OSError on every rank if any rank could not write its piece (nothing is
        then added to the .pvd)."""
        number = len(self.frames)
        piece = self.directory / self.piece_name(self.comm.rank, number)
        point_data = {name: np.asarray(values)[self.used] for name, values in fields.items()}
        arrays = [(_vtk_type(values)[0], name, values.shape[1] if values.ndim == 2 else 1)
                  for name, values in point_data.items()]
        problem = None
        try:
            text = _piece_xml(self.geometry.x[self.used], self.n_cells,
                              _arrays_xml(point_data) + self._vertex_id, self._topology,
                              self._cell_data, t)
            with open(piece, "w") as file:
                file.write(text)
        except OSError as error:
            problem = f"{piece}: {error.strerror or error}"
        problems = [p for p in self.comm.allgather(problem) if p]
        if problems:
            raise OSError(f"cannot write the surface frame: {problems[0]}")
        frame = f"{self.name}{number:06d}.pvtu"
        self.frames.append((float(t), frame))
        if self.comm.rank == 0:
            sources = [self.piece_name(rank, number) for rank in range(self.comm.size)]
            (self.directory / frame).write_text(
                _pvtu_xml(arrays + [("Int64", "vertex_id", 1)], sources))
            write_pvd(self.directory / f"{self.name}.pvd", self.frames)
        return frame


# -- reading ------------------------------------------------------------------------------


def _parse(path) -> ElementTree.Element:
    try:
        root = ElementTree.parse(str(path)).getroot()
    except FileNotFoundError:
        raise SurfaceError(f"{path}: no such file") from None
    except ElementTree.ParseError as error:
        with open(path, "rb") as file:
            raw = b'encoding="raw"' in file.read()
        if raw:
            raise SurfaceError(f"{path}: raw appended binary data is not read (save it as "
                               "ascii or binary, or with base64-encoded appended data)") from None
        raise SurfaceError(f"{path}: not a VTK XML file, or a truncated one ({error})") from None
    except OSError as error:
        raise SurfaceError(f"{path}: cannot read it ({error.strerror or error})") from None
    if root.tag != "VTKFile":
        raise SurfaceError(f"{path}: not a VTK XML file (root element <{root.tag}>)")
    return root


def _relative_file(path: pathlib.Path, name: str | None, what: str) -> pathlib.Path:
    """A file a .pvd or .pvtu names: a relative path inside its folder."""
    if not name:
        raise SurfaceError(f"{path}: a {what} without a file name")
    relative = pathlib.PurePosixPath(name.replace("\\", "/"))
    if relative.is_absolute() or ".." in relative.parts or ":" in name:
        raise SurfaceError(f"{path}: {what} {name!r} is not a file beside it (only relative "
                           "paths inside its folder are followed)")
    return path.parent / relative


class _ArrayReader:
    """Decodes the DataArrays of one VTK XML file (its header type, byte order,
    compressor and appended data)."""

    def __init__(self, path, root: ElementTree.Element):
        self.path = path
        header = root.get("header_type", "UInt32")
        if header not in ("UInt32", "UInt64"):
            raise SurfaceError(f"{path}: header_type {header!r}: expected UInt32 or UInt64")
        order = root.get("byte_order", "LittleEndian")
        if order not in ("LittleEndian", "BigEndian"):
            raise SurfaceError(f"{path}: byte_order {order!r}")
        self.endian = "<" if order == "LittleEndian" else ">"
        self.header = np.dtype(self.endian + VTK_TYPES[header][1:])
        compressor = root.get("compressor")
        if compressor not in (None, "vtkZLibDataCompressor"):
            raise SurfaceError(f"{path}: compressor {compressor!r} is not read (only "
                               "uncompressed or vtkZLibDataCompressor data)")
        self.compressed = compressor is not None
        self.appended = None
        appended = root.find("AppendedData")
        if appended is not None:
            if appended.get("encoding") != "base64":
                raise SurfaceError(f"{path}: raw appended data is not read (save it as "
                                   "ascii or binary, or with base64 encoding)")
            text = (appended.text or "").strip()
            if not text.startswith("_"):
                raise SurfaceError(f"{path}: appended data does not start with '_'")
            self.appended = text[1:]

    def _fail(self, name, reason):
        raise SurfaceError(f"{self.path}: data array {name!r}: {reason}")

    def _decode(self, text: str, name: str) -> bytes:
        """Base64 -> the bytes of one array: a header (the byte count; compressed: the
        block count, sizes and the compressed sizes of the blocks), then the data, the
        two encoded together or one after the other (the header then ends in '=')."""
        size = self.header.itemsize

        def chars(count):  # base64 characters of `count` bytes
            return 4 * math.ceil(count / 3)

        def numbers(count):
            raw = base64.b64decode(text[: chars(count * size)])[: count * size]
            if len(raw) < count * size:
                self._fail(name, "truncated header")
            return np.frombuffer(raw, self.header).astype(np.int64)

        try:
            if self.compressed:
                blocks = int(numbers(1)[0])
                if blocks < 0 or chars((3 + blocks) * size) > len(text):
                    self._fail(name, f"a header of {blocks} blocks does not fit the data")
                sizes = numbers(3 + blocks)[3:]
                header_bytes = (3 + blocks) * size
            else:
                sizes = numbers(1)
                header_bytes = size
            total = int(sizes.sum())
            if min(sizes, default=0) < 0 or total < 0:
                self._fail(name, "negative sizes in the header")
            head = chars(header_bytes)
            if text[head - 1: head] == "=":  # header encoded on its own
                data = base64.b64decode(text[head: head + chars(total)])
            else:
                data = base64.b64decode(text[: chars(header_bytes + total)])[header_bytes:]
            if len(data) < total:
                self._fail(name, f"{len(data)} bytes of data, its header says {total}")
            if not self.compressed:
                return data[:total]
            starts = np.concatenate([[0], np.cumsum(sizes)])
            return b"".join(zlib.decompress(data[starts[i]: starts[i + 1]])
                            for i in range(len(sizes)))
        except (ValueError, IndexError, zlib.error) as error:
            self._fail(name, f"cannot decode it ({error})")

    def read(self, element: ElementTree.Element) -> np.ndarray:
        name = element.get("Name", "(unnamed)")
        vtk_type = element.get("type")
        if vtk_type not in VTK_TYPES:
            self._fail(name, f"unknown type {vtk_type!r}")
        dtype = np.dtype(self.endian + VTK_TYPES[vtk_type][1:])
        form = element.get("format", "ascii")
        if form == "ascii":
            try:
                values = np.array((element.text or "").split(), dtype=float)
            except ValueError as error:
                self._fail(name, f"not numbers ({error})")
            if dtype.kind != "f":
                if not np.all(values == np.round(values)):
                    self._fail(name, f"non-integers in an array of type {vtk_type}")
            values = values.astype(dtype.newbyteorder("="))
        elif form in ("binary", "appended"):
            if form == "binary":
                text = "".join((element.text or "").split())
            else:
                if self.appended is None:
                    self._fail(name, "format appended, but the file has no AppendedData")
                try:
                    offset = int(element.get("offset", ""))
                except ValueError:
                    self._fail(name, f"offset {element.get('offset')!r}")
                text = self.appended[offset:]
            data = self._decode(text, name)
            if len(data) % dtype.itemsize:
                self._fail(name, f"{len(data)} bytes is not a whole number of {vtk_type}")
            values = np.frombuffer(data, dtype).astype(dtype.newbyteorder("="))
        else:
            self._fail(name, f"unknown format {form!r}")
        components = element.get("NumberOfComponents", "1") or "1"
        try:
            components = int(components)
        except ValueError:
            self._fail(name, f"NumberOfComponents {components!r}")
        if components > 1:
            if values.size % components:
                self._fail(name, f"{values.size} values is not a whole number of "
                                 f"{components}-component tuples")
            values = values.reshape(-1, components)
        return values


def _count(path, piece, key) -> int:
    try:
        value = int(piece.get(key, ""))
    except ValueError:
        raise SurfaceError(f"{path}: <Piece> {key} = {piece.get(key)!r}") from None
    if value < 0:
        raise SurfaceError(f"{path}: <Piece> {key} = {value}")
    return value


def _read_piece(path) -> dict:
    """One .vtu: x, cells (local indices), point_data, cell_data, time."""
    root = _parse(path)
    if root.get("type") != "UnstructuredGrid":
        raise SurfaceError(f"{path}: a VTK file of type {root.get('type')!r}, expected "
                           "UnstructuredGrid (.vtu)")
    reader = _ArrayReader(path, root)
    grid = root.find("UnstructuredGrid")
    if grid is None:
        raise SurfaceError(f"{path}: no <UnstructuredGrid>")
    time = None
    for array in grid.findall("FieldData/DataArray"):
        if array.get("Name") == "TimeValue":
            values = reader.read(array)
            if values.size:
                time = float(values.ravel()[0])
    pieces = grid.findall("Piece")
    if not pieces:
        raise SurfaceError(f"{path}: no <Piece>")
    parts = []
    for piece in pieces:
        n, m = _count(path, piece, "NumberOfPoints"), _count(path, piece, "NumberOfCells")
        points = piece.find("Points/DataArray")
        if points is None:
            raise SurfaceError(f"{path}: a <Piece> without <Points>")
        x = reader.read(points)
        if x.size != 3 * n:
            raise SurfaceError(f"{path}: {x.size} point coordinates for NumberOfPoints = {n} "
                               "(3 each expected)")
        x = x.reshape(n, 3).astype(np.float64)
        arrays = {array.get("Name"): array for array in piece.findall("Cells/DataArray")}
        missing = [key for key in ("connectivity", "offsets", "types") if key not in arrays]
        if missing:
            raise SurfaceError(f"{path}: <Cells> has no {', '.join(missing)} array")
        connectivity = reader.read(arrays["connectivity"]).ravel()
        offsets = reader.read(arrays["offsets"]).ravel()
        types = reader.read(arrays["types"]).ravel()
        if len(offsets) != m or len(types) != m:
            raise SurfaceError(f"{path}: {len(offsets)} offsets and {len(types)} cell types for "
                               f"NumberOfCells = {m}")
        other = sorted(set(types.tolist()) - {VTK_TRIANGLE, VTK_LAGRANGE_TRIANGLE})
        if other:
            raise SurfaceError(f"{path}: cells of VTK type {other}: only triangles (5) are "
                               "supported")
        if (m and (offsets[-1] != len(connectivity) or np.any(np.diff(offsets) != 3)
                   or offsets[0] != 3)) or (not m and len(connectivity)):
            raise SurfaceError(f"{path}: the cell offsets are not those of triangles (3 "
                               f"vertices each, {len(connectivity)} in all)")
        cells = connectivity.astype(np.int64).reshape(m, 3)
        if m and (cells.min() < 0 or cells.max() >= n):
            raise SurfaceError(f"{path}: vertex index out of range in the cells: allowed "
                               f"[0, {n - 1}]")
        parts.append({"x": x, "cells": cells,
                      "point_data": _data_arrays(reader, piece, "PointData", n, "point", path),
                      "cell_data": _data_arrays(reader, piece, "CellData", m, "cell", path)})
    if len(parts) == 1:
        return {**parts[0], "time": time}
    return {**_concatenate(path, parts), "time": time}


def _concatenate(path, parts: list[dict]) -> dict:
    """Pieces side by side (cells renumbered), the arrays every piece has."""
    names = [set(part["point_data"]) for part in parts]
    cell_names = [set(part["cell_data"]) for part in parts]
    if any(n != names[0] for n in names) or any(n != cell_names[0] for n in cell_names):
        raise SurfaceError(f"{path}: the pieces hold different arrays")
    starts = np.cumsum([0] + [len(part["x"]) for part in parts])
    return {
        "x": np.concatenate([part["x"] for part in parts]),
        "cells": np.concatenate([part["cells"] + start for part, start in zip(parts, starts)]),
        "point_data": {name: np.concatenate([part["point_data"][name] for part in parts])
                       for name in parts[0]["point_data"]},
        "cell_data": {name: np.concatenate([part["cell_data"][name] for part in parts])
                      for name in parts[0]["cell_data"]},
    }


def _canonical(frame: dict) -> dict:
    """Vertices in vertex_id order (shared ones once) and cells in a fixed order, so
    that a frame reads the same whatever the number of ranks that wrote it."""
    x, cells = frame["x"], frame["cells"]
    point_data, cell_data = frame["point_data"], frame["cell_data"]
    ids = point_data.get("vertex_id")
    if ids is not None:
        if ids.dtype.kind not in "iu":
            raise SurfaceError(f"{frame['path']}: vertex_id is not an integer array")
        unique, first, inverse = np.unique(ids, return_index=True, return_inverse=True)
        scale = float(np.abs(x).max()) if x.size else 1.0
        if x.size and np.abs(x - x[first][inverse]).max() > 1e-9 * max(scale, 1e-300):
            raise SurfaceError(f"{frame['path']}: pieces put the same vertex_id at different "
                               "positions")
        x = x[first]
        point_data = {name: values[first] for name, values in point_data.items()}
        cells = inverse.reshape(-1)[cells]
    if len(cells):
        # each triangle from its smallest vertex (orientation kept), then sorted
        shift = np.argmin(cells, axis=1)
        rows = np.arange(len(cells))[:, None]
        cells = cells[rows, (shift[:, None] + np.arange(3)) % 3]
        order = np.lexsort(cells.T[::-1])
        cells = cells[order]
        cell_data = {name: values[order] for name, values in cell_data.items()}
    return {"x": x, "cells": cells, "point_data": point_data, "cell_data": cell_data,
            "time": frame["time"]}


def read_frame(path) -> dict:
    """Read a frame, a .pvtu (its pieces merged) or a single .vtu.

    Returns {"x": (n, 3) float64, "cells": (m, 3) int64, "point_data": {name: (n,) or
    (n, k) array}, "cell_data": {name: (m,) array}, "time": float or None}. With a
    `vertex_id` point array (fluidsurf's frames), vertices shared by pieces are kept
    once and returned in vertex_id order, so a frame written on any number of ranks
    reads the same; cells start at their smallest vertex (orientation kept) and are
    sorted. A .pvtu that lists a piece several times (older dolfinx output) reads it once.

    Raises:
        SurfaceError: naming the file, for a missing, malformed or truncated file, one
            of other cells than triangles, or pieces that disagree.
    """
    path = pathlib.Path(path)
    root = _parse(path)
    kind = root.get("type")
    if kind == "UnstructuredGrid":
        frame = _read_piece(path)
    elif kind == "PUnstructuredGrid":
        grid = root.find("PUnstructuredGrid")
        if grid is None:
            raise SurfaceError(f"{path}: no <PUnstructuredGrid>")
        sources = [_relative_file(path, piece.get("Source"), "piece")
                   for piece in grid.findall("Piece")]
        sources = list(dict.fromkeys(sources))
        if not sources:
            raise SurfaceError(f"{path}: lists no pieces")
        parts = [_read_piece(source) for source in sources]
        times = {part["time"] for part in parts}
        frame = {**_concatenate(path, parts), "time": parts[0]["time"]}
        if len(times) > 1:
            raise SurfaceError(f"{path}: its pieces have different times {sorted(times, key=str)}")
    else:
        raise SurfaceError(f"{path}: a VTK file of type {kind!r}; a frame is a .pvtu "
                           "(PUnstructuredGrid) or a .vtu (UnstructuredGrid)"
                           + ("; a .pvd is a series (read_series)" if kind == "Collection"
                              else ""))
    frame["path"] = path
    return _canonical(frame)


def read_series(pvd_path) -> list[tuple[float, str]]:
    """The frames of a .pvd collection, in its order: [(time, path of the frame's file)],
    the paths relative to the .pvd's folder joined to it. Only relative paths inside
    that folder are followed.

    Raises:
        SurfaceError: naming the file, for a missing or malformed .pvd.
    """
    path = pathlib.Path(pvd_path)
    root = _parse(path)
    collection = root.find("Collection")
    if root.get("type") != "Collection" or collection is None:
        raise SurfaceError(f"{path}: not a .pvd collection (VTKFile type "
                           f"{root.get('type')!r})")
    frames = []
    for data_set in collection.findall("DataSet"):
        try:
            t = float(data_set.get("timestep", ""))
        except ValueError:
            raise SurfaceError(f"{path}: DataSet timestep {data_set.get('timestep')!r} is "
                               "not a number") from None
        if not math.isfinite(t):
            raise SurfaceError(f"{path}: DataSet timestep {t!r} is not finite")
        frames.append((t, str(_relative_file(path, data_set.get("file"), "DataSet"))))
    return frames


def _data_arrays(reader, piece, section: str, count: int, kind: str, path) -> dict:
    """A piece's PointData or CellData arrays by name, each checked to hold `count`
    tuples (kind: "point" or "cell", for the message)."""
    arrays = {}
    for array in piece.findall(f"{section}/DataArray"):
        values = reader.read(array)
        if len(values) != count:
            raise SurfaceError(f"{path}: {kind} data {array.get('Name')!r} has {len(values)} "
                               f"tuples for {count} {kind}s")
        arrays[array.get("Name")] = values
    return arrays
