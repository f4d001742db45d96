"""Small dense factorizations with less call overhead than numpy's wrappers, and the same results bit for bit.

The grasps the service answers are a few dozen components wide: an SVD or a QR of them is a few microseconds of
LAPACK, and numpy's Python wrapper (type promotion, error-state contexts, the triangular R it always forms) costs
several times that. The analysis calls them up to a dozen times per request, so it calls LAPACK more directly:

    svd_full(a)           a = U diag(s) V^T, U (r, r), V^T (c, c) full       LAPACK gesdd through scipy
    q_factor(B, complete) the Q of B = Q R, (r, min(r, c)) or (r, r)       numpy's own geqrf/orgqr gufuncs

``q_factor`` runs exactly the LAPACK routines ``np.linalg.qr`` runs, on the same copy of the input, so its Q is
numpy's to the last bit (tests/solver/test_linalg.py checks it); it skips R, which the analysis never reads.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

try:  # numpy's LAPACK gufuncs: the fast path, when this numpy exposes them as np.linalg.qr uses them
    from numpy.linalg import _umath_linalg
    _QR_GUFUNCS = all(hasattr(_umath_linalg, name) for name in ("qr_r_raw", "qr_reduced", "qr_complete"))
except ImportError:  # pragma: no cover - depends on the numpy build
    _QR_GUFUNCS = False


def svd_full(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD (U, s, V^T) of ``a`` (r, c) through LAPACK gesdd; handles empty shapes (U = I, V^T = I)."""
    rows, cols = a.shape
    if rows == 0 or cols == 0:
        return np.eye(rows), np.zeros(0), np.eye(cols)
    u, s, vt, info = lapack.dgesdd(a, compute_uv=1, full_matrices=1)
    if info != 0:  # gesdd's rare non-convergence: fall back to the slower, more robust driver
        u, s, vt = np.linalg.svd(a, full_matrices=True)
    return u, s, vt


def q_factor(B: np.ndarray, complete: bool = False) -> np.ndarray:
    """Q of the QR factorization of ``B`` (r, c): (r, min(r, c)) orthonormal columns, or (r, r) when ``complete``.

    Equal to ``np.linalg.qr(B, mode="reduced" | "complete")[0]``. Householder QR has no failure mode on finite
    input (LAPACK's info flags only illegal arguments), so numpy's error-state context is not needed here.
    """
    if not _QR_GUFUNCS:  # pragma: no cover - depends on the numpy build
        return np.linalg.qr(B, mode="complete" if complete else "reduced")[0]
    a = np.array(B, dtype=float)  # geqrf overwrites its input with R and the reflectors
    tau = _umath_linalg.qr_r_raw(a, signature="d->d")
    rows, cols = a.shape
    expand = _umath_linalg.qr_complete if complete and rows > cols else _umath_linalg.qr_reduced
    return expand(a, tau, signature="dd->d")
