"""Dense -> compressed-sparse-column conversion without scipy.sparse's per-matrix checks.

Building a scipy.sparse matrix costs ~100 us of validation; for the small problems of a fingertip grasp
that is more than the whole Clarabel solve. :class:`CscArrays` carries exactly the attributes Clarabel's
Python binding reads (shape, indptr, indices, data and the canonical-format flags); ``to_scipy`` gives a
real scipy matrix for every other consumer, and the Clarabel backend falls back to it if the binding ever
refuses the light object.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np


@dataclass
class CscArrays:
    shape: tuple[int, int]
    indptr: np.ndarray
    indices: np.ndarray
    data: np.ndarray
    has_canonical_format: bool = True
    has_sorted_indices: bool = True

    def matvecs(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A x, A^T z) straight from the CSC arrays (no scipy matrix is built: that costs more than the products)."""
        columns = np.repeat(np.arange(self.shape[1]), np.diff(self.indptr))
        Ax = np.bincount(self.indices, weights=self.data * x[columns], minlength=self.shape[0])
        ATz = np.bincount(columns, weights=self.data * z[self.indices], minlength=self.shape[1])
        return Ax, ATz

    def to_scipy(self):
        """The same matrix as scipy.sparse.csc_matrix (tests, QP backends)."""
        from scipy import sparse

        return sparse.csc_matrix((self.data, self.indices, self.indptr), shape=self.shape)


@lru_cache(maxsize=64)
def _upper_mask(cols: int, rows: int) -> np.ndarray:
    """mask[c, r] = r <= c: the upper triangle in the (cols, rows) column-major walk (read-only, shared)."""
    mask = np.tri(cols, rows, dtype=bool)
    mask.setflags(write=False)
    return mask


def dense_to_csc(M: np.ndarray, *, upper_triangle: bool = False) -> CscArrays:
    """CSC arrays of the non-zeros of dense ``M`` (optionally only its upper triangle, as Clarabel wants P).

    One flat walk of M column by column: position p = column * rows + row, so the row index is p % rows and
    column c's entries start where the walk passes c * rows.
    """
    rows, cols = M.shape
    mask = M.T != 0.0  # (cols, rows): column-major walk
    if upper_triangle:
        mask &= _upper_mask(cols, rows)
    flat = np.flatnonzero(mask)
    if not rows:
        return CscArrays(shape=(rows, cols), indptr=np.zeros(cols + 1, dtype=np.int64), indices=flat,
                         data=np.zeros(0))
    indptr = np.searchsorted(flat, np.arange(0, (cols + 1) * rows, rows)).astype(np.int64, copy=False)
    return CscArrays(shape=(rows, cols), indptr=indptr, indices=flat % rows,
                     data=M.T.ravel()[flat].astype(float, copy=False))


@lru_cache(maxsize=256)
def _dense_pattern(rows: int, cols: int, upper_triangle: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr, indices, flat positions into M.T.ravel()) of a fully dense (or upper-triangular) pattern."""
    if upper_triangle:
        counts = np.minimum(np.arange(1, cols + 1), rows)
        indices = np.concatenate([np.arange(c) for c in counts]) if cols else np.zeros(0, dtype=np.int64)
        positions = np.concatenate([j * rows + np.arange(c) for j, c in enumerate(counts)]) if cols else np.zeros(0, dtype=np.int64)
    else:
        counts = np.full(cols, rows)
        indices = np.tile(np.arange(rows), cols)
        positions = np.arange(rows * cols)
    indptr = np.zeros(cols + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    for a in (indptr, indices, positions):
        a.setflags(write=False)
    return indptr, indices.astype(np.int64), positions.astype(np.int64)


def dense_pattern_csc(M: np.ndarray, *, upper_triangle: bool = False) -> CscArrays:
    """CSC of ``M`` keeping every entry (zeros included): the pattern depends on the shape alone, which lets a
    solver built for one grasp be updated in place for the next grasp of the same structure."""
    rows, cols = M.shape
    indptr, indices, positions = _dense_pattern(rows, cols, upper_triangle)
    return CscArrays(shape=(rows, cols), indptr=indptr, indices=indices, data=M.T.ravel()[positions])
