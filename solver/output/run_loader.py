"""Read a run's output folder back: `load_run(DIR)` (also `fluidsurf.load_run`).

    run = load_run("runs/perturbed_sphere")
    run.measures["E_N"]        # numpy array, one value per row of measures.csv
    run.scene["model"]["Re"]   # scene.toml as run (every default filled in), a dict
    run.scene_object()         # the same as a validated Scene (solver/scene/scene.py)
    run.provenance["status"]   # provenance.json: done | failed | interrupted | running
    run.frame_times            # the times of the ParaView frames (surface.pvd)
    run.frame(-1).point_data   # the last frame: x, cells and the fields V, v, p, H, nu
    run.frame(0.5)             # the frame nearest t = 0.5

Reading needs neither MPI nor dolfinx: measures.csv with the csv module, scene.toml with
tomllib, provenance.json with json, the frames with solver/formats/vtk.py's readers.
A folder is a run if it holds measures.csv, scene.toml and provenance.json (every run
writes the three before its first step); anything else is refused with an InputError
naming the folder and the missing file.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import pathlib
import tomllib

import numpy as np

from fluidsurf.solver.errors import InputError

#: The files that make a folder a run.
RUN_FILES = ("measures.csv", "scene.toml", "provenance.json")
#: measures.csv columns that hold whole numbers (read as int arrays where complete).
INTEGER_COLUMNS = ("step", "ksp_its", "factorizations")


@dataclasses.dataclass
class Frame:
    """One ParaView frame of a run: the surface and its vertex fields at one time.

    x: (n, 3) vertex positions; cells: (m, 3) vertex indices of the triangles;
    point_data: {name: array with n rows} (V, v, p, H, nu as the run wrote them);
    time: the frame's t; index: its position in the series; path: its file.
    """

    x: np.ndarray
    cells: np.ndarray
    point_data: dict
    time: float
    index: int
    path: pathlib.Path


def read_measures(path) -> dict[str, np.ndarray]:
    """measures.csv -> {column: array}: floats (an empty cell is nan), the whole-number
    columns (INTEGER_COLUMNS) as int64 where every value is one."""
    path = pathlib.Path(path)
    with open(path, newline="") as file:
        reader = csv.reader(file)
        header = next(reader, None)
        if header is None:
            return {}
        rows = [row for row in reader if row]
    columns = {}
    for index, name in enumerate(header):
        values = []
        for number, row in enumerate(rows, start=2):
            text = row[index] if index < len(row) else ""
            try:
                values.append(float(text) if text not in ("", "None") else math.nan)
            except ValueError:
                raise InputError(f"{path}: line {number}, column {name}: {text!r} is not a "
                                 "number") from None
        array = np.array(values, dtype=float)
        if name in INTEGER_COLUMNS and np.all(np.isfinite(array)) \
                and np.all(array == np.round(array)):
            array = array.astype(np.int64)
        columns[name] = array
    return columns


class Run:
    """A run's output folder, read back (`load_run`).

    Attributes:
        directory: the folder.
        name: the folder's name (how `fluidsurf plot` labels the run).
        measures: {column: numpy array} from measures.csv (step, t, E_T, E_N, sigma_S,
            div_error, ..., div_error_vertex, ...; docs/runs.md, "Measures").
        scene: scene.toml as a dict (the scene as run, every default filled in, the
            numerics resolved).
        provenance: provenance.json as a dict (versions, mesh, status, error, timings).
        frame_times: the times of the surface frames listed in surface.pvd (read when
            first asked for; empty if the run wrote none).
    """

    def __init__(self, directory):
        self.directory = pathlib.Path(directory)
        folder = self.directory
        if not folder.exists():
            raise InputError(f"{folder}: no such run folder")
        if not folder.is_dir():
            raise InputError(f"{folder}: not a folder (a run is a folder with "
                             f"{', '.join(RUN_FILES)})")
        missing = [name for name in RUN_FILES if not (folder / name).is_file()]
        if missing:
            raise InputError(f"{folder}: not a run folder: no {' and no '.join(missing)} "
                             f"(a run folder holds {', '.join(RUN_FILES)})")
        self.name = folder.resolve().name
        self.measures = read_measures(folder / "measures.csv")
        try:
            self.scene = tomllib.loads((folder / "scene.toml").read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
            raise InputError(f"{folder / 'scene.toml'}: not valid TOML ({error})") from None
        try:
            self.provenance = json.loads((folder / "provenance.json").read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as error:
            raise InputError(f"{folder / 'provenance.json'}: not valid JSON ({error})") from None

    def __repr__(self) -> str:
        rows = len(self.measures.get("t", ()))
        return (f"Run({str(self.directory)!r}: {self.scene_name}, status "
                f"{self.provenance.get('status')}, {rows} measure rows)")

    @property
    def status(self) -> str | None:
        """done | failed | interrupted | running (provenance.json)."""
        return self.provenance.get("status")

    @property
    def scene_name(self) -> str:
        """The scene file's name if the run's command names one (`fluidsurf run
        SCENE.toml`), else the folder's name."""
        for argument in self.provenance.get("command") or []:
            if str(argument).endswith(".toml"):
                return pathlib.Path(argument).name
        return self.name

    def scene_object(self):
        """The run's scene as a validated Scene (solver/scene/scene.py's scene_from_dict), e.g.
        to run it again: `fluidsurf.run_scene(run.scene_object(), "runs/again")`."""
        from fluidsurf.solver.scene.scene import scene_from_dict

        return scene_from_dict(self.scene, str(self.directory / "scene.toml"))

    # -- frames ---------------------------------------------------------------------

    @functools.cached_property
    def _series(self) -> list[tuple[float, pathlib.Path]]:
        index = self.directory / "surface.pvd"
        if not index.is_file():
            return []
        from fluidsurf.solver.formats.vtk import read_series

        series = []
        for time, path in read_series(str(index)):
            path = pathlib.Path(path)
            if not path.is_absolute() and not path.exists():
                path = self.directory / path  # relative to the .pvd's folder
            series.append((float(time), path))
        return series

    @property
    def frame_times(self) -> np.ndarray:
        return np.array([time for time, _ in self._series], dtype=float)

    def frame(self, which) -> Frame:
        """One frame: an int is its position in the series (negative from the end), a
        float the time (the frame nearest it)."""
        series = self._series
        if not series:
            raise InputError(f"{self.directory}: no surface frames (no surface.pvd, or it "
                             "lists none)")
        if isinstance(which, (bool, np.bool_)):
            raise TypeError("frame(): an int (position) or a float (time), not a bool")
        if isinstance(which, (int, np.integer)):
            index = int(which)
            if not -len(series) <= index < len(series):
                raise IndexError(f"frame {index}: the run has {len(series)} frames")
            index %= len(series)
        elif isinstance(which, (float, np.floating)):
            if not math.isfinite(which):
                raise ValueError(f"frame({which!r}): not a finite time")
            index = int(np.argmin(np.abs(self.frame_times - float(which))))
        else:
            raise TypeError(f"frame({which!r}): an int (position) or a float (time)")
        from fluidsurf.solver.formats.vtk import read_frame

        time, path = series[index]
        data = read_frame(str(path))
        frame_time = data.get("time")
        return Frame(x=np.asarray(data["x"]), cells=np.asarray(data["cells"]),
                     point_data=dict(data.get("point_data", {})),
                     time=float(time if frame_time is None else frame_time), index=index,
                     path=path)


def load_run(directory) -> Run:
    """Read the output folder of a run (`fluidsurf run`, `run_scene`): its measures,
    scene, provenance and surface frames (see `Run`). Raises InputError naming the
    folder and the missing file if it is not a run."""
    return Run(directory)
