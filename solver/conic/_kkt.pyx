# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""The KKT kernels of conic.polish and conic.certificate, compiled: Newton steps on the KKT equations of a stack of
dense conic forms (newton_steps; newton_steps_by_blocks for wide systems that are block diagonal but for a border;
newton_systems and final_slacks for a caller that solves the systems with LAPACK), and the residuals of their
certificates (certificate_terms).

A Fig. 2 form is 3 variables and 9 rows: its Newton system is 12 wide, a few hundred floating-point operations. In
numpy each of the forty array operations of a step costs 1-3 us of call overhead, whatever the size, so a form alone
took about 150 us to polish and certify; here it takes a few. Every form of a stack is computed by the same loops as
a form alone, so a batch and a single request get the same bits by construction.

The forms are min 1/2 x'Px + q'x s.t. Ax + s = b, s in K (see conic.polish and conic.certificate for the math),
given as C-ordered stacks: A (count, m, n), P (count, n, n), q (count, n), b (count, m). The cones are described cone
by cone: ``kinds[k]`` (ZERO, ORTHANT or SOC; a one-row second-order cone is an orthant), ``starts[k]`` (its first
row) and ``dims[k]`` (its rows). Sums run in index order, and no floating-point contraction is compiled
(pyproject.toml's extra-compile-args: -ffp-contract=off).
"""

from libc.math cimport INFINITY, NAN, fabs, sqrt
from libc.stdlib cimport free, malloc

import numpy as np

cdef enum:
    ZERO = 0
    ORTHANT = 1
    SOC = 2

KIND_ZERO, KIND_ORTHANT, KIND_SOC = ZERO, ORTHANT, SOC


include "_dense_lu.pxi"


cdef int _lu_solve(Py_ssize_t size, double* K, double* r, Py_ssize_t* pivots) noexcept nogil:
    """Solves K d = r in place (K row-major, size x size: overwritten by its LU factors; r by d; pivots: size
    entries of work); 1 when a pivot is zero (K singular to working precision), else 0."""
    if _lu_factor(size, K, pivots):
        return 1
    _lu_apply(size, K, pivots, r)
    return 0


cdef void _slack(Py_ssize_t m, Py_ssize_t n, const double* A, const double* b, const double* x,
                 double* s) noexcept nogil:
    """s = b - A x."""
    cdef Py_ssize_t r, c
    cdef double acc
    for r in range(m):
        acc = 0.0
        for c in range(n):
            acc += A[r * n + c] * x[c]
        s[r] = b[r] - acc


cdef void _system(Py_ssize_t m, Py_ssize_t n, const double* A, const double* P, const double* q, const double* b,
                  const double* v, double* s, double* K, double* r, Py_ssize_t cone_count, const int* kinds,
                  const int* starts, const int* dims, double free_damping, double dual_damping) noexcept nogil:
    """The Newton system at v = (x, z) (n + m): s = b - A x, K (row-major, n + m square) and r, with K d = r for
    the step v -> v - d on the KKT equations (see conic.polish)."""
    cdef Py_ssize_t size = n + m, i, j, c, k, row, head, dim, top
    cdef double acc
    cdef const double* x = v
    cdef const double* z = v + n
    _slack(m, n, A, b, x, s)
    for i in range(size * size):
        K[i] = 0.0
    # [[P, A'], [-Arw(z) A, Arw(s) + d I]]: the upper rows, and the dual residual P x + A'z + q
    for i in range(n):
        for j in range(n):
            K[i * size + j] = P[i * n + j]
        K[i * size + i] += free_damping
        for row in range(m):
            K[i * size + n + row] = A[row * n + i]
        acc = 0.0
        for j in range(n):
            acc += P[i * n + j] * x[j]
        r[i] = acc
        acc = 0.0
        for row in range(m):
            acc += A[row * n + i] * z[row]
        r[i] += acc
        r[i] += q[i]
    # the lower rows cone by cone, and the complementarity residual s o z
    for k in range(cone_count):
        head, dim = starts[k], dims[k]
        if kinds[k] == ZERO:  # s_r = 0: the row of -A, damped once; the residual s_r
            for row in range(head, head + dim):
                top = (n + row) * size
                for c in range(n):
                    K[top + c] = -A[row * n + c]
                K[top + n + row] = dual_damping
                r[n + row] = s[row]
        elif kinds[k] == ORTHANT:
            for row in range(head, head + dim):
                top = (n + row) * size
                for c in range(n):
                    K[top + c] = -(z[row] * A[row * n + c])
                K[top + n + row] = s[row] + dual_damping
                r[n + row] = z[row] * s[row]
        else:  # head row (z0, z1') A and (s0, s1'); tail row j: z_j A_0 + z0 A_j, and s_j, s0 on the diagonal
            top = (n + head) * size
            for c in range(n):
                acc = 0.0
                for j in range(dim):
                    acc += z[head + j] * A[(head + j) * n + c]
                K[top + c] = -acc
            for j in range(dim):
                K[top + n + head + j] = s[head + j]
            K[top + n + head] += dual_damping
            acc = 0.0
            for j in range(dim):
                acc += z[head + j] * s[head + j]
            r[n + head] = acc
            for row in range(head + 1, head + dim):
                top = (n + row) * size
                for c in range(n):
                    K[top + c] = -(z[row] * A[head * n + c] + z[head] * A[row * n + c])
                K[top + n + head] = s[row]
                K[top + n + row] = s[head] + dual_damping
                r[n + row] = z[row] * s[head] + z[head] * s[row]


cdef void _final_slack(Py_ssize_t m, Py_ssize_t n, const double* A, const double* b, const double* x, double* s,
                       Py_ssize_t cone_count, const int* kinds, const int* starts, const int* dims) noexcept nogil:
    """s = b - A x, 0 on zero-cone rows."""
    cdef Py_ssize_t k, row
    _slack(m, n, A, b, x, s)
    for k in range(cone_count):
        if kinds[k] == ZERO:
            for row in range(starts[k], starts[k] + dims[k]):
                s[row] = 0.0


# a plan of newton_steps_by_blocks (count 0: every step solved whole) and its work arrays
cdef struct Blocks:
    Py_ssize_t count
    const int* ptr
    const int* index
    Py_ssize_t border
    const int* border_index
    double pivot_rtol
    double* D
    double* Y
    double* S
    double* rs
    double* d


cdef void _newton(Py_ssize_t m, Py_ssize_t n, const double* A, const double* P, const double* q, const double* b,
                  double* v, double* s, double* K, double* r, Py_ssize_t* pivots, Py_ssize_t cone_count,
                  const int* kinds, const int* starts, const int* dims, int steps, double free_damping,
                  double dual_damping, Blocks* blocks) noexcept nogil:
    """``steps`` Newton steps from v = (x, z) (n + m), in place, each system solved by blocks where ``blocks`` has
    them and they are well conditioned (_block_step), else whole by _lu_solve; s = b - A x after them (0 on
    zero-cone rows). NaN throughout v and s once a step's system is singular."""
    cdef Py_ssize_t size = n + m, i, step
    cdef double* d
    for step in range(steps):
        _system(m, n, A, P, q, b, v, s, K, r, cone_count, kinds, starts, dims, free_damping, dual_damping)
        d = r
        if blocks.count and not _block_step(size, K, r, blocks.count, blocks.ptr, blocks.index, blocks.border,
                                            blocks.border_index, blocks.D, blocks.Y, blocks.S, blocks.rs,
                                            blocks.d, pivots, blocks.pivot_rtol):
            d = blocks.d
        elif _lu_solve(size, K, r, pivots):
            for i in range(size):
                v[i] = NAN
            for i in range(m):
                s[i] = NAN
            return
        for i in range(size):
            v[i] -= d[i]
    _final_slack(m, n, A, b, v, s, cone_count, kinds, starts, dims)


#: The plan of no blocks (newton_steps: every step solved whole).
_NO_BLOCKS, _NO_PLACES = np.zeros(1, dtype=np.intc), np.zeros(0, dtype=np.intc)


def newton_steps(const double[:, :, ::1] A, const double[:, :, ::1] P, const double[:, ::1] q,
                 const double[:, ::1] b, const double[:, ::1] X, const double[:, ::1] Z, const int[::1] kinds,
                 const int[::1] starts, const int[::1] dims, int steps, double free_damping, double dual_damping):
    """(X, S, Z) (count, n), (count, m), (count, m) after ``steps`` Newton steps from (X, Z) on each form's KKT
    equations, the lower right block damped by ``dual_damping`` and P's diagonal by ``free_damping`` (see
    conic.polish); NaN for a form whose step met a singular system."""
    return newton_steps_by_blocks(A, P, q, b, X, Z, kinds, starts, dims, steps, free_damping, dual_damping,
                                  _NO_BLOCKS, _NO_PLACES, _NO_PLACES, 0.0)


def newton_systems(const double[:, :, ::1] A, const double[:, :, ::1] P, const double[:, ::1] q,
                   const double[:, ::1] b, const double[:, ::1] V, const int[::1] kinds, const int[::1] starts,
                   const int[::1] dims, double free_damping, double dual_damping):
    """(K (count, n + m, n + m), r (count, n + m, 1)): each form's Newton system at V = (x, z) (count, n + m), the
    system newton_steps solves, for a caller that solves it otherwise (LAPACK's blocked LU, for wide forms)."""
    cdef Py_ssize_t count = A.shape[0], m = A.shape[1], n = A.shape[2], size = n + m, i
    systems = np.empty((count, size, size))
    residuals = np.empty((count, size, 1))
    cdef double[:, :, ::1] K = systems, r = residuals
    cdef double* s = <double*> malloc((m if m else 1) * sizeof(double))
    if s == NULL:
        raise MemoryError()
    try:
        with nogil:
            for i in range(count):
                _system(m, n, &A[i, 0, 0], &P[i, 0, 0], &q[i, 0], &b[i, 0], &V[i, 0], s, &K[i, 0, 0],
                        &r[i, 0, 0], kinds.shape[0], &kinds[0], &starts[0], &dims[0], free_damping, dual_damping)
    finally:
        free(s)
    return systems, residuals


def final_slacks(const double[:, :, ::1] A, const double[:, ::1] b, const double[:, ::1] X, const int[::1] kinds,
                 const int[::1] starts, const int[::1] dims):
    """S (count, m): b - A x of each form, 0 on zero-cone rows."""
    cdef Py_ssize_t count = A.shape[0], m = A.shape[1], n = A.shape[2], i
    out = np.empty((count, m))
    cdef double[:, ::1] S = out
    with nogil:
        for i in range(count):
            _final_slack(m, n, &A[i, 0, 0], &b[i, 0], &X[i, 0], &S[i, 0], kinds.shape[0], &kinds[0], &starts[0],
                         &dims[0])
    return out


cdef inline double _peak(double peak, double value) noexcept nogil:
    """max(peak, |value|), NaN once either is NaN (numpy's max)."""
    value = fabs(value)
    if value > peak or value != value:
        return value
    return peak


cdef inline double _above(double floor, double value) noexcept nogil:
    """Python's max(floor, value): value only when it is larger (a NaN value leaves floor)."""
    return value if value > floor else floor


cdef inline double _lowest(double low, double value) noexcept nogil:
    """min(low, value), NaN once either is NaN (numpy's min)."""
    if low != low:
        return low
    return value if value < low or value != value else low


cdef inline double _highest(double high, double value) noexcept nogil:
    """max(high, value), NaN once either is NaN (numpy's max)."""
    if high != high:
        return high
    return value if value > high or value != value else high


def certificate_terms(const double[:, :, ::1] A, const double[:, :, ::1] P, const double[:, ::1] q,
                      const double[:, ::1] b, const double[:, ::1] X, const double[:, ::1] S, const double[:, ::1] Z,
                      const int[::1] kinds, const int[::1] starts, const int[::1] dims, double gap_floor):
    """(count, 5): per form the largest |entry| of (z, s) and the four relative KKT residuals of
    conic.certificate (primal, dual, duality gap, cone; the cone residual not yet divided by the first column)."""
    cdef Py_ssize_t count = A.shape[0], m = A.shape[1], n = A.shape[2], i, row, c, k, head, dim, j
    out = np.empty((count, 5))
    cdef double[:, ::1] o = out
    cdef Py_ssize_t cone_count = kinds.shape[0]
    cdef double size, r_p, b_max, Ax_max, r_d, q_max, Px_max, ATz_max, acc, xPx, qx, bz, p, d, cone, low, high, e
    cdef bint has_zero = False, has_orthant = False, has_soc = False
    for k in range(cone_count):
        has_zero |= kinds[k] == ZERO
        has_orthant |= kinds[k] == ORTHANT
        has_soc |= kinds[k] == SOC
    with nogil:
        for i in range(count):
            size = 0.0
            for row in range(m):
                size = _peak(size, Z[i, row])
            for row in range(m):
                size = _peak(size, S[i, row])
            r_p = b_max = Ax_max = 0.0
            for row in range(m):
                acc = 0.0
                for c in range(n):
                    acc += A[i, row, c] * X[i, c]
                Ax_max = _peak(Ax_max, acc)
                b_max = _peak(b_max, b[i, row])
                r_p = _peak(r_p, acc + S[i, row] - b[i, row])
            r_d = q_max = Px_max = ATz_max = 0.0
            xPx = qx = 0.0
            for c in range(n):
                acc = 0.0
                for j in range(n):
                    acc += P[i, c, j] * X[i, j]
                Px_max = _peak(Px_max, acc)
                xPx += X[i, c] * acc
                qx += q[i, c] * X[i, c]
                e = 0.0
                for row in range(m):
                    e += A[i, row, c] * Z[i, row]
                ATz_max = _peak(ATz_max, e)
                q_max = _peak(q_max, q[i, c])
                r_d = _peak(r_d, acc + q[i, c] + e)
            bz = 0.0
            for row in range(m):
                bz += b[i, row] * Z[i, row]
            p = 0.5 * xPx + qx
            d = -0.5 * xPx - bz
            # the cone residual: |s| on zero-cone rows, -min of (z, s) on orthant rows, ||v1|| - v0 of each
            # second-order cone of z and s; each part the largest of its kind (NaN once an entry is NaN)
            cone = 0.0
            if has_zero:
                cone = 0.0
                for k in range(cone_count):
                    if kinds[k] == ZERO:
                        for row in range(starts[k], starts[k] + dims[k]):
                            cone = _peak(cone, S[i, row])
            if has_orthant:
                low = INFINITY
                for k in range(cone_count):
                    if kinds[k] == ORTHANT:
                        for row in range(starts[k], starts[k] + dims[k]):
                            low = _lowest(low, Z[i, row])
                        for row in range(starts[k], starts[k] + dims[k]):
                            low = _lowest(low, S[i, row])
                cone = _above(cone, -low)
            if has_soc:
                high = -INFINITY
                for k in range(cone_count):
                    if kinds[k] == SOC:
                        head, dim = starts[k], dims[k]
                        acc = 0.0
                        for row in range(head + 1, head + dim):
                            acc += Z[i, row] * Z[i, row]
                        high = _highest(high, sqrt(acc) - Z[i, head])
                        acc = 0.0
                        for row in range(head + 1, head + dim):
                            acc += S[i, row] * S[i, row]
                        high = _highest(high, sqrt(acc) - S[i, head])
                cone = _above(cone, high)
            o[i, 0] = size
            o[i, 1] = r_p / _above(_above(1.0, b_max), Ax_max)
            o[i, 2] = r_d / _above(_above(_above(1.0, q_max), Px_max), ATz_max)
            o[i, 3] = fabs(p - d) / _above(_above(gap_floor, fabs(p)), fabs(d))
            o[i, 4] = cone
    return out


# --- Newton steps by blocks: wide forms whose system is block diagonal but for a border ---------------------------
cdef inline bint _block_lu(Py_ssize_t size, double* D, Py_ssize_t* pivots, double floor) noexcept nogil:
    """_lu_factor, and 1 when a pivot is below ``floor`` in magnitude (a block too close to singular to be
    eliminated alone: the step is then solved whole)."""
    cdef Py_ssize_t k
    if _lu_factor(size, D, pivots):
        return 1
    for k in range(size):
        if not fabs(D[k * size + k]) >= floor:
            return 1
    return 0


cdef int _block_step(Py_ssize_t size, double* K, double* r, Py_ssize_t block_count, const int* block_ptr,
                     const int* block_index, Py_ssize_t border, const int* border_index, double* D, double* Y,
                     double* S, double* rs, double* d, Py_ssize_t* pivots, double pivot_rtol) noexcept nogil:
    """d = K^-1 r (K row-major, size x size, left unchanged; d: size entries) by blocks: every block's D_b = K[b, b]
    eliminated, the border's Schur complement S = K[e, e] - sum_b K[e, b] D_b^-1 K[b, e] solved, and each block
    back-substituted. 1 when a block's pivot is below pivot_rtol x its largest entry, or the border's complement is
    singular (d is then not the solution)."""
    cdef Py_ssize_t blk, w, i, j, k, a, c, at
    cdef double acc, peak
    cdef const int* idx
    for i in range(border):
        for j in range(border):
            S[i * border + j] = K[border_index[i] * size + border_index[j]]
        rs[i] = r[border_index[i]]
    at = 0  # each block's Y = D_b^-1 [K[b, e] | r_b] (w x (border + 1)), kept for the back substitution
    for blk in range(block_count):
        idx = block_index + block_ptr[blk]
        w = block_ptr[blk + 1] - block_ptr[blk]
        peak = 0.0
        for i in range(w):
            for j in range(w):
                D[i * w + j] = K[idx[i] * size + idx[j]]
                if fabs(D[i * w + j]) > peak:
                    peak = fabs(D[i * w + j])
        if _block_lu(w, D, pivots, pivot_rtol * peak):
            return 1
        for c in range(border + 1):
            for i in range(w):
                d[i] = K[idx[i] * size + border_index[c]] if c < border else r[idx[i]]
            _lu_apply(w, D, pivots, d)
            for i in range(w):
                Y[at + i * (border + 1) + c] = d[i]
        for a in range(border):  # S -= K[e, b] Y[:, :border]; rs -= K[e, b] Y[:, border]
            for c in range(border + 1):
                acc = 0.0
                for k in range(w):
                    acc += K[border_index[a] * size + idx[k]] * Y[at + k * (border + 1) + c]
                if c < border:
                    S[a * border + c] -= acc
                else:
                    rs[a] -= acc
        at += w * (border + 1)
    if _lu_factor(border, S, pivots):
        return 1
    _lu_apply(border, S, pivots, rs)
    for i in range(border):
        d[border_index[i]] = rs[i]
    at = 0
    for blk in range(block_count):
        idx = block_index + block_ptr[blk]
        w = block_ptr[blk + 1] - block_ptr[blk]
        for i in range(w):
            acc = Y[at + i * (border + 1) + border]
            for c in range(border):
                acc -= Y[at + i * (border + 1) + c] * rs[c]
            d[idx[i]] = acc
        at += w * (border + 1)
    return 0


def newton_steps_by_blocks(const double[:, :, ::1] A, const double[:, :, ::1] P, const double[:, ::1] q,
                           const double[:, ::1] b, const double[:, ::1] X, const double[:, ::1] Z,
                           const int[::1] kinds, const int[::1] starts, const int[::1] dims, int steps,
                           double free_damping, double dual_damping, const int[::1] block_ptr,
                           const int[::1] block_index, const int[::1] border_index, double pivot_rtol):
    """newton_steps with each step's system solved by blocks: ``block_index[block_ptr[k]:block_ptr[k + 1]]`` are
    the places (0..n-1 a variable, n + i row i's dual) of block k, which the system couples to nothing but itself and
    the places ``border_index`` (conic.polish.block_plan). A step whose blocks are not all well conditioned (a pivot
    below ``pivot_rtol`` x the block's largest entry) is solved whole, as newton_steps solves it."""
    cdef Py_ssize_t count = A.shape[0], m = A.shape[1], n = A.shape[2], size = n + m, i, k, wmax = 1, one = 1
    cdef Blocks blocks
    blocks.count, blocks.border, blocks.pivot_rtol = block_ptr.shape[0] - 1, border_index.shape[0], pivot_rtol
    blocks.ptr = &block_ptr[0]
    blocks.index = &block_index[0] if block_index.shape[0] else NULL
    blocks.border_index = &border_index[0] if blocks.border else NULL
    for k in range(blocks.count):
        if block_ptr[k + 1] - block_ptr[k] > wmax:
            wmax = block_ptr[k + 1] - block_ptr[k]
    out_x = np.empty((count, n))
    out_s = np.empty((count, m))
    out_z = np.empty((count, m))
    cdef double[:, ::1] vx = out_x, vs = out_s, vz = out_z
    # at least one entry each: malloc(0) may return NULL, which is not out of memory
    cdef double* K = <double*> malloc(max(size * size, one) * sizeof(double))
    cdef double* r = <double*> malloc(max(size, one) * sizeof(double))
    cdef double* v = <double*> malloc(max(size, one) * sizeof(double))
    cdef Py_ssize_t* pivots = <Py_ssize_t*> malloc(max(size, one) * sizeof(Py_ssize_t))
    blocks.d = <double*> malloc(max(size, one) * sizeof(double))
    blocks.D = <double*> malloc(wmax * wmax * sizeof(double))
    blocks.Y = <double*> malloc(max(size * (blocks.border + 1), one) * sizeof(double))
    blocks.S = <double*> malloc(max(blocks.border * blocks.border, one) * sizeof(double))
    blocks.rs = <double*> malloc(max(blocks.border, one) * sizeof(double))
    try:
        if (K == NULL or r == NULL or v == NULL or pivots == NULL or blocks.d == NULL or blocks.D == NULL or
                blocks.Y == NULL or blocks.S == NULL or blocks.rs == NULL):
            raise MemoryError()
        with nogil:
            for i in range(count):
                for k in range(n):
                    v[k] = X[i, k]
                for k in range(m):
                    v[n + k] = Z[i, k]
                _newton(m, n, &A[i, 0, 0], &P[i, 0, 0], &q[i, 0], &b[i, 0], v, &vs[i, 0], K, r, pivots,
                        kinds.shape[0], &kinds[0], &starts[0], &dims[0], steps, free_damping, dual_damping, &blocks)
                for k in range(n):
                    vx[i, k] = v[k]
                for k in range(m):
                    vz[i, k] = v[n + k]
    finally:
        free(K); free(r); free(v); free(pivots)
        free(blocks.d); free(blocks.D); free(blocks.Y); free(blocks.S); free(blocks.rs)
    return out_x, out_s, out_z
