"""Small dense factorizations and reductions with less call overhead than numpy's wrappers, and the same results
bit for bit.

The grasps the service answers are a few dozen components wide: an SVD or a QR of them is a few microseconds of
LAPACK, and numpy's Python wrapper (type promotion, error-state contexts, the triangular R it always forms) costs
several times that. The analysis calls them up to a dozen times per request, so it calls LAPACK more directly:

    svd_full(a)           a = U diag(s) V^T, U (r, r), V^T (c, c) full       numpy's own gesdd gufunc
    svd_stack(a)          the same for each matrix of a stack (b, r, c), the same bits as one by one
    q_factor(B, complete) the Q of B = Q R, (r, min(r, c)) or (r, r)       numpy's own geqrf/orgqr gufuncs
    q_factor_stack(B)     the same for each matrix of a stack, the same bits as one by one
    solve_square(A, B)    A X = B, A (r, r) non-singular                     numpy's own gesv gufunc
    solve_squares(A, B)   the same for each matrix of a stack, NaN where singular
                          (solve_squares_unguarded: inside the caller's np.errstate)
    least_squares(A, B)   min ||A X - B|| of least ||X||, stacks too         numpy's own gelsd gufunc

Each runs exactly the LAPACK routine ``np.linalg.svd`` / ``qr`` / ``solve`` / ``lstsq`` runs, on the same input, so its result is
numpy's to the last bit (tests/solver/test_linalg.py checks it), without the wrapper's argument checks and
conversions; ``q_factor`` skips R, which the analysis never reads. Being numpy's, the analysis and the optimizer import
no scipy (half a second of a cold start).

    abs_max(v), amax(v), amin(v)   max |v_i|, max v_i, min v_i of a 1-D float array
    cross3(a, b)                   a x b for stacks of 3-vectors (..., 3), without np.cross's overhead

A numpy reduction costs about 2 us of setup on this class of machine whatever the size; a verified answer takes
some forty of them on vectors of a few dozen entries. Up to SMALL_REDUCTION entries these reduce a Python list
instead. Maxima and minima are exact, so the value is numpy's; NaN is numpy's too (any NaN entry gives NaN), and so
is the sign of a zero result (numpy keeps the last of equal entries, Python the first: zeros go to numpy).
"""

from __future__ import annotations

import numpy as np

try:  # numpy's LAPACK gufuncs: the fast path, when this numpy exposes them as np.linalg uses them
    from numpy.linalg import _umath_linalg
    _QR_GUFUNCS = all(hasattr(_umath_linalg, name) for name in ("qr_r_raw", "qr_reduced", "qr_complete"))
    _SVD_GUFUNC = hasattr(_umath_linalg, "svd_f")
    _SOLVE_GUFUNC = hasattr(_umath_linalg, "solve")
    _LSTSQ_GUFUNC = hasattr(_umath_linalg, "lstsq")
except ImportError:  # pragma: no cover - depends on the numpy build
    _QR_GUFUNCS = _SVD_GUFUNC = _SOLVE_GUFUNC = _LSTSQ_GUFUNC = False


#: 1-D arrays up to this many entries are reduced in Python (numpy beyond: its setup cost is then amortized).
SMALL_REDUCTION = 64


def abs_max(v: np.ndarray) -> float:
    """max_i |v_i| of a 1-D array (0.0 when empty): ``float(np.abs(v).max())``, NaN when an entry is NaN."""
    if v.ndim != 1 or v.size > SMALL_REDUCTION:
        return float(np.abs(v).max()) if v.size else 0.0
    values = v.tolist()
    if not values:
        return 0.0
    result = max(map(abs, values))
    return result if result and _no_nan(values) else float(np.abs(v).max())


def amax(v: np.ndarray) -> float:
    """max_i v_i of a non-empty 1-D array: ``float(v.max())``."""
    return _extreme(v, max, np.ndarray.max)


def amin(v: np.ndarray) -> float:
    """min_i v_i of a non-empty 1-D array: ``float(v.min())``."""
    return _extreme(v, min, np.ndarray.min)


def _extreme(v: np.ndarray, pick, reduce) -> float:
    """``pick`` (max or min) of a short vector's list, else (and for NaN or a zero result) numpy's ``reduce``."""
    if v.ndim != 1 or v.size > SMALL_REDUCTION or not v.size:
        return float(reduce(v))
    values = v.tolist()
    result = pick(values)
    return result if result and _no_nan(values) else float(reduce(v))


def _no_nan(values: list[float]) -> bool:
    """True when no entry is NaN (Python's max and min skip NaN depending on its place; numpy propagates it). A sum
    is NaN when an entry is (or for inf - inf: then numpy decides, which is only slower)."""
    total = sum(values)
    return total == total


