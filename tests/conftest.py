"""Shared helpers of the test suite: surfaces built once, commands run with a timeout."""

from __future__ import annotations

import functools
import os
import pathlib
import shutil
import subprocess
import sys

import numpy as np
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
FLUIDSURF = str(pathlib.Path(sys.executable).parent / "fluidsurf")


def observed_orders(sizes, errors) -> np.ndarray:
    """log(e_i / e_{i+1}) / log(h_i / h_{i+1}) for consecutive refinements."""
    sizes, errors = np.asarray(sizes, dtype=float), np.asarray(errors, dtype=float)
    return np.log(errors[:-1] / errors[1:]) / np.log(sizes[:-1] / sizes[1:])


@functools.lru_cache(maxsize=None)
def cached_surface(**spec_fields):
    """A serial Surface for these SurfaceSpec fields, built once per test session."""
    from mpi4py import MPI

    from fluidsurf.solver.mesh.surfaces import create_surface
    from fluidsurf.solver.scene.surface_spec import SurfaceSpec

    return create_surface(SurfaceSpec(**spec_fields), MPI.COMM_SELF)


def mpirun_command(n: int) -> list[str]:
    mpirun = shutil.which("mpirun")
    if mpirun is None:
        pytest.fail("mpirun is not installed (Debian package openmpi-bin)")
    return [mpirun, "--allow-run-as-root", "--oversubscribe", "-n", str(n)]


def run_command(args, timeout=300, **kwargs) -> subprocess.CompletedProcess:
    """Run a command, failing the test (not hanging) if it takes longer than timeout."""
    env = dict(os.environ)
    env.setdefault("OMPI_MCA_rmaps_base_oversubscribe", "1")
    try:
        return subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env,
                              **kwargs)
    except subprocess.TimeoutExpired:
        pytest.fail(f"command hung for more than {timeout} s: {' '.join(map(str, args))}")


def write_fused_spheres(path, h: float) -> None:
    """demos/make_fused_spheres.py's peanut mesh at edge length h, written to path."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_fused_spheres",
                                                  ROOT / "demos" / "make_fused_spheres.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.write_fused_spheres(str(path), h=h)
