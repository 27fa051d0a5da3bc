"""A run's ParaView series (solver/formats/vtk.py) read by VTK, ParaView and meshio: one
piece per rank listed once, plain triangles, the fields, the times of measures.csv, the
index complete after every frame; read_frame / read_series, and bad files refused."""

import csv
import json
import pathlib
import re
import shutil
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from conftest import FLUIDSURF, mpirun_command, run_command
from fluidsurf.solver.errors import SurfaceError
from fluidsurf.solver.formats.vtk import read_frame, read_series, write_vtu

SCENE = ('[surface]\nkind = "perturbed-sphere"\nh = 0.25\nr0 = 0.4\n[time]\ntau = 0.01\n'
         't_end = 0.05\n[output]\nevery = 2\nplots = false\n')
FIELDS = {"V": 1, "v": 3, "p": 1, "H": 1, "nu": 3, "vertex_id": 1}


def measures(folder) -> list[dict]:
    with open(folder / "measures.csv") as file:
        return list(csv.DictReader(file))


def pvd_frames(folder) -> list[tuple[float, str]]:
    """(time, file) of surface.pvd, from its XML (plain VTK has no .pvd reader)."""
    root = ElementTree.parse(folder / "surface.pvd").getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def vtk_read(path):
    vtk = pytest.importorskip("vtk", reason="python3-vtk9 is not installed")
    reader = (vtk.vtkXMLPUnstructuredGridReader() if str(path).endswith(".pvtu")
              else vtk.vtkXMLUnstructuredGridReader())
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput()


@pytest.fixture(scope="module")
def serial_run(tmp_path_factory):
    """The scene run on one rank in this process; at every output step, what the .pvd
    lists right after the frame (what a kill at that moment would leave)."""
    from mpi4py import MPI

    from fluidsurf.solver.scene.scene import load_scene
    from fluidsurf.solver.stepping.run import run_scene

    folder = tmp_path_factory.mktemp("vtk")
    (folder / "scene.toml").write_text(SCENE)
    listed = []

    def after_output(simulation, row):
        listed.append((simulation.t, read_series(folder / "run" / "surface.pvd")))

    run_scene(load_scene(str(folder / "scene.toml")), str(folder / "run"), MPI.COMM_SELF,
              progress=False, on_output=after_output)
    return folder / "run", listed


@pytest.fixture(scope="module")
def parallel_run(serial_run):
    out = serial_run[0].parent / "run2"
    scene = serial_run[0].parent / "scene.toml"
    result = run_command(mpirun_command(2) + [FLUIDSURF, "run", str(scene), "--out", str(out),
                                              "--quiet"], timeout=300)
    assert result.returncode == 0, result.stderr
    return out


def check_frame(grid, cells: int):
    """A frame as VTK reads it: the mesh's cells once, triangles, every field."""
    assert grid.GetNumberOfCells() == cells
    assert {grid.GetCellType(i) for i in range(cells)} == {5}  # VTK_TRIANGLE
    points = grid.GetNumberOfPoints()
    data = grid.GetPointData()
    for name, components in FIELDS.items():
        array = data.GetArray(name)
        assert array is not None, name
        assert array.GetNumberOfTuples() == points and array.GetNumberOfComponents() == components
    assert grid.GetCellData().GetArray("rank").GetNumberOfTuples() == cells
    from vtk.util.numpy_support import vtk_to_numpy

    return vtk_to_numpy(data.GetArray("vertex_id"))


def test_vtk_reads_each_frame_once_with_its_fields_and_times(serial_run):
    out, _ = serial_run
    mesh = json.loads((out / "provenance.json").read_text())["mesh"]
    rows = measures(out)
    frames = pvd_frames(out)
    # a frame at every output step (pvd_every = 0), the last at the run's last t
    assert [t for t, _ in frames] == [float(row["t"]) for row in rows]
    assert frames[-1][0] == float(rows[-1]["t"]) == 0.05
    for _, name in frames:
        grid = vtk_read(out / name)
        ids = check_frame(grid, mesh["cells"])
        assert grid.GetNumberOfPoints() == mesh["vertices"]  # one rank: each vertex once
        assert sorted(ids) == list(range(mesh["vertices"]))
        pieces = [p.get("Source") for p in ElementTree.parse(out / name).getroot().iter("Piece")]
        assert pieces == ["surface_p0_" + name.removeprefix("surface").replace("pvtu", "vtu")]


def test_the_index_lists_every_frame_as_soon_as_it_is_written(serial_run):
    _, listed = serial_run
    assert len(listed) == 4
    for count, (t, frames) in enumerate(listed, start=1):
        assert len(frames) == count and frames[-1][0] == t
        assert pathlib.Path(frames[-1][1]).is_file()


