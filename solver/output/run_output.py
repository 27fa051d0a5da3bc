"""What a run leaves in its output folder.

    measures.csv      a row per output step (MEASURE_COLUMNS, then extras), flushed
    surface.pvd       ParaView series of the moving surface (solver/formats/vtk.py): a
                      frame surfaceNNNNNN.pvtu per output step listing one piece
                      surface_pR_NNNNNN.vtu per rank (triangles, V, v, p, H, nu, vertex_id),
                      the index rewritten atomically after every frame
    state.npz         the last good state, everything a restart needs (solver/formats/state.py),
                      gathered on rank 0 in the input vertex numbering, written atomically
    scene.toml        the scene as run: every default filled, numerics resolved
    provenance.json   version, git commit, dolfinx/PETSc versions, mesh statistics,
                      resolved numerics, active fields and terms, ranks, wall time,
                      status (running|done|failed|interrupted), the error, the
                      warnings of the surface checks (solver/stepping/checks.py)
    *.png             plots of the measures (matplotlib, if installed)

With --overwrite, the files of an earlier run that match OUTPUT_FILES are removed
first (frames of a longer earlier run would otherwise stay, listed by no index);
nothing else in the folder is touched.
"""

from __future__ import annotations

import csv
import datetime
import fnmatch
import json
import os
import pathlib
import platform
import subprocess
import sys
import tempfile

import numpy as np

from fluidsurf.solver.output.plots import plot_measures

#: What a run writes into its folder (glob patterns): what --overwrite removes.
OUTPUT_FILES = ("measures.csv", "provenance.json", "provenance.tmp", "scene.toml", "state.npz",
                "state.tmp.npz", "surface.pvd", "surface.pvd.tmp", "surface[0-9]*.pvtu",
                "surface_p[0-9]*_[0-9]*.vtu",
                "energies.png", "shape.png", "extents_momentum_drift.png")

MEASURE_COLUMNS = ("step", "t", "E_T", "E_N", "sigma_S", "div_error", "area", "volume",
                   "extent_x", "extent_y", "extent_z", "L_x", "L_y", "L_z",
                   "normal_drift_deg", "ksp_its", "wall_s", "min_quality")


def cpu_name() -> str:
    """The processor's model name (for benchmark figures and provenance)."""
    try:
        with open("/proc/cpuinfo") as info:
            for line in info:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def git_commit() -> str | None:
    here = pathlib.Path(__file__).resolve().parent
    try:
        result = subprocess.run(["git", "-C", str(here), "rev-parse", "HEAD"],
                                capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    if result.returncode != 0:
        return None
    dirty = subprocess.run(["git", "-C", str(here), "status", "--porcelain"],
                           capture_output=True, text=True, timeout=10).stdout.strip()
    return result.stdout.strip() + ("-dirty" if dirty else "")


def _toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {value!r} as TOML")


def scene_to_toml(data: dict) -> str:
    """The resolved scene as TOML (plain values, one level of sub-tables)."""
    lines = []
    for section, table in data.items():
        lines.append(f"[{section}]")
        nested = {}
        for key, value in table.items():
            if isinstance(value, dict):
                nested[key] = value
            elif value is not None:
                lines.append(f"{key} = {_toml_value(value)}")
        for key, sub in nested.items():
            lines.append(f"[{section}.{key}]")
            lines += [f"{k} = {_toml_value(v)}" for k, v in sub.items()]
        lines.append("")
    return "\n".join(lines)


def check_output_folder(directory: str, overwrite: bool, comm=None) -> None:
    """Before any work: refuse a folder that cannot be made or written to, and one with
    an earlier run's output unless told to overwrite it (nothing is lost).

    Rank 0 checks (by making the folder and a file in it, then removing what it made:
    permissions, read-only file systems and paths through a file all show), and every
    rank raises the same InputError.
    """
    from fluidsurf.solver.errors import InputError

    problem = None
    if comm is None or comm.rank == 0:
        problem = _output_folder_problem(pathlib.Path(directory), overwrite)
    if comm is not None and comm.size > 1:
        problem = comm.bcast(problem, root=0)
    if problem:
        raise InputError(f"--out {directory}: {problem}")


def _output_folder_problem(folder: pathlib.Path, overwrite: bool) -> str | None:
    if folder.exists() and not folder.is_dir():
        return "exists and is not a folder"
    if not overwrite and (folder / "measures.csv").exists():
        return "already holds a run (measures.csv); choose another folder or pass --overwrite"
    made = [parent for parent in (folder, *folder.parents) if not parent.exists()]
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".fluidsurf-write-test"):
            pass
    except OSError as error:
        return f"cannot be written to ({error.strerror or error})"
    finally:
        for parent in made:  # deepest first: leave no trace of the check
            try:
                parent.rmdir()
            except OSError:
                break
    return None


