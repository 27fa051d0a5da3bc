"""The two METIS calls fluidsurf makes, through cffi on Debian's libmetis (a dependency
of PETSc's SuiteSparse and of gmsh; petsc4py and dolfinx do not expose it):

- nested_dissection: the fill-reducing vertex order of the scalar block's LU
  (solver/linear/block_lu.py);
- partition: the cells' k-way partition over the ranks (solver/mesh/surfaces.py), which,
  unlike dolfinx's default (PT-SCOTCH, a different partition in every run even with its
  seed fixed), is the same in every run.

idx_t is 32-bit in Debian's METIS; a different width would garble the output, which the
checks on it catch.
"""

from __future__ import annotations

import functools

import cffi
import numpy as np

_ffi = cffi.FFI()
_ffi.cdef("""
    int METIS_SetDefaultOptions(int32_t *options);
    int METIS_NodeND(int32_t *nvtxs, int32_t *xadj, int32_t *adjncy, int32_t *vwgt,
                     int32_t *options, int32_t *perm, int32_t *iperm);
    int METIS_PartGraphKway(int32_t *nvtxs, int32_t *ncon, int32_t *xadj, int32_t *adjncy,
                            int32_t *vwgt, int32_t *vsize, int32_t *adjwgt, int32_t *nparts,
                            float *tpwgts, float *ubvec, int32_t *options, int32_t *objval,
                            int32_t *part);
""")
_METIS_OK = 1
_METIS_NOPTIONS = 40
_METIS_OPTION_UFACTOR = 16  # metis.h's moptions_et (not installed by Debian's libmetis5)


@functools.lru_cache(maxsize=None)
def _libmetis():
    return _ffi.dlopen("libmetis.so.5")


def _int32(array: np.ndarray):
    return _ffi.from_buffer("int32_t[]", array)


def _graph(indptr: np.ndarray, indices: np.ndarray):
    return (len(indptr) - 1, np.ascontiguousarray(indptr, np.int32),
            np.ascontiguousarray(indices, np.int32))


def _default_options() -> np.ndarray:
    options = np.zeros(_METIS_NOPTIONS, np.int32)
    _libmetis().METIS_SetDefaultOptions(_int32(options))
    return options


def nested_dissection(indptr: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """METIS's fill-reducing order of a graph given as CSR adjacency (symmetric, no self
    loops): order[k] is the vertex placed k-th."""
    n, xadj, adjncy = _graph(indptr, indices)
    order, position = np.zeros(n, np.int32), np.zeros(n, np.int32)
    code = _libmetis().METIS_NodeND(_int32(np.array([n], np.int32)), _int32(xadj),
                                    _int32(adjncy), _ffi.NULL, _int32(_default_options()),
                                    _int32(order), _int32(position))
    if code != _METIS_OK or not np.array_equal(np.sort(order), np.arange(n)):
        raise RuntimeError(f"METIS_NodeND failed (code {code}) on a graph of {n} vertices")
    return order


def partition(indptr: np.ndarray, indices: np.ndarray, parts: int,
              imbalance: float = 0.002) -> np.ndarray:
    """METIS's k-way partition of a graph given as CSR adjacency (symmetric, no self
    loops) into `parts` parts of equal size to within `imbalance` (METIS's default,
    0.03, left the two ranks of a 3,086-cell sphere 3.6 % apart): part[i] is vertex
    i's part, the same for the same graph in every run (METIS's random choices follow
    its fixed default seed)."""
    n, xadj, adjncy = _graph(indptr, indices)
    if parts == 1 or n == 0:
        return np.zeros(n, np.int32)
    options = _default_options()
    options[_METIS_OPTION_UFACTOR] = max(1, round(1000 * imbalance))
    part, cut = np.zeros(n, np.int32), np.zeros(1, np.int32)
    code = _libmetis().METIS_PartGraphKway(
        _int32(np.array([n], np.int32)), _int32(np.array([1], np.int32)), _int32(xadj),
        _int32(adjncy), _ffi.NULL, _ffi.NULL, _ffi.NULL, _int32(np.array([parts], np.int32)),
        _ffi.NULL, _ffi.NULL, _int32(options), _int32(cut), _int32(part))
    if code != _METIS_OK or part.min() < 0 or part.max() >= parts:
        raise RuntimeError(f"METIS_PartGraphKway failed (code {code}) on a graph of {n} "
                           f"vertices into {parts} parts")
    return part