def test_read_frame_and_read_series(serial_run):
    out, _ = serial_run
    series = read_series(out / "surface.pvd")
    assert [t for t, _ in series] == [t for t, _ in pvd_frames(out)]
    assert all(isinstance(t, float) and isinstance(path, str) for t, path in series)
    state = np.load(out / "state.npz")
    frame = read_frame(series[-1][1])
    assert set(frame) >= {"x", "cells", "point_data", "time"} and frame["time"] == 0.05
    n = len(state["x"])
    assert frame["x"].shape == (n, 3) and frame["cells"].shape == (len(state["cells"]), 3)
    assert frame["cells"].dtype.kind == "i"
    assert {name: values.shape[1:] for name, values in frame["point_data"].items()} == {
        "V": (), "v": (3,), "p": (), "H": (), "nu": (3,), "vertex_id": ()}
    # vertex_id order: the input numbering of state.npz
    assert np.array_equal(frame["point_data"]["vertex_id"], np.arange(n))
    np.testing.assert_array_equal(frame["x"], state["x"])
    for name in ("V", "v", "p", "nu"):
        np.testing.assert_array_equal(frame["point_data"][name], state[name])
    # the same triangles as the state's (each from its smallest vertex, sorted)
    rolled = np.array([np.roll(c, -int(np.argmin(c))) for c in state["cells"]])
    np.testing.assert_array_equal(frame["cells"], rolled[np.lexsort(rolled.T[::-1])])
    # a single piece reads the same
    piece = read_frame(out / "surface_p0_000003.vtu")
    np.testing.assert_array_equal(piece["x"], frame["x"])
    np.testing.assert_array_equal(piece["cells"], frame["cells"])


def test_meshio_reads_a_piece(serial_run):
    meshio = pytest.importorskip("meshio")
    out, _ = serial_run
    mesh = json.loads((out / "provenance.json").read_text())["mesh"]
    data = meshio.read(str(out / "surface_p0_000003.vtu"))
    assert len(data.points) == mesh["vertices"]
    cells = [(block.type, len(block.data)) for block in data.cells]
    assert cells == [("triangle", mesh["cells"])]
    assert set(data.point_data) == set(FIELDS)
    assert data.point_data["v"].shape == (mesh["vertices"], 3)
    assert float(data.field_data["TimeValue"][0]) == 0.05


@pytest.mark.mpi
def test_two_ranks_write_a_piece_each_merged_to_the_one_rank_frame(serial_run, parallel_run):
    out, _ = serial_run
    mesh = json.loads((out / "provenance.json").read_text())["mesh"]
    frames = pvd_frames(parallel_run)
    assert [t for t, _ in frames] == [float(row["t"]) for row in measures(parallel_run)]
    assert [t for t, _ in frames] == [t for t, _ in pvd_frames(out)]
    for t, name in frames:
        pieces = [p.get("Source") for p in
                  ElementTree.parse(parallel_run / name).getroot().iter("Piece")]
        assert len(pieces) == 2 and len(set(pieces)) == 2
        grid = vtk_read(parallel_run / name)
        ids = check_frame(grid, mesh["cells"])
        # the vertices on the pieces' boundary appear in both
        assert grid.GetNumberOfPoints() > mesh["vertices"]
        assert len(np.unique(ids)) == mesh["vertices"]
        one, two = read_frame(out / name), read_frame(parallel_run / name)
        assert one["time"] == two["time"] == t
        np.testing.assert_array_equal(one["cells"], two["cells"])
        np.testing.assert_allclose(two["x"], one["x"], rtol=0, atol=1e-11)
        for field, values in one["point_data"].items():
            scale = max(np.abs(values).max(), 1.0)
            np.testing.assert_allclose(two["point_data"][field], values, rtol=0,
                                       atol=1e-9 * scale, err_msg=field)
        assert sorted(set(two["cell_data"]["rank"].tolist())) == [0, 1]


PVPYTHON_SCRIPT = """
import json, sys
from paraview.simple import PVDReader
reader = PVDReader(FileName=sys.argv[1])
times = list(reader.TimestepValues)
reader.UpdatePipeline(times[-1])
info = reader.GetDataInformation()
arrays = reader.PointData.keys()
print(json.dumps({"times": times, "cells": info.GetNumberOfCells(),
                  "points": info.GetNumberOfPoints(), "arrays": list(arrays)}))
"""


