"""The cells' partition over the ranks (solver/linear/metis.py, solver/mesh/surfaces.py): METIS's
k-way partition, balanced and the same in every run (dolfinx's default, PT-SCOTCH,
gave a different partition in every run, and with it different rounding and GMRES
iterations)."""

import json
import sys

import numpy as np
import pytest

from conftest import ROOT, mpirun_command, run_command
from fluidsurf.solver.linear.metis import partition


def periodic_grid(m: int):
    """The 4-neighbour graph of an m x m periodic grid, as CSR adjacency."""
    row, column = np.divmod(np.arange(m * m), m)
    neighbours = np.stack([(row + 1) % m * m + column, (row - 1) % m * m + column,
                           row * m + (column + 1) % m, row * m + (column - 1) % m], axis=1)
    return np.arange(0, 4 * m * m + 1, 4), neighbours.ravel()


@pytest.mark.parametrize("parts", [2, 3, 4])
def test_partition_is_balanced_compact_and_repeatable(parts):
    indptr, indices = periodic_grid(60)
    part = partition(indptr, indices, parts)
    counts = np.bincount(part, minlength=parts)
    assert len(counts) == parts and counts.min() > 0
    assert counts.max() <= 1.005 * counts.mean()
    cut = np.count_nonzero(np.repeat(part, 4) != part[indices]) // 2
    # A random assignment cuts (1 - 1/parts) of the 7,200 edges; a compact one about
    # parts strips of 2 x 60 edges.
    assert cut <= 3 * 60 * parts
    assert np.array_equal(part, partition(indptr, indices, parts))
    assert not partition(indptr, indices, 1).any()


@pytest.mark.slow
@pytest.mark.mpi
def test_two_ranks_get_the_same_balanced_partition_in_every_run():
    command = mpirun_command(2) + [sys.executable, str(ROOT / "tests" / "mpi_partition.py"),
                                   str(ROOT / "demos" / "perturbed_sphere.toml")]
    runs = []
    for _ in range(2):
        result = run_command(command, timeout=300)
        assert result.returncode == 0, result.stderr[-3000:]
        lines = [line for line in result.stdout.splitlines() if line.startswith("[")]
        runs.append(json.loads(lines[-1]))
    print(runs)
    assert runs[0] == runs[1]
    cells = [rank["cells"] for rank in runs[0]]
    assert min(cells) > 0 and max(cells) <= 1.01 * np.mean(cells)
