"""Surfaces: gmsh builders, the file loader, and every bad input's error (none hangs)."""

import json
import pathlib
import re

import numpy as np
import pytest
from mpi4py import MPI

from conftest import FLUIDSURF, cached_surface, mpirun_command, run_command
from fluidsurf import geometry
from fluidsurf.solver.errors import InputError, SurfaceError
from fluidsurf.solver.mesh.surface_report import ERROR_KEYS, REPORT_KEYS, surface_report
from fluidsurf.solver.mesh.surfaces import (RawSurface, build_raw_surface, create_surface,
                                            read_surface_file, validate_surface)
from fluidsurf.solver.scene.surface_spec import SurfaceSpec

TETRAHEDRON_X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
TETRAHEDRON_CELLS = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])


def write_off(path: pathlib.Path, x, cells) -> pathlib.Path:
    lines = ["OFF", f"{len(x)} {len(cells)} 0"]
    lines += [" ".join(str(v) for v in point) for point in x]
    lines += ["3 " + " ".join(str(int(i)) for i in cell) for cell in cells]
    path.write_text("\n".join(lines) + "\n")
    return path


def tetrahedra_sharing_vertex():
    """The tetrahedron and its point reflection (orientation reversed back): vertex 0 shared."""
    x = np.vstack([TETRAHEDRON_X, -TETRAHEDRON_X[1:]])
    renumber = np.array([0, 4, 5, 6])
    return x, np.vstack([TETRAHEDRON_CELLS, renumber[TETRAHEDRON_CELLS[:, ::-1]]])


def tetrahedra_sharing_edge():
    """The tetrahedron and its half-turn about the x axis: edge (0, 1) in four triangles."""
    x = np.vstack([TETRAHEDRON_X, (TETRAHEDRON_X * [1, -1, -1])[2:]])
    renumber = np.array([0, 1, 4, 5])
    return x, np.vstack([TETRAHEDRON_CELLS, renumber[TETRAHEDRON_CELLS]])


BAD_SURFACES = {
    "open_surface": (TETRAHEDRON_X, TETRAHEDRON_CELLS[:3], "open"),
    "inconsistent_orientation": (
        TETRAHEDRON_X, np.vstack([TETRAHEDRON_CELLS[:3], TETRAHEDRON_CELLS[3, ::-1]]), "orient"),
    "degenerate_triangle": (TETRAHEDRON_X, np.vstack([TETRAHEDRON_CELLS, [0, 0, 1]]), "degenerate"),
    "degenerate_zero_area": (
        np.vstack([TETRAHEDRON_X, [2.0, 0, 0]]), np.vstack([TETRAHEDRON_CELLS, [0, 1, 4]]),
        "degenerate"),
    "duplicate_triangle": (
        TETRAHEDRON_X, np.vstack([TETRAHEDRON_CELLS, TETRAHEDRON_CELLS[1, [1, 2, 0]]]),
        "duplicate"),
    "index_out_of_range": (TETRAHEDRON_X, np.vstack([TETRAHEDRON_CELLS[:3], [1, 2, 7]]), "range"),
    "negative_index": (TETRAHEDRON_X, np.vstack([TETRAHEDRON_CELLS[:3], [1, 2, -1]]), "range"),
    "non_finite_coordinates": (
        np.vstack([TETRAHEDRON_X[:3], [np.nan, 0, 1]]), TETRAHEDRON_CELLS, "non-finite"),
    "non_manifold_edge": (*tetrahedra_sharing_edge(), "manifold"),
    "non_manifold_vertex": (*tetrahedra_sharing_vertex(), "manifold"),
}


@pytest.mark.parametrize("case", sorted(BAD_SURFACES))
def test_bad_triangulation_is_rejected_before_dolfinx(case):
    x, cells, word = BAD_SURFACES[case]
    with pytest.raises(SurfaceError) as error:
        validate_surface(RawSurface(x=x, cells=cells, normals=None), "bad.off")
    message = str(error.value)
    print(message)
    assert message.startswith("bad.off: ")
    assert word in message.lower()


@pytest.mark.parametrize("case", ["open_surface", "non_manifold_vertex", "index_out_of_range",
                                  "non_finite_coordinates"])
def test_bad_file_through_the_cli_names_file_and_problem(tmp_path, case):
    x, cells, word = BAD_SURFACES[case]
    path = write_off(tmp_path / f"{case}.off", x, cells)
    result = run_command([FLUIDSURF, "surface", str(path)], timeout=120)
    assert result.returncode == 2, result.stderr
    assert str(path) in result.stderr and word in result.stderr.lower(), result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.slow