def svd_full(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVD (U, s, V^T) of ``a`` (r, c): ``np.linalg.svd(a, full_matrices=True)``, whose LAPACK gesdd it calls
    directly; handles empty shapes (U = I, V^T = I)."""
    rows, cols = a.shape
    if rows == 0 or cols == 0:
        return np.eye(rows), np.zeros(0), np.eye(cols)
    if _SVD_GUFUNC:
        # the error state np.linalg.svd sets around the same call; gesdd's rare non-convergence leaves NaN, and
        # numpy's wrapper, called below, then raises
        with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):
            u, s, vt = _umath_linalg.svd_f(a, signature="d->ddd")
        if s[0] == s[0]:
            return u, s, vt
    return np.linalg.svd(a, full_matrices=True)  # raises LinAlgError where gesdd does not converge


def svd_stack(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Full SVDs (U (b, r, r), s (b, min(r, c)), V^T (b, c, c)) of a stack ``a`` (b, r, c), r, c > 0: each matrix's
    factors are svd_full's of it, bit for bit (the gufunc factors each matrix of a stack as it factors it alone). A
    matrix whose gesdd did not converge has NaN factors here; svd_full of it decides."""
    if not _SVD_GUFUNC:  # pragma: no cover - depends on the numpy build
        factors = [svd_full(matrix) for matrix in a]
        return tuple(np.array([f[k] for f in factors]) for k in range(3))
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):  # as svd_full
        return _umath_linalg.svd_f(a, signature="d->ddd")


def solve_square(A: np.ndarray, B: np.ndarray) -> np.ndarray | None:
    """X with A X = B for A (r, r), B (r, k): ``np.linalg.solve(A, B)``'s LAPACK gesv called directly; None when A is
    singular to working precision (gesv's info > 0, where numpy's wrapper raises)."""
    X = solve_squares(A, B)
    return X if np.isfinite(np.add.reduce(X, axis=None)) else None


def solve_squares(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """X with A X = B for A (..., r, r), B (..., r, k), each matrix by LAPACK's gesv as ``np.linalg.solve`` calls it
    (a stack's matrices each as alone); NaN where a matrix is singular to working precision (numpy raises)."""
    if not _SOLVE_GUFUNC:  # pragma: no cover - depends on the numpy build
        return _each(np.linalg.solve, A, B, A.shape[-1])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):  # a singular A leaves NaN
        return _umath_linalg.solve(A, B, signature="dd->d")


