"""The few PETSc C functions fluidsurf needs that petsc4py 3.18 does not wrap, called
through cffi from the libpetsc petsc4py runs on.

- MatSetPreallocationCOO / MatSetValuesCOO: the parallel fast assembly
  (solver/assembly/cell_assembly.py) hands PETSc one value array per step.
- PCGetFailedReason: a factorisation inside a python PC (solver/linear/block_lu.py) reports a
  zero pivot only there.
- The value arrays of a matrix's local parts (MatSeqAIJGetArray, MatSeqBAIJGetArray,
  MatMPIAIJGetSeqAIJ, MatMPIBAIJGetSeqBAIJ, MatGetRowIJ for their lengths): the fast
  assembly fills v*'s block-CSR block from the assembled row block's arrays.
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
    int MatMPIAIJGetSeqAIJ(void *A, void **Ad, void **Ao, const int **colmap);
    int MatMPIBAIJGetSeqBAIJ(void *A, void **Ad, void **Ao, const int **colmap);
    int MatSeqAIJGetArray(void *A, double **values);
    int MatSeqAIJRestoreArray(void *A, double **values);
    int MatSeqBAIJGetArray(void *A, double **values);
    int MatSeqBAIJRestoreArray(void *A, double **values);
    int MatGetRowIJ(void *A, int shift, int symmetric, int compressed, int *n,
                    const int **ia, const int **ja, int *done);
    int MatRestoreRowIJ(void *A, int shift, int symmetric, int compressed, int *n,
                        const int **ia, const int **ja, int *done);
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


def local_value_arrays(matrix: PETSc.Mat) -> list[np.ndarray]:
    """Views of the value arrays of an assembled AIJ or BAIJ matrix's local parts, in
    PETSc's own storage order (BAIJ: each block column-major): one array for a one-rank
    matrix, the diagonal and the off-diagonal part's on several ranks. Writing into
    them changes the matrix (the caller then raises its state); they stay valid while
    its nonzero pattern does, and do not keep the matrix alive."""
    lib = _libpetsc()
    kind = matrix.getType()
    handle = ffi.cast("void *", matrix.handle)
    blocked = kind in ("seqbaij", "mpibaij")
    if kind in ("mpiaij", "mpibaij"):
        diagonal, off_diagonal = ffi.new("void **"), ffi.new("void **")
        get_parts = lib.MatMPIAIJGetSeqAIJ if kind == "mpiaij" else lib.MatMPIBAIJGetSeqBAIJ
        _check(get_parts(handle, diagonal, off_diagonal, ffi.new("const int **")),
               f"Mat{kind.upper()}GetSeq{kind[3:].upper()}")
        parts = [diagonal[0], off_diagonal[0]]
    elif kind in ("seqaij", "seqbaij"):
        parts = [handle]
    else:
        raise TypeError(f"local_value_arrays takes AIJ or BAIJ matrices, not {kind}")
    entries_per_block = matrix.getBlockSize() ** 2 if blocked else 1
    return [_part_values(lib, part, blocked, entries_per_block) for part in parts]


def _part_values(lib, part, blocked: bool, entries_per_block: int) -> np.ndarray:
    """The value array of one sequential AIJ / BAIJ part (its length from its row
    pointers: blocks times entries per block)."""
    rows, ia, ja, done = (ffi.new("int *"), ffi.new("const int **"), ffi.new("const int **"),
                          ffi.new("int *"))
    _check(lib.MatGetRowIJ(part, 0, 0, int(blocked), rows, ia, ja, done), "MatGetRowIJ")
    if not done[0]:
        raise RuntimeError("MatGetRowIJ gave no row pointers")
    length = ia[0][rows[0]] * entries_per_block
    _check(lib.MatRestoreRowIJ(part, 0, 0, int(blocked), rows, ia, ja, done), "MatRestoreRowIJ")
    if length == 0:
        return np.zeros(0)
    get, restore = ((lib.MatSeqBAIJGetArray, lib.MatSeqBAIJRestoreArray) if blocked
                    else (lib.MatSeqAIJGetArray, lib.MatSeqAIJRestoreArray))
    pointer = ffi.new("double **")
    _check(get(part, pointer), "MatSeq(B)AIJGetArray")
    view = np.frombuffer(ffi.buffer(pointer[0], 8 * length), dtype=np.float64)
    _check(restore(part, pointer), "MatSeq(B)AIJRestoreArray")
    return view