@pytest.mark.mpi
def test_bad_file_under_mpi_fails_on_every_rank_without_hanging(tmp_path):
    x, cells, _ = BAD_SURFACES["index_out_of_range"]
    path = write_off(tmp_path / "bad.off", x, cells)
    result = run_command(mpirun_command(2) + [FLUIDSURF, "surface", str(path)], timeout=120)
    assert result.returncode != 0
    assert "out of range" in result.stderr


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(SurfaceError, match="no such file"):
        build_raw_surface(SurfaceSpec(kind="file", path=str(tmp_path / "nothing.off")))
    garbage = tmp_path / "garbage.obj"
    garbage.write_text("this is not a mesh\n")
    with pytest.raises(SurfaceError, match="garbage.obj"):
        build_raw_surface(SurfaceSpec(kind="file", path=str(garbage)))


def test_inward_surface_is_flipped_with_a_warning(tmp_path):
    path = write_off(tmp_path / "inward.off", TETRAHEDRON_X, TETRAHEDRON_CELLS[:, ::-1])
    with pytest.warns(UserWarning, match="inward"):
        raw = build_raw_surface(SurfaceSpec(kind="file", path=str(path)))
    assert raw.check.inward
    volume = np.einsum("ij,ij->i", raw.x[raw.cells[:, 0]],
                       np.cross(raw.x[raw.cells[:, 1]], raw.x[raw.cells[:, 2]])).sum() / 6
    assert volume == pytest.approx(1 / 6)


def test_repeated_vertices_are_merged_and_unused_ones_dropped(tmp_path):
    # Every triangle with its own copies of its vertices (as STL files do), plus an
    # unused vertex.
    x = np.vstack([TETRAHEDRON_X[TETRAHEDRON_CELLS.ravel()], [[5.0, 5.0, 5.0]]])
    cells = np.arange(12).reshape(4, 3)
    path = write_off(tmp_path / "soup.off", x, cells)
    with pytest.warns(UserWarning):
        raw = build_raw_surface(SurfaceSpec(kind="file", path=str(path)))
    assert len(raw.x) == 4 and raw.check.euler_characteristic == 2


@pytest.mark.parametrize("fields, key", [
    (dict(kind="sphere", h=0.0), "surface.h"),
    (dict(kind="sphere", h=-0.1), "surface.h"),
    (dict(kind="sphere", radius=0.0), "surface.radius"),
    (dict(kind="torus", R=1.0, r=1.0), "surface.r"),
    (dict(kind="torus", R=1.0, r=1.5), "surface.r"),
    (dict(kind="ellipsoid", b=-1.0), "surface.b"),
    (dict(kind="perturbed-sphere", r0=1.0), "surface.r0"),
    (dict(kind="perturbed-sphere", r0=-1.2), "surface.r0"),
    (dict(kind="cube"), "surface.kind"),
    (dict(kind="sphere", normals="magic"), "surface.normals"),
    (dict(kind="sphere", h=float("nan")), "surface.h"),
])
def test_shape_parameters_out_of_range(fields, key):
    with pytest.raises(InputError) as error:
        SurfaceSpec(**fields)
    assert str(error.value).startswith(key)
    assert "allowed" in str(error.value)


def test_cli_rejects_parameters_before_meshing():
    result = run_command([FLUIDSURF, "surface", "torus", "--R", "1", "--r", "2"], timeout=60)
    assert result.returncode == 2
    assert "surface.r = 2.0" in result.stderr and "0 < r < R" in result.stderr


@pytest.mark.parametrize("kind, fields, chi", [
    ("sphere", dict(radius=1.5), 2), ("ellipsoid", dict(a=1.0, b=0.8, c=0.6), 2),
    ("torus", dict(R=1.0, r=0.4), 0), ("perturbed-sphere", dict(r0=0.4), 2)])
def test_builders_give_closed_outward_surfaces(kind, fields, chi):
    report = surface_report(cached_surface(kind=kind, h=0.1, **fields))
    assert report["euler_characteristic"] == chi
    assert report["volume"] > 0
    assert 0.08 < report["h_mean"] < 0.12 or kind == "perturbed-sphere"
    assert report["min_quality"] > 0.3
    assert set(REPORT_KEYS + ERROR_KEYS) <= set(report)
    exact_area = {"sphere": 4 * np.pi * 1.5**2, "torus": 4 * np.pi**2 * 0.4}.get(kind)
    if exact_area:
        assert report["area"] == pytest.approx(exact_area, rel=0.01)