def remove_earlier_output(folder: pathlib.Path) -> list[str]:
    """Remove the files an earlier run wrote into folder (OUTPUT_FILES); their names."""
    removed = []
    if folder.is_dir():
        for path in sorted(folder.iterdir()):
            if path.is_file() and any(fnmatch.fnmatchcase(path.name, pattern)
                                      for pattern in OUTPUT_FILES):
                path.unlink()
                removed.append(path.name)
    return removed


class RunOutput:
    """The output folder of one run; every method is collective, rank 0 writes files."""

    def __init__(self, directory: str, simulation, command: list[str] | None = None,
                 checker=None, overwrite: bool = False):
        self.simulation = simulation
        self.checker = checker  # its warnings go into provenance.json
        self.comm = simulation.comm
        self.directory = pathlib.Path(directory)
        self.rank0 = self.comm.rank == 0
        if self.rank0:
            self.directory.mkdir(parents=True, exist_ok=True)
            if overwrite:
                remove_earlier_output(self.directory)
        self.comm.Barrier()
        self.started = datetime.datetime.now(datetime.timezone.utc)
        self.command = command or []
        self.rows: list[dict] = []
        self._csv = None
        self._pvd = None
        if self.rank0:
            self._csv_file = open(self.directory / "measures.csv", "w", newline="")
        self.write_scene()
        self.write_provenance("running", wall_s=0.0)

    # -- files ---------------------------------------------------------------------

    def write_scene(self):
        """scene.toml; a file surface's h is the mean edge length of its triangles (the
        h a scene gives it does not apply: rank 0 warns, once, if it differs)."""
        if self.rank0:
            data = self.simulation.scene.as_dict()
            surface = self.simulation.surface
            if surface.spec.kind == "file" and surface.mean_edge_length is not None:
                from fluidsurf.solver.mesh.surfaces import warn_ignored_h

                warn_ignored_h(surface.spec, surface.mean_edge_length)
                data["surface"] = {"kind": "file", "h": surface.mean_edge_length,
                                   **data["surface"]}
            (self.directory / "scene.toml").write_text(scene_to_toml(data))

    def write_provenance(self, status: str, wall_s: float, error: str | None = None):
        simulation = self.simulation
        report = simulation.geometry.report()
        if not self.rank0:
            return
        import dolfinx
        from petsc4py import PETSc

        import fluidsurf

        provenance = {
            "fluidsurf_version": fluidsurf.__version__,
            "git_commit": git_commit(),
            "dolfinx_version": dolfinx.__version__,
            "petsc_version": ".".join(map(str, PETSc.Sys.getVersion())),
            "python": platform.python_version(),
            "machine": platform.node(), "cpu": cpu_name(), "cpu_count": os.cpu_count(),
            "ranks": self.comm.size,
            "command": self.command,
            "started_utc": self.started.isoformat(),
            "status": status, "error": error,
            "check_warnings": list(self.checker.warnings) if self.checker else [],
            "wall_s": wall_s,
            "steps": simulation.step_index, "t": simulation.t,
            "mesh": {"vertices": report.vertices, "cells": report.cells, "h_max": report.h_max,
                     "h_mean": report.h_mean, "area": report.area, "volume": report.volume,
                     "min_quality": report.min_quality,
                     "euler_characteristic": report.euler_characteristic,
                     "normal_source": simulation.surface.normal_source},
            "numerics": simulation.numerics.as_dict(),
            "active_fields": simulation.fields,
            "active_terms": simulation.active_terms(),
            "unknowns": int(simulation.A.getSize()[0]),
            "solver": {"method": simulation.scene.solver.method,
                       "factorizations": simulation.solver.total.factorizations,
                       "iterations": simulation.solver.total.iterations},
            "time_split_s": {"geometry": simulation.times.geometry,
                             "assembly": simulation.times.assembly,
                             "solve": simulation.times.solve,
                             "output": simulation.times.output},
        }
        target = self.directory / "provenance.json"
        target.with_suffix(".tmp").write_text(json.dumps(provenance, indent=2))
        os.replace(target.with_suffix(".tmp"), target)

    def write_measures(self, row: dict):
        self.rows.append(row)
        if not self.rank0:
            return
        if self._csv is None:
            extras = [key for key in row if key not in MEASURE_COLUMNS]
            self._csv = csv.DictWriter(self._csv_file, fieldnames=list(MEASURE_COLUMNS) + extras)
            self._csv.writeheader()
        self._csv.writerow({key: row.get(key) for key in self._csv.fieldnames})
        self._csv_file.flush()

    def write_surface(self):
        """A frame of the surface.pvd series at the current t (collective; the index is
        rewritten after the frame, so it always lists every frame written)."""
        from fluidsurf.solver.formats.vtk import SurfaceSeries

        simulation = self.simulation
        if self._pvd is None:
            self._pvd = SurfaceSeries(self.directory, simulation.surface, "surface")
        n = simulation.geometry.n_local

        def vector(function):
            return function.x.array[: 3 * n].reshape(-1, 3)

        self._pvd.write(simulation.t, {
            "V": simulation.V.x.array[:n], "v": vector(simulation.v),
            "p": simulation.p.x.array[:n], "H": simulation.mean_curvature.x.array[:n],
            "nu": vector(simulation.normal)})

    def write_state(self):
        """The last good state, atomically (a crash mid-write keeps the previous one)."""
        from fluidsurf.solver.formats.state import STATE_FORMAT, scene_fingerprint
        from fluidsurf.solver.mesh.surface_report import gather_vertex_data

        simulation = self.simulation
        vertex, scalars = simulation.state_arrays()
        # The held factorisation's matrix, per rank (a restart on as many ranks uses it).
        values = self.comm.gather(scalars.pop("solver_values"), root=0)
        held = {}
        if self.rank0 and all(part is not None for part in values):
            held = {"solver_values": np.concatenate(values),
                    "solver_value_counts": np.array([len(part) for part in values])}
        gathered = gather_vertex_data(simulation.surface, vertex)
        if gathered is None:
            return
        x, cells, fields = gathered
        target = self.directory / "state.npz"
        temporary = self.directory / "state.tmp.npz"
        scene = json.dumps(scene_fingerprint(simulation.scene))
        np.savez(temporary, format=STATE_FORMAT, scene=np.array(scene), ranks=self.comm.size,
                 x=x, cells=cells.astype(np.int64), **scalars, **fields, **held)
        os.replace(temporary, target)

    def close(self, status: str, wall_s: float, error: str | None = None,
              announce: str | None = None):
        """Finish the folder: provenance.json, measures.csv, then the plots (the .pvd
        index is complete after every frame). announce: a line rank 0 prints to stderr
        before the plots (the slowest part: mpirun kills its ranks 1 s after passing on
        a SIGTERM)."""
        self.write_provenance(status, wall_s, error)
        if self.rank0:
            self._csv_file.close()
            if announce:
                print(announce, file=sys.stderr, flush=True)
            if self.simulation.scene.output.plots and self.rows:
                plot_measures(self.rows, self.directory, scene=self.simulation.scene)
