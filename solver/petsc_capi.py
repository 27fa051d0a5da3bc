"""The few PETSc C functions fluidsurf needs that petsc4py 3.18 does not wrap, called
through cffi from the libpetsc petsc4py runs on.

- MatSetPreallocationCOO / MatSetValuesCOO: the parallel fast assembly
  (solver/cell_assembly.py) hands PETSc one value array per step.
- PCGetFailedReason: a factorisation inside a python PC (solver/block_lu.py) reports a
  zero pivot only there.
"""

from __future__ import annotations

import functools
import glob

import cffi
import numpy as np
import petsc4py
from petsc4py import PETSc

ffi = cffi.FFI()
ffi.cdef("""
    int MatSetPreallocationCOO(void *A, ptrdiff_t n, int *rows, int *columns);
    int MatSetValuesCOO(void *A, const double *values, int mode);
    int PCGetFailedReason(void *pc, int *reason);
""")


@functools.lru_cache(maxsize=None)
def _libpetsc():
    """The PETSc library petsc4py runs on (already loaded: dlopen returns it)."""
    if PETSc.IntType != np.int32 or PETSc.ScalarType != np.float64:
        raise RuntimeError("fluidsurf's PETSc C calls are declared for PETSc with 32-bit "
                           "indices and real double scalars")
    paths = sorted(glob.glob(f"{petsc4py.get_config()['PETSC_DIR']}/lib/libpetsc*.so*"))
    if not paths:
        raise RuntimeError("libpetsc not found under PETSC_DIR "
                           f"{petsc4py.get_config()['PETSC_DIR']}")
    return ffi.dlopen(paths[0])


def _check(code: int, call: str) -> None:
    if code != 0:
        raise RuntimeError(f"{call} failed with PETSc error code {code}")


def coo_matrix(comm, sizes, rows: np.ndarray, columns: np.ndarray) -> PETSc.Mat:
    """An AIJ matrix whose nonzeros are the (global) entries rows[k], columns[k], set
    up for set_coo_values (repeated entries are summed; rows of other ranks are sent)."""
    matrix = PETSc.Mat().create(comm)
    matrix.setSizes(sizes)
    matrix.setType(PETSc.Mat.Type.AIJ)
    rows = np.array(rows, dtype=np.int32)  # copies: PETSc may reorder them
    columns = np.array(columns, dtype=np.int32)
    _check(_libpetsc().MatSetPreallocationCOO(
        ffi.cast("void *", matrix.handle), len(rows), ffi.from_buffer("int[]", rows),
        ffi.from_buffer("int[]", columns)), "MatSetPreallocationCOO")
    return matrix


def set_coo_values(matrix: PETSc.Mat, values: np.ndarray) -> None:
    """The matrix's values from a COO value array (INSERT: the sums replace the old
    values; collective; the matrix is assembled afterwards and its state raised)."""
    _check(_libpetsc().MatSetValuesCOO(
        ffi.cast("void *", matrix.handle), ffi.from_buffer("double[]", values),
        PETSc.InsertMode.INSERT_VALUES), "MatSetValuesCOO")


def failed_reason(pc: PETSc.PC) -> int:
    """PCGetFailedReason: 0 when the PC's last set-up succeeded (PCFailedReason codes:
    1 structurally singular, 2 zero pivot, 3 out of memory, ...)."""
    reason = ffi.new("int *")
    _check(_libpetsc().PCGetFailedReason(ffi.cast("void *", pc.handle), reason),
           "PCGetFailedReason")
    return int(reason[0])