def test_perturbed_sphere_vertices_lie_on_the_exact_surface():
    surface = cached_surface(kind="perturbed-sphere", h=0.1, r0=0.4)
    x = surface.vertex_geometry.x
    length = np.linalg.norm(x, axis=1)
    radius = surface.exact_shape.radius(x / length[:, None])
    assert np.max(np.abs(length - radius)) < 1e-12
    assert surface.normal_source == "exact"
    report = surface_report(surface)
    assert report["normal_error_max"] < 1e-12


@pytest.mark.slow
def test_msh_and_meshio_files_round_trip(tmp_path):
    """A surface written by fluidsurf is read back with the same statistics."""
    for suffix in (".msh", ".vtu", ".obj"):
        out = tmp_path / f"torus{suffix}"
        result = run_command([FLUIDSURF, "surface", "torus", "--h", "0.1", "--out", str(out),
                              "--json"], timeout=120)
        assert result.returncode == 0, result.stderr
        built = json.loads(result.stdout)
        result = run_command([FLUIDSURF, "surface", str(out), "--json"], timeout=120)
        assert result.returncode == 0, result.stderr
        read = json.loads(result.stdout)
        assert read["normal_source"] == "mesh-fit"
        for key in ("vertices", "cells", "euler_characteristic", "genus"):
            assert read[key] == built[key]
        for key in ("area", "volume", "h_max", "h_mean"):
            assert read[key] == pytest.approx(built[key], rel=1e-12)
        assert "H_error_l2" not in read


# -- self-intersections, components, huge coordinates, unreadable files -------------------


def icosphere(levels: int = 2):
    """The subdivided icosahedron of test_geometry_kernels (outward, unit sphere)."""
    from test_geometry_kernels import icosphere as build

    return build(levels)


def sphere_pushed_through():
    """An icosphere whose vertex 0 goes through the centre to beyond the antipode."""
    x, cells = icosphere()
    x = x.copy()
    x[0] *= -1.5
    return x, cells


def two_spheres(shift):
    x, cells = icosphere()
    return np.vstack([x, x + shift]), np.vstack([cells, cells + len(x)])


INTERSECTING = {
    "pushed_vertex": (sphere_pushed_through, "self-intersecting surface: 10 pairs"),
    "overlapping_spheres": (lambda: two_spheres([0.5, 0.2, 0.0]),
                            "self-intersecting surface of 2 connected components: "),
}


@pytest.mark.parametrize("case", sorted(INTERSECTING))
def test_self_intersecting_files_are_refused(tmp_path, case):
    make, words = INTERSECTING[case]
    x, cells = make()
    path = write_off(tmp_path / f"{case}.off", x, cells)
    with pytest.raises(SurfaceError) as error:
        create_surface(SurfaceSpec(kind="file", path=str(path)), MPI.COMM_SELF)
    message = str(error.value)
    assert message.startswith(f"{path}: {words}"), message
    # one pair named by its cells and where they meet
    match = re.search(r"\(cells (\d+) and (\d+), at \(([^)]*)\)\)$", message)
    assert match, message
    first, second = int(match.group(1)), int(match.group(2))
    point = np.array([float(c) for c in match.group(3).split(",")])
    for cell in (first, second):  # the point is in both triangles' planes and boxes
        corners = x[cells[cell]]
        normal = np.cross(corners[1] - corners[0], corners[2] - corners[0])
        assert abs(np.dot(point - corners[0], normal / np.linalg.norm(normal))) < 1e-3
        assert np.all(point > corners.min(axis=0) - 1e-3)
        assert np.all(point < corners.max(axis=0) + 1e-3)

    result = run_command([FLUIDSURF, "surface", str(path)], timeout=120)
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0] == f"fluidsurf: error: {message}", result.stderr


def test_the_unmoved_sphere_and_every_builder_pass_the_self_intersection_check(tmp_path):
    x, cells = icosphere()
    raw = validate_surface(RawSurface(x=x, cells=cells, normals=None), "sphere.off")
    assert raw.check.n_components == 1
    for kind in ("sphere", "torus", "perturbed-sphere", "ellipsoid"):
        raw = build_raw_surface(SurfaceSpec(kind=kind, h=0.1))
        assert len(geometry.self_intersections(raw.x, raw.cells).pairs) == 0


