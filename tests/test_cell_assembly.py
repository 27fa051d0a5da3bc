"""The fast assembly (solver/assembly/cell_assembly.py) against dolfinx's block assembly.

Both use the same FFCx kernels; the fast path adds the cell matrices straight into the
vertex-interleaved matrix (in serial its CSR arrays, in parallel through PETSc's COO
assembly). For every demo scene the two matrices must have the same nonzero pattern
and agree to rounding, and a few serial steps must give the same velocities.
"""

import json
import sys

import ffcx
import numpy as np
import pytest
import ufl
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from conftest import ROOT, mpirun_command, run_command
from fluidsurf import assembly
from fluidsurf.solver.assembly.cell_assembly import (FastAssemblyUnsupported,
                                                     InterleavedCellAssembler, check_ffcx_version)
from fluidsurf.solver.scene.scene import load_scene
from fluidsurf.solver.stepping import simulation as simulation_module
from fluidsurf.solver.stepping.simulation import Simulation
from test_reduced_models import DEMO_SCENES, demo_overrides


def interleaved_csr(simulation):
    indptr, indices, values = simulation.interleaving.matrix.getValuesCSR()
    return indptr.copy(), indices.copy(), values.copy()


@pytest.mark.parametrize("name", sorted(DEMO_SCENES))
def test_fast_assembly_matches_the_block_assembly(name, tmp_path):
    scene = load_scene(str(ROOT / "demos" / name), overrides=demo_overrides(name, tmp_path))
    fast = Simulation(scene, MPI.COMM_SELF)
    blocks = Simulation(scene, MPI.COMM_SELF, cell_assembly=False)
    assert fast.cell_assembler is not None and blocks.cell_assembler is None
    for _ in range(3):
        fast.step()
        blocks.step()
    fast._assemble()
    blocks._assemble()
    (ia, ja, va), (ib, jb, vb) = interleaved_csr(fast), interleaved_csr(blocks)
    assert np.array_equal(ia, ib) and np.array_equal(ja, jb)
    assert np.abs(va - vb).max() <= 1e-13 * np.abs(vb).max()
    assert np.abs(va).max() > 0
    # The right-hand side, by the same cell loop against dolfinx's block vectors.
    ra, rb = fast.interleaving.rhs.array, blocks.interleaving.rhs.array
    assert np.abs(rb).max() > 0
    assert np.abs(ra - rb).max() <= 1e-13 * np.abs(rb).max()
    # fieldsplit's blocks (solver/linear/block_sweep.py), where the scene's solver is fieldsplit:
    # views of the matrix's arrays and a gather, against the blocks of dolfinx's matrix.
    split = fast.cell_assembler.split_rows
    if split is not None:
        v_columns = split.groups[0].duplicate()
        reference = blocks.interleaving.matrix
        for block, rows in zip(split.row_blocks, split.groups):
            (ia, ja, va) = block.getValuesCSR()
            (ib, jb, vb) = reference.createSubMatrix(rows, None).getValuesCSR()
            assert np.array_equal(ia, ib) and np.array_equal(ja, jb)
            assert np.abs(va - vb).max() <= 1e-13 * np.abs(vb).max()
        # v*'s block and the scalar rows' v* columns, in vertex blocks (with explicit
        # zeros where a vertex block is partly empty: the H* row has no v* column).
        for block, rows in ((split.v_block, split.groups[0]), (split.sv_block, split.groups[1])):
            expected = reference.createSubMatrix(rows, v_columns)
            difference = block.convert("aij", PETSc.Mat())
            difference.axpy(-1.0, expected, structure=PETSc.Mat.Structure.DIFFERENT_NONZERO_PATTERN)
            assert expected.norm(PETSc.NormType.INFINITY) > 0
            assert (difference.norm(PETSc.NormType.INFINITY)
                    <= 1e-13 * expected.norm(PETSc.NormType.INFINITY))
    for a, b in ((fast.V, blocks.V), (fast.v, blocks.v), (fast.p, blocks.p)):
        scale = max(np.abs(b.x.array).max(), 1e-300)
        assert np.abs(a.x.array - b.x.array).max() <= 1e-11 * scale