def test_paraview_reads_the_series(serial_run, tmp_path):
    pvpython = shutil.which("pvpython")
    if pvpython is None:
        # Debian 12's python3-paraview (which has pvpython) conflicts with python3-vtk9,
        # which the rest of this file reads with: one of the two is installed at a time.
        pytest.skip("pvpython is not on PATH (Debian packages paraview and python3-paraview, "
                    "which replaces python3-vtk9)")
    out, _ = serial_run
    mesh = json.loads((out / "provenance.json").read_text())["mesh"]
    script = tmp_path / "read.py"
    script.write_text(PVPYTHON_SCRIPT)
    result = run_command([pvpython, "--force-offscreen-rendering", str(script),
                          str(out / "surface.pvd")], timeout=300)
    assert result.returncode == 0, result.stderr
    found = json.loads(result.stdout.strip().splitlines()[-1])
    assert found["times"] == [t for t, _ in pvd_frames(out)]
    assert found["cells"] == mesh["cells"] and found["points"] == mesh["vertices"]
    assert set(FIELDS) <= set(found["arrays"])


# -- files that travel: what read_frame and read_series refuse, what they accept -----------

TETRAHEDRON_X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRAHEDRON_CELLS = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def pvtu_listing(path, sources):
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="PUnstructuredGrid" version="1.0">\n'
                    "<PUnstructuredGrid>\n" + "".join(f'<Piece Source="{s}"/>\n' for s in sources)
                    + "</PUnstructuredGrid>\n</VTKFile>\n")
    return path


def test_a_piece_listed_several_times_is_read_once(tmp_path):
    """The earlier dolfinx writer listed each piece once per field."""
    write_vtu(tmp_path / "piece.vtu", TETRAHEDRON_X, TETRAHEDRON_CELLS,
              {"f": np.arange(4.0)}, time=1.5)
    frame = read_frame(pvtu_listing(tmp_path / "frame.pvtu", ["piece.vtu"] * 5))
    assert frame["x"].shape == (4, 3) and frame["cells"].shape == (4, 3)
    assert frame["time"] == 1.5


def test_bad_files_are_surface_errors_naming_the_file(tmp_path):
    write_vtu(tmp_path / "good.vtu", TETRAHEDRON_X, TETRAHEDRON_CELLS, {"f": np.arange(4.0)})
    text = (tmp_path / "good.vtu").read_text()
    cases = {
        "truncated.vtu": text[: len(text) // 2],
        "not_xml.vtu": "solid x\n",
        "bad_base64.vtu": text.replace('format="binary">', 'format="binary">@@', 1),
        "short_data.vtu": text.replace('NumberOfPoints="4"', 'NumberOfPoints="5"'),
        "tetra.vtu": re.sub(r'(Name="types") format="binary">[^<]*<',
                            r'\1 format="ascii">10 10 10 10<', text),
        "series.vtu": '<?xml version="1.0"?><VTKFile type="Collection"><Collection/></VTKFile>',
    }
    for name, content in cases.items():
        path = tmp_path / name
        path.write_text(content)
        with pytest.raises(SurfaceError) as error:
            read_frame(path)
        assert str(error.value).startswith(f"{path}: "), (name, str(error.value))
    # a .pvtu: pieces outside its folder are not followed; missing pieces are named
    for sources, words in ((["../good.vtu"], "not a file beside it"),
                           (["/etc/hostname"], "not a file beside it"),
                           (["missing.vtu"], "missing.vtu: no such file")):
        path = pvtu_listing(tmp_path / "frame.pvtu", sources)
        with pytest.raises(SurfaceError, match=words):
            read_frame(path)
    # a .pvd
    pvd = tmp_path / "bad.pvd"
    pvd.write_text('<VTKFile type="Collection"><Collection><DataSet timestep="x" file="a.pvtu"/>'
                   "</Collection></VTKFile>")
    with pytest.raises(SurfaceError, match=f"{pvd}: DataSet timestep 'x'"):
        read_series(pvd)
    pvd.write_text('<VTKFile type="Collection"><Collection><DataSet timestep="0"')
    with pytest.raises(SurfaceError, match=f"{pvd}: not a VTK XML file"):
        read_series(pvd)


@pytest.mark.slow
def test_fluidsurf_surface_writes_a_series_and_a_vtu_with_the_same_writer(tmp_path):
    for name in ("torus.pvd", "torus.vtu"):
        result = run_command([FLUIDSURF, "surface", "torus", "--h", "0.2", "--json", "--out",
                              str(tmp_path / name)], timeout=120)
        assert result.returncode == 0, result.stderr
        report = json.loads(result.stdout)
        path = tmp_path / ("torus000000.pvtu" if name.endswith(".pvd") else name)
        grid = vtk_read(path)
        assert grid.GetNumberOfCells() == report["cells"]
        assert grid.GetNumberOfPoints() == report["vertices"]
        assert {grid.GetCellType(i) for i in range(report["cells"])} == {5}
        for field, components in {"nu": 3, "H": 1, "K": 1, "vertex_id": 1}.items():
            array = grid.GetPointData().GetArray(field)
            assert array.GetNumberOfTuples() == report["vertices"]
            assert array.GetNumberOfComponents() == components
    assert read_series(tmp_path / "torus.pvd") == [(0.0, str(tmp_path / "torus000000.pvtu"))]
