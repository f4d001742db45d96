"""Dense -> compressed-sparse-column conversion without scipy.sparse's per-matrix checks.

Building a scipy.sparse matrix costs ~100 us of validation; for the small problems of a fingertip grasp
that is more than the whole Clarabel solve. :class:`CscArrays` carries exactly the attributes Clarabel's
Python binding reads (shape, indptr, indices, data and the canonical-format flags); ``to_scipy`` gives a
real scipy matrix for every other consumer, and the Clarabel backend falls back to it if the binding ever
refuses the light object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse


@dataclass
class CscArrays:
    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    has_canonical_format: bool = True
    has_sorted_indices: bool = True

    @property
    def nnz(self) -> int:
        return int(self.indptr[-1])

    def to_scipy(self) -> sparse.csc_matrix:
        return sparse.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)

    def toarray(self) -> np.ndarray:
        return self.to_scipy().toarray()


def dense_to_csc(M: np.ndarray, *, upper_triangle: bool = False) -> CscArrays:
    """CSC arrays of the non-zeros of dense ``M`` (optionally only its upper triangle, as Clarabel wants P)."""
    rows, cols = M.shape
    mask = M.T != 0.0  # (cols, rows): column-major walk
    if upper_triangle:
        mask &= np.tri(cols, rows, dtype=bool)  # mask[c, r] kept for r <= c
    counts = mask.sum(axis=1)
    indptr = np.zeros(cols + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    _, row_index = np.nonzero(mask)
    return CscArrays(shape=(rows, cols), indptr=indptr, indices=row_index.astype(np.int64), data=M.T[mask].astype(float))
