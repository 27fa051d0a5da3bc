"""The Python route: `import fluidsurf` is cheap, its public names are documented, and
`fluidsurf.load_run` reads a run folder back (measures, scene, provenance, frames)."""

import csv
import inspect
import json
import shutil
import subprocess
import sys
import tomllib

import numpy as np
import pytest

import fluidsurf
from conftest import FLUIDSURF, ROOT, run_command

SMALL = ["--set", "surface.h=0.25", "--set", "time.tau=0.01", "--set", "time.t_end=0.06",
         "--set", "output.every=2"]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    """A small run of demos/perturbed_sphere.toml through the command line."""
    out = tmp_path_factory.mktemp("api") / "perturbed"
    result = run_command([FLUIDSURF, "run", str(ROOT / "demos" / "perturbed_sphere.toml"),
                          "--out", str(out), "--quiet", *SMALL], timeout=300)
    assert result.returncode == 0, result.stderr
    return out


def test_import_is_cheap():
    """`import fluidsurf` loads neither MPI, dolfinx, PETSc nor matplotlib; the public
    names are imported when first used."""
    code = ("import sys, fluidsurf; heavy = [m for m in ('mpi4py', 'dolfinx', 'petsc4py', "
            "'matplotlib', 'ufl', 'fluidsurf.solver.scene.scene') if m in sys.modules]; "
            "print(heavy); fluidsurf.load_run; print('mpi4py' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["[]", "False"], result.stdout


def test_public_names_resolve_and_are_documented():
    from fluidsurf.solver.output import run_loader
    from fluidsurf.solver.scene import scene
    from fluidsurf.solver.stepping import run, simulation

    expected = {"load_scene": scene.load_scene, "scene_from_dict": scene.scene_from_dict,
                "run_scene": run.run_scene, "Simulation": simulation.Simulation,
                "load_run": run_loader.load_run, "Run": run_loader.Run}
    for name, value in expected.items():
        assert name in fluidsurf.__all__ and getattr(fluidsurf, name) is value
    for name in fluidsurf.__all__:
        if name == "__version__":
            continue
        value = getattr(fluidsurf, name)
        assert inspect.getdoc(value), f"fluidsurf.{name} has no docstring"
        assert name in dir(fluidsurf)
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        fluidsurf.nothing


def test_version_matches_the_package_metadata():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert fluidsurf.__version__ == pyproject["project"]["version"]


@pytest.mark.slow
def test_load_run_reads_measures_scene_and_provenance(run_folder):
    run = fluidsurf.load_run(run_folder)
    with open(run_folder / "measures.csv") as file:
        rows = list(csv.DictReader(file))
    assert list(run.measures) == list(rows[0])
    assert run.measures["step"].dtype == np.int64
    assert list(run.measures["step"]) == [int(row["step"]) for row in rows] == [0, 2, 4, 6]
    np.testing.assert_array_equal(run.measures["E_N"], [float(row["E_N"]) for row in rows])
    assert run.scene == tomllib.loads((run_folder / "scene.toml").read_text())
    assert run.scene["surface"]["h"] == 0.25 and run.scene["numerics"]["preset"] == "converged"
    assert run.provenance == json.loads((run_folder / "provenance.json").read_text())
    assert run.status == "done"
    assert run.scene_name == "perturbed_sphere.toml" and run.name == "perturbed"
    assert "perturbed_sphere.toml" in repr(run)


@pytest.mark.slow
def test_scene_object_is_the_scene_that_ran(run_folder):
    from fluidsurf.solver.output.run_output import scene_to_toml

    scene = fluidsurf.load_run(run_folder).scene_object()
    assert isinstance(scene, fluidsurf.Scene)
    assert scene.surface.h == 0.25 and scene.time.t_end == 0.06
    assert tomllib.loads(scene_to_toml(scene.as_dict())) == fluidsurf.load_run(run_folder).scene


@pytest.mark.slow
def test_frames(run_folder):
    run = fluidsurf.load_run(run_folder)
    np.testing.assert_allclose(run.frame_times, run.measures["t"], atol=1e-12)
    last = run.frame(-1)
    assert last.index == len(run.frame_times) - 1 and last.time == pytest.approx(0.06)
    assert last.x.shape[1] == 3 and last.cells.shape[1] == 3
    assert {"V", "v", "p", "H", "nu"} <= set(last.point_data)
    assert last.point_data["v"].shape == (len(last.x), 3)
    # The last frame is the state the run ended in (input vertex order in both).
    with np.load(run_folder / "state.npz") as state:
        np.testing.assert_allclose(last.x, state["x"], atol=1e-12)
    assert run.frame(0.021).index == 1  # the frame nearest t = 0.021 (t = 0.02)
    assert run.frame(0).time == 0.0 and run.frame(np.int64(1)).index == 1
    with pytest.raises(IndexError, match="the run has 4 frames"):
        run.frame(4)
    with pytest.raises(TypeError):
        run.frame("last")
    with pytest.raises(TypeError):
        run.frame(True)


@pytest.mark.slow
@pytest.mark.parametrize("present, missing", [
    ((), "no measures.csv and no scene.toml and no provenance.json"),
    (("measures.csv",), "no scene.toml and no provenance.json"),
    (("measures.csv", "scene.toml"), "no provenance.json"),
])
def test_a_folder_that_is_not_a_run_is_refused(run_folder, tmp_path, present, missing):
    folder = tmp_path / "not_a_run"
    folder.mkdir()
    for name in present:
        shutil.copy(run_folder / name, folder / name)
    with pytest.raises(fluidsurf.InputError) as error:
        fluidsurf.load_run(folder)
    assert str(folder) in str(error.value) and missing in str(error.value)
    with pytest.raises(fluidsurf.InputError, match="no such run folder"):
        fluidsurf.load_run(tmp_path / "nowhere")
    with pytest.raises(fluidsurf.InputError, match="not a folder"):
        fluidsurf.load_run(run_folder / "measures.csv")


@pytest.mark.slow
def test_a_run_without_frames_says_so(run_folder, tmp_path):
    folder = tmp_path / "no_frames"
    folder.mkdir()
    for name in ("measures.csv", "scene.toml", "provenance.json"):
        shutil.copy(run_folder / name, folder / name)
    run = fluidsurf.load_run(folder)
    assert len(run.frame_times) == 0
    with pytest.raises(fluidsurf.InputError, match="no surface frames"):
        run.frame(0)
