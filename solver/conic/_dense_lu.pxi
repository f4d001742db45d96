# The dense LU both compiled kernels solve their systems with (conic._kkt: the polish's Newton steps; conic.
# _interior_point: the interior-point method's start and its reduced systems), included into each at build time.
# Gaussian elimination with partial pivoting, rows swapped whole; factoring and applying separately do the same
# floating-point operations, in the same order, as eliminating a right-hand side along with the rows.


cdef int _lu_factor(Py_ssize_t size, double* K, Py_ssize_t* pivots) noexcept nogil:
    """K (row-major, size x size) overwritten by its LU factors with partial pivoting (rows swapped in place, the
    swap of step k in pivots[k]); 1 when a pivot is zero or NaN, else 0."""
    cdef Py_ssize_t k, i, j, p
    cdef double best, v, t, inverse, factor
    cdef double* row
    cdef double* other
    for k in range(size):
        p = k
        best = fabs(K[k * size + k])
        for i in range(k + 1, size):
            v = fabs(K[i * size + k])
            if v > best:
                best = v
                p = i
        if not best > 0.0:
            return 1
        pivots[k] = p
        if p != k:
            row, other = K + k * size, K + p * size
            for j in range(size):
                t = row[j]
                row[j] = other[j]
                other[j] = t
        row = K + k * size
        inverse = 1.0 / row[k]
        for i in range(k + 1, size):
            other = K + i * size
            factor = other[k] * inverse
            other[k] = factor
            if factor != 0.0:
                for j in range(k + 1, size):
                    other[j] -= factor * row[j]
    return 0


cdef void _lu_apply(Py_ssize_t size, const double* K, const Py_ssize_t* pivots, double* r) noexcept nogil:
    """r overwritten by the solution of K d = r, K factored by _lu_factor."""
    cdef Py_ssize_t k, i, j
    cdef double t, acc
    for k in range(size):  # every swap first: the factors' rows are in their final order
        if pivots[k] != k:
            t = r[k]
            r[k] = r[pivots[k]]
            r[pivots[k]] = t
    for k in range(size):
        for i in range(k + 1, size):
            if K[i * size + k] != 0.0:
                r[i] -= K[i * size + k] * r[k]
    for i in range(size - 1, -1, -1):
        acc = r[i]
        for j in range(i + 1, size):
            acc -= K[i * size + j] * r[j]
        r[i] = acc / K[i * size + i]