def solve_squares_unguarded(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """:func:`solve_squares` for a caller that holds ``np.errstate(invalid="ignore")`` already (a singular matrix
    then leaves NaN): the same gesv call, without entering an error-state context of its own (1.5 us of 3)."""
    if not _SOLVE_GUFUNC:  # pragma: no cover - depends on the numpy build
        return solve_squares(A, B)
    return _umath_linalg.solve(A, B, signature="dd->d")


def least_squares(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The least-squares solution of least norm X of A X = B for A (..., r, c), B (..., r, k), r, c, k > 0, each
    matrix by LAPACK's gelsd as ``np.linalg.lstsq(A, B, rcond=None)`` calls it (a stack's matrices each as alone);
    NaN where gelsd does not converge (numpy raises)."""
    if not _LSTSQ_GUFUNC:  # pragma: no cover - depends on the numpy build
        return _each(lambda a, b: np.linalg.lstsq(a, b, rcond=None)[0], A, B, A.shape[-1])
    rcond = np.finfo(float).eps * max(A.shape[-2:])
    with np.errstate(invalid="ignore", over="ignore", divide="ignore", under="ignore"):  # no convergence leaves NaN
        return _umath_linalg.lstsq(A, B, rcond, signature="ddd->ddid")[0]


def _each(solve, A: np.ndarray, B: np.ndarray, columns: int) -> np.ndarray:  # pragma: no cover - numpy builds
    """solve(A[i], B[i]) of each matrix of a stack (NaN where numpy raises), without the gufuncs."""
    if A.ndim == 2:
        try:
            return solve(A, B)
        except np.linalg.LinAlgError:
            return np.full((columns, B.shape[-1]), np.nan)
    return np.array([_each(solve, a, b, columns) for a, b in zip(A, B)])


def q_factor(B: np.ndarray, complete: bool = False) -> np.ndarray:
    """Q of the QR factorization of ``B`` (r, c): (r, min(r, c)) orthonormal columns, or (r, r) when ``complete``.

    Equal to ``np.linalg.qr(B, mode="reduced" | "complete")[0]``. Householder QR has no failure mode on finite
    input (LAPACK's info flags only illegal arguments), so numpy's error-state context is not needed here.
    """
    return q_factor_stack(B, complete)


def q_factor_stack(B: np.ndarray, complete: bool = False) -> np.ndarray:
    """q_factor of each matrix of a stack ``B`` (b, r, c), or of one matrix (r, c): the same gufuncs, which factor
    each matrix of a stack as they factor it alone, so each Q is the single one to the last bit."""
    if not _QR_GUFUNCS:  # pragma: no cover - depends on the numpy build
        return np.linalg.qr(B, mode="complete" if complete else "reduced")[0]
    a = np.array(B, dtype=float)  # geqrf overwrites its input with R and the reflectors
    tau = _umath_linalg.qr_r_raw(a, signature="d->d")
    rows, cols = a.shape[-2:]
    expand = _umath_linalg.qr_complete if complete and rows > cols else _umath_linalg.qr_reduced
    return expand(a, tau, signature="dd->d")


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (..., 3); written out because np.cross costs ~10 us per call on small inputs."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def stack_like(matrices) -> np.ndarray:
    """Matrices of one shape (r, c) and one :func:`layout_key` as a (b, r, c) stack whose every matrix is laid out as
    the first one alone: its orientation (row- or column-major) and its leading dimension (a view of a larger matrix
    keeps the larger one's row stride). BLAS multiplies in an order that depends on both, so a stacked matmul gives
    each product's bits only on such a stack."""
    first = matrices[0]
    orientation, lead = layout_key(first)
    count = len(matrices)
    if orientation == "rows":  # unit column stride: rows of length lead >= c
        rows, cols = first.shape
        buffer = np.empty((count, rows, lead))
        buffer[:, :, :cols] = matrices
        return buffer[:, :, :cols]
    if orientation == "columns":  # unit row stride: columns of length lead >= r
        rows, cols = first.shape
        buffer = np.empty((count, cols, lead))
        buffer[:, :, :rows] = [m.T for m in matrices]
        return buffer[:, :, :rows].transpose(0, 2, 1)
    return np.array(matrices)  # what numpy copies such a matrix to before it multiplies it


def layout_key(matrix: np.ndarray) -> tuple[str, int]:
    """(orientation, leading dimension) of a 2-D matrix as BLAS receives it: ("rows", row stride) for unit column
    stride, ("columns", column stride) for unit row stride, ("copy", 0) otherwise (vectors and matrices with a unit
    dimension: "copy" too, numpy hands them over as they are contiguous)."""
    shape, strides = matrix.shape, matrix.strides
    key = _LAYOUTS.get((shape, strides, matrix.itemsize))
    if key is None:
        key = _layout(matrix)
        if len(_LAYOUTS) < LAYOUT_CACHE_SIZE:
            _LAYOUTS[shape, strides, matrix.itemsize] = key
    return key


#: Layouts kept by (shape, strides, item size): the batch path asks for the layouts of thousands of matrices of a
#: few shapes, and the key is a function of these alone.
LAYOUT_CACHE_SIZE = 4096
_LAYOUTS: dict[tuple, tuple[str, int]] = {}


def _layout(matrix: np.ndarray) -> tuple[str, int]:
    if matrix.ndim != 2 or matrix.shape[0] <= 1 or matrix.shape[1] <= 1:
        return ("copy", 0)
    item = matrix.itemsize
    if matrix.strides[1] == item and matrix.strides[0] % item == 0 and matrix.strides[0] >= item * matrix.shape[1]:
        return ("rows", matrix.strides[0] // item)
    if matrix.strides[0] == item and matrix.strides[1] % item == 0 and matrix.strides[1] >= item * matrix.shape[0]:
        return ("columns", matrix.strides[1] // item)
    return ("copy", 0)


def contiguous_stack(arrays: list[np.ndarray]) -> np.ndarray:
    """Float arrays of one shape as a C-ordered stack (b, ...) (one alone without a copy when it is C-ordered
    already): every stacked product then meets BLAS in one layout whatever the stack's size, and the compiled kernels
    (conic._kkt) take it as it is."""
    if len(arrays) == 1:
        return np.ascontiguousarray(arrays[0], dtype=float)[None]
    return np.array(arrays, dtype=float)


def layouts(*matrices: np.ndarray) -> tuple:
    """(shape, strides) of each matrix: what stacks of equal layouts are grouped by (matrices of equal shapes and
    strides have equal :func:`layout_key`, and this key is cheaper to take)."""
    return tuple([(m.shape, m.strides) for m in matrices])


# --- stacks: each row the single vector's quantity, to the last bit (see stack_like) -----------------------------
def stacked_matvec(M: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M[i] @ v[i] of a stack, (b, r): one BLAS call per matrix, as alone (M from stack_like, v contiguous rows)."""
    return np.matmul(M, v[:, :, None])[:, :, 0]


def stacked_dots(a: np.ndarray, b: np.ndarray) -> list[float]:
    """a[i] @ b[i] of each row: numpy's stacked matmul takes the single vectors' dot, bit for bit."""
    return np.matmul(a[:, None, :], b[:, :, None])[:, 0, 0].tolist()


def row_abs_max(rows: np.ndarray) -> list[float]:
    """max_j |rows[i, j]| of each row (0.0 for empty rows): exact, so each row's abs_max."""
    if not rows.shape[1]:
        return [0.0] * rows.shape[0]
    return np.abs(rows).max(axis=1).tolist()


def row_extremes(rows: np.ndarray, reduce, single) -> list[float]:
    """max or min (``reduce``) of each row; a zero is taken again with ``single`` (amax, amin) on the row alone,
    where its sign is the one the single vector gets."""
    values = reduce(rows, axis=1).tolist()
    return [single(rows[i]) if value == 0.0 else value for i, value in enumerate(values)]