def test_several_components_are_refused(tmp_path):
    x, cells = two_spheres([3.0, 0.0, 0.0])  # disjoint: no intersection
    path = write_off(tmp_path / "two.off", x, cells)
    with pytest.raises(SurfaceError, match=re.escape(
            f"{path}: 2 connected components; fluidsurf simulates one closed surface")):
        build_raw_surface(SurfaceSpec(kind="file", path=str(path)))
    result = run_command([FLUIDSURF, "surface", str(path)], timeout=120)
    assert result.returncode == 2 and "2 connected components" in result.stderr
    assert "genus" not in result.stdout


def test_huge_coordinates_are_named_before_they_make_nan_areas():
    x = TETRAHEDRON_X.copy()
    x[3, 2] = 1e300
    with pytest.raises(SurfaceError) as error:
        validate_surface(RawSurface(x=x, cells=TETRAHEDRON_CELLS, normals=None), "big.off")
    assert str(error.value) == ("big.off: coordinates too large: vertex 3 has coordinate "
                                "1e+300: coordinates beyond 1e+100 in magnitude overflow "
                                "areas and volumes")
    # 1e100 itself is fine: the volume 1e300 / 6 is still a double
    raw = validate_surface(RawSurface(x=TETRAHEDRON_X * 1e100, cells=TETRAHEDRON_CELLS,
                                      normals=None), "large.off")
    assert raw.check.signed_volume == pytest.approx(1e300 / 6)


UNREADABLE = {
    "empty.off": "", "empty.obj": "", "empty.stl": "", "empty.msh": "", "empty.vtu": "",
    "header_only.off": "OFF\n",  # meshio's reader loops forever on it
    "counts_only.off": "OFF\n4 4 0\n",
    "truncated.off": "OFF\n4 4 0\n0 0 0\n1 0 0\n",
    "blank.off": "\n \n",
    "truncated.stl": "solid x\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\n",
    "truncated.ply": "ply\nformat ascii 1.0\nelement vertex 4\n",  # no end_header: hangs too
    "truncated.vtu": '<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid"',
    "truncated.msh": "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n",
}


@pytest.mark.parametrize("name", sorted(UNREADABLE))
def test_empty_and_truncated_files_are_surface_errors(tmp_path, name):
    path = tmp_path / name
    path.write_text(UNREADABLE[name])
    with pytest.raises(SurfaceError, match=re.escape(f"{path}: ")):
        read_surface_file(str(path))
    result = run_command([FLUIDSURF, "surface", str(path)], timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"fluidsurf: error: {path}: "), \
        result.stderr
    assert result.stdout == ""
    if not UNREADABLE[name]:
        assert lines[0].endswith("the file is empty")


# -- a run's output as the input surface; h of a file surface ------------------------------

EARLIER_SCENE = ('[surface]\nkind = "perturbed-sphere"\nh = 0.25\n[time]\ntau = 0.01\n'
                 't_end = 0.03\n[output]\nevery = 1\nplots = false\n')


def run_in_process(scene_text: str, folder: pathlib.Path) -> pathlib.Path:
    from fluidsurf.solver.scene.scene import load_scene
    from fluidsurf.solver.stepping.run import run_scene

    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.toml.in").write_text(scene_text)
    out = folder / "run"
    run_scene(load_scene(str(folder / "scene.toml.in")), str(out), MPI.COMM_SELF,
              progress=False)
    return out


def measures(folder: pathlib.Path) -> list[dict]:
    import csv

    with open(folder / "measures.csv") as file:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(file)]


def from_file(path, extra: str = "") -> str:
    return (f'[surface]\nkind = "file"\npath = "{path}"\n{extra}[time]\ntau = 0.01\n'
            "t_end = 0.01\n[output]\nplots = false\n")


@pytest.fixture(scope="module")
def earlier_run(tmp_path_factory):
    return run_in_process(EARLIER_SCENE, tmp_path_factory.mktemp("earlier"))


@pytest.mark.parametrize("name, said", [
    ("surface.pvd", "the surface at t = 0.03 (surface000003.pvtu), the last of its 4 frames"),
    ("state.npz", "the surface of the state at step 3, t = 0.03"),
    ("surface000003.pvtu", None), ("surface_p0_000003.vtu", None)])