@pytest.mark.slow
@pytest.mark.mpi
def test_parallel_fast_assembly_matches_the_block_assembly():
    """Two ranks, one distributed mesh per scene: the full model, one without bending and
    a fixed surface (other field sets, so other blocks), and the Killing benchmark,
    whose initial rotation brings the flow's terms into the right-hand side."""
    scenes = [str(ROOT / "demos" / f"{name}.toml")
              for name in ("perturbed_sphere", "no_bending", "fixed_sphere_stokes", "killing")]
    result = run_command(mpirun_command(2) + [sys.executable, str(ROOT / "tests" /
                                                                  "mpi_cell_assembly.py"),
                                              *scenes], timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    comparisons = json.loads(lines[-1])
    assert len(comparisons) == 2 * len(scenes)
    # The fieldsplit scenes' blocks (killing's and the perturbed sphere's default) and
    # lagged-lu's whole matrix.
    assert {comparison["split"] for comparison in comparisons.values()} == {True, False}
    for scene, comparison in comparisons.items():
        print(scene, comparison)
        assert comparison["fast_path"], scene
        for (fast, blocks), difference, vertex_blocks in zip(
                comparison["nonzeros"], comparison["differences"], comparison["vertex_blocks"]):
            assert (fast >= blocks > 0) if vertex_blocks else (fast == blocks > 0), scene
            assert difference <= 1e-13, scene
        assert comparison["rhs_difference"] <= 1e-13, scene


def test_add_cell_matrices_refuses_a_position_outside_the_values():
    x = np.eye(3)
    cells = np.array([[0, 1, 2]], dtype=np.int32)
    values = np.zeros(9)
    positions = np.arange(9, dtype=np.int32).reshape(1, 9)
    positions[0, 4] = 9
    # The kernel address is never called: the checks come first.
    with pytest.raises(ValueError, match="block 0: positions"):
        assembly.add_cell_matrices([1], [[]], [np.zeros(0)], [positions], x, cells, cells, values)
    assert not values.any()
    with pytest.raises(ValueError, match="int32"):
        assembly.add_cell_matrices([1], [[]], [np.zeros(0)], [positions.astype(np.int64)], x,
                                   cells, cells, values)
    with pytest.raises(ValueError, match="same length"):
        assembly.add_cell_matrices([1, 1], [[]], [np.zeros(0)], [positions], x, cells, cells,
                                   values)
    # A coefficient shorter than the cell's dofs need (3 nodes of block size 3: 9 values).
    positions[0, 4] = 4
    with pytest.raises(ValueError, match="block 0: coefficient 0"):
        assembly.add_cell_matrices([1], [[(np.zeros(8), 3)]], [np.zeros(0)], [positions], x,
                                   cells, cells, values)
    assert not values.any()


def test_forms_the_fast_assembly_cannot_take_fall_back_to_the_block_assembly(monkeypatch, caplog):
    """A coefficient other than P1 (here DG0, as an edited form might bring) is refused
    by the fast assembly with FastAssemblyUnsupported, before anything is changed; a
    Simulation whose forms are refused warns and assembles them with dolfinx's block
    assembly, with the same solution."""
    scene = load_scene(str(ROOT / "demos" / "perturbed_sphere.toml"), overrides=["surface.h=0.2"])
    fast = Simulation(scene, MPI.COMM_SELF)
    cellwise = fem.Function(fem.FunctionSpace(fast.mesh, ("DG", 0)))
    cellwise.x.array[:] = 2.0
    V = fast.scalar_space
    forms = [list(row) for row in fast.a]
    forms[0][0] = fem.form(cellwise * ufl.TrialFunction(V) * ufl.TestFunction(V) * ufl.dx)
    with pytest.raises(FastAssemblyUnsupported, match="P1 coefficients"):
        InterleavedCellAssembler(forms, fast.field_spaces, fast.interleaving)

    def refuse(*args, **keywords):
        raise FastAssemblyUnsupported("refused for the test")

    monkeypatch.setattr(simulation_module, "InterleavedCellAssembler", refuse)
    with caplog.at_level("WARNING"):
        fallback = Simulation(scene, MPI.COMM_SELF)
    assert fallback.cell_assembler is None
    assert "refused for the test" in caplog.text and "block assembly" in caplog.text
    for _ in range(2):
        fast.step()
        fallback.step()
    scale = np.abs(fast.V.x.array).max()
    assert scale > 0 and np.abs(fallback.V.x.array - fast.V.x.array).max() <= 1e-11 * scale


def test_another_ffcx_release_falls_back_to_the_block_assembly(monkeypatch, caplog):
    """The C++ cell loop calls FFCx 0.5's kernels: with any other FFCx release installed
    the fast assembly refuses (FastAssemblyUnsupported, naming the version), and a
    Simulation warns and assembles with dolfinx's block assembly. (The version is changed
    only while the assembler is built: FFCx's JIT signs its modules with it.)"""
    check_ffcx_version(ffcx.__version__)
    check_ffcx_version("0.5.1.post0")
    for version in ("0.6.0", "0.4.2", "1.5.0", "main"):
        with pytest.raises(FastAssemblyUnsupported, match=f"FFCx {version}: .*0.5"):
            check_ffcx_version(version)

    def under_ffcx_0_6(*args, **keywords):
        with monkeypatch.context() as patch:
            patch.setattr(ffcx, "__version__", "0.6.0")
            return InterleavedCellAssembler(*args, **keywords)

    monkeypatch.setattr(simulation_module, "InterleavedCellAssembler", under_ffcx_0_6)
    scene = load_scene(str(ROOT / "demos" / "perturbed_sphere.toml"), overrides=["surface.h=0.2"])
    with caplog.at_level("WARNING"):
        fallback = Simulation(scene, MPI.COMM_SELF)
    assert ffcx.__version__.startswith("0.5.")
    assert fallback.cell_assembler is None
    assert "FFCx 0.6.0" in caplog.text and "block assembly" in caplog.text