def test_a_runs_last_frame_or_state_starts_a_new_run(earlier_run, tmp_path, capsys, name, said):
    out = run_in_process(from_file(earlier_run / name), tmp_path)
    if said:
        assert f"fluidsurf: {earlier_run / name}: {said}" in capsys.readouterr().err
    last, first = measures(earlier_run)[-1], measures(out)[0]
    assert first["t"] == 0.0
    for key in ("area", "volume", "extent_x", "extent_y", "extent_z"):
        assert first[key] == pytest.approx(last[key], rel=1e-12, abs=1e-14), key
    before = json.loads((earlier_run / "provenance.json").read_text())["mesh"]
    after = json.loads((out / "provenance.json").read_text())["mesh"]
    assert (after["vertices"], after["cells"]) == (before["vertices"], before["cells"])


def test_frame_time_takes_the_nearest_frame_and_says_so(earlier_run, tmp_path, capsys):
    out = run_in_process(from_file(earlier_run / "surface.pvd", "frame_time = 0.012\n"),
                         tmp_path)
    assert ("the surface at t = 0.01 (surface000001.pvtu), the one nearest frame_time = 0.012 "
            "of its 4 frames") in capsys.readouterr().err
    row = measures(earlier_run)[1]
    assert row["t"] == 0.01
    assert measures(out)[0]["area"] == pytest.approx(row["area"], rel=1e-12)
    assert measures(out)[0]["volume"] == pytest.approx(row["volume"], rel=1e-12)


def test_frame_time_is_only_for_a_series():
    for fields in (dict(kind="file", path="mesh.off"), dict(kind="sphere")):
        with pytest.raises(InputError, match=r"surface.frame_time = 1.0 is out of range: "
                                             r"allowed only with kind = \"file\" and a path "
                                             r"to a .pvd"):
            SurfaceSpec(frame_time=1.0, **fields)
    assert SurfaceSpec(kind="file", path="run/surface.pvd", frame_time=1.0).frame_time == 1.0


def test_a_file_surface_ignores_h_with_one_warning_and_records_its_own(earlier_run, tmp_path):
    import tomllib
    import warnings

    assert SurfaceSpec(kind="sphere").h == 0.1
    spec = SurfaceSpec(kind="file", path="mesh.off", h=0.2)
    assert spec.h is None and spec.given_h == 0.2
    state = np.load(earlier_run / "state.npz")
    measured = geometry.measure_mesh(state["x"], state["cells"].astype(np.int32))
    h = measured.edge_length_sum / measured.edge_count
    with pytest.warns(UserWarning) as caught:
        out = run_in_process(from_file(earlier_run / "state.npz", "h = 0.3\n"), tmp_path / "a")
    ours = [str(w.message) for w in caught if "is ignored" in str(w.message)]
    assert ours == [f"{earlier_run / 'state.npz'}: [surface] h = 0.3 is ignored for a file "
                    f"surface: its triangles are the mesh (mean edge length {h:.6g}, which "
                    "scene.toml records as h)"]
    recorded = tomllib.loads((out / "scene.toml").read_text())["surface"]
    assert recorded["h"] == pytest.approx(h, rel=1e-12)
    # the scene as run runs again without the warning, and so does a scene without h
    again = (out / "scene.toml").read_text()
    for text in (again, from_file(earlier_run / "state.npz")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            out = run_in_process(text, tmp_path / f"b{len(text)}")
        assert not [w for w in caught if "is ignored" in str(w.message)]
        assert tomllib.loads((out / "scene.toml").read_text())["surface"]["h"] == \
            pytest.approx(h, rel=1e-12)


def test_broken_run_outputs_are_surface_errors_naming_the_file(earlier_run, tmp_path):
    cases = {
        "truncated.pvd": (earlier_run / "surface.pvd").read_text()[:60],
        "no_frames.pvd": '<VTKFile type="Collection"><Collection/></VTKFile>',
        "missing_frame.pvd": ('<VTKFile type="Collection"><Collection><DataSet timestep="0" '
                              'file="gone.pvtu"/></Collection></VTKFile>'),
        "garbage.npz": "not a zip file",
    }
    for name, text in cases.items():
        path = tmp_path / name
        path.write_text(text)
        with pytest.raises(SurfaceError, match=re.escape(f"{path}: ")):
            read_surface_file(str(path))
    result = run_command([FLUIDSURF, "surface", str(tmp_path / "missing_frame.pvd")],
                         timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"fluidsurf: error: {tmp_path / 'missing_frame.pvd'}: frame gone.pvtu (t = 0): "
        f"{tmp_path / 'gone.pvtu'}: no such file"]


# -- the harmonic sphere r = 1 + amplitude P_l(cos theta) ----------------------------


@pytest.mark.parametrize("fields, key", [
    (dict(l=1), "surface.l"), (dict(l=9), "surface.l"), (dict(l=2.0), "surface.l"),
    (dict(l=True), "surface.l"), (dict(amplitude=1.0), "surface.amplitude"),
    (dict(amplitude=-1.0), "surface.amplitude"),
    (dict(amplitude=float("nan")), "surface.amplitude"), (dict(h=0.6), "surface.h"),
])
def test_harmonic_sphere_parameters_out_of_range(fields, key):
    with pytest.raises(InputError) as error:
        SurfaceSpec(kind="harmonic-sphere", **fields)
    assert str(error.value).startswith(key) and "allowed" in str(error.value)


@pytest.mark.parametrize("kind, fields", [("sphere", dict(l=2)),
                                          ("perturbed-sphere", dict(amplitude=0.1))])
def test_harmonic_keys_belong_to_the_harmonic_sphere_only(kind, fields):
    with pytest.raises(InputError, match='only with kind = "harmonic-sphere"'):
        SurfaceSpec(kind=kind, **fields)


def test_harmonic_sphere_is_built_on_the_exact_surface():
    default = SurfaceSpec(kind="harmonic-sphere")
    assert (default.l, default.amplitude, default.normal_source) == (2, 0.01, "exact")
    surface = cached_surface(kind="harmonic-sphere", h=0.1, l=3, amplitude=0.3)
    x = surface.vertex_geometry.x
    length = np.linalg.norm(x, axis=1)
    assert np.max(np.abs(length - surface.exact_shape.radius(x / length[:, None]))) < 1e-12
    # r = 1 + amplitude P_3(+-1) = 1 +- amplitude at the poles (vertices of gmsh's sphere).
    z = x[:, 2] / length
    assert length[np.argmax(z)] == pytest.approx(1.3, abs=1e-9)
    assert length[np.argmin(z)] == pytest.approx(0.7, abs=1e-9)
    assert surface.normal_source == "exact"
    report = surface_report(surface)
    assert report["euler_characteristic"] == 2 and report["min_quality"] > 0.3
    assert report["normal_error_max"] < 1e-12
    # H and K reconstructed from the exact normals converge at second order: L2 errors
    # 0.453 / 0.589 at h = 0.2, 0.128 / 0.170 at h = 0.1, 0.038 / 0.050 at h = 0.05.
    coarse = surface_report(cached_surface(kind="harmonic-sphere", h=0.2, l=3, amplitude=0.3))
    assert report["H_error_l2"] < 0.15 and report["K_error_l2"] < 0.2
    assert coarse["H_error_l2"] > 3 * report["H_error_l2"]
    assert coarse["K_error_l2"] > 3 * report["K_error_l2"]
    raw = build_raw_surface(SurfaceSpec(kind="harmonic-sphere", h=0.1, l=3, amplitude=0.3))
    assert len(geometry.self_intersections(raw.x, raw.cells).pairs) == 0


def test_harmonic_sphere_scene_keys():
    """l and amplitude are [surface] keys (ints and floats checked like every key), and
    only a harmonic sphere's scene carries them (a sphere's scene.toml, and its state's
    fingerprint, are those of before)."""
    from fluidsurf.solver.scene.scene import scene_from_dict

    base = {"surface": {"kind": "harmonic-sphere", "h": 0.2},
            "time": {"tau": 0.01, "t_end": 0.1}}
    scene = scene_from_dict(base, overrides=["surface.l=3", "surface.amplitude=0.01"])
    assert scene.as_dict()["surface"]["l"] == 3
    assert scene.as_dict()["surface"]["amplitude"] == 0.01
    sphere = scene_from_dict({"surface": {"kind": "sphere"}, "time": {"tau": 0.01}})
    assert not {"l", "amplitude"} & set(sphere.as_dict()["surface"])
    with pytest.raises(InputError, match=r"\[surface\] l = 2.5 has the wrong type"):
        scene_from_dict(base, overrides=["surface.l=2.5"])
    with pytest.raises(InputError, match="surface.l=1.*allowed an integer 2 <= l <= 8"):
        scene_from_dict(base, overrides=["surface.l=1"])
