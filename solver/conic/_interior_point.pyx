# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""A primal-dual interior-point method for a stack of small dense conic forms, compiled (conic.interior_point).

Each form is min 1/2 x'Px + q'x s.t. Ax + s = b, s in K: zero cones (equalities), orthants and second-order cones,
given as C-ordered stacks A (count, m, n), P (count, n, n), q (count, n), b (count, m) and described cone by cone as
in conic._kkt (``kinds``, ``starts``, ``dims``). Every form is solved by the same loops, alone or in a stack, so a
batch and a single request get the same bits; sums run in index order and no floating-point contraction is
compiled (pyproject.toml: -ffp-contract=off).

The method (Nesterov-Todd scaling, Mehrotra's predictor and corrector), per iteration at (x, s, z), the equality
rows' multipliers y being z's entries there and s 0:

    residuals   r_x = P x + q + A'z,   r_p = A x + s - b,   gap = s'z over the cone rows, mu = gap / degree
    scaling     W per cone, W z = W^-1 s = lambda: an orthant row w = sqrt(s/z); a second-order cone
                W = eta [[a, v'], [v, I + v v'/(1 + a)]] with (a, v) = (s/|s|_J + J z/|z|_J) / (2 gamma),
                gamma = sqrt((1 + s'z/(|s|_J |z|_J)) / 2), eta = sqrt(|s|_J / |z|_J), |u|_J = sqrt(u0^2 - |u1|^2)
    direction   for a complementarity target lambda o (W^-1 ds + W dz) = c, with u = lambda \\ c (the inverse Jordan
                product) and G the cone rows of A, G~ = W^-1 G:
                    [[P + G~'G~, A_eq'], [A_eq, 0]] (dx, dy) = (-r_x - G~'(W^-1 r_p + u), -r_p on the equality rows)
                    dz = W^-1 (G~ dx + W^-1 r_p + u),   ds = -r_p - G dx (so that A x + s = b holds along the step)
    predictor   c = -lambda o lambda; its step alpha_a to the cones' boundary; sigma = ((s + alpha_a ds)'(z + alpha_a
                dz) / gap)^3
    corrector   c = -lambda o lambda - (W^-1 ds_a) o (W dz_a) + sigma mu e, the step 0.99 of the way to the boundary

It starts where CVXOPT's coneqp does: the solution of [[P, A'], [A, -D]] (x, v) = (-q, b) (D the identity on the cone
rows), s = -v and z = v on the cone rows moved into the cones' interior by (1 + the distance outside) e. It stops when
max|r_p| / max(1, max|b|), max|r_x| / max(1, max|q|) and gap / max(1, |1/2 x'Px + q'x|) are all below ``tolerance``
(CONVERGED), after ``max_iterations`` (ITERATION_LIMIT), or where the arithmetic gives out (STALLED: a point at a cone's
boundary, a singular system, a non-finite step), with the last finite iterate; FAILED when the start's system is
singular (no iterate: NaN). The answer is judged by its certificate after the polish, not by this status.
"""

from libc.math cimport NAN, fabs, isfinite, sqrt
from libc.stdlib cimport calloc, free, malloc

import numpy as np

cdef enum:
    ZERO = 0
    ORTHANT = 1
    SOC = 2

cdef enum:
    CONVERGED_ = 0
    ITERATION_LIMIT_ = 1
    STALLED_ = 2
    FAILED_ = 3

CONVERGED, ITERATION_LIMIT, STALLED, FAILED = CONVERGED_, ITERATION_LIMIT_, STALLED_, FAILED_

#: The step's share of the way to the cones' boundary.
cdef double STEP_SHARE = 0.99


include "_dense_lu.pxi"


cdef struct Cones:
    Py_ssize_t count
    Py_ssize_t rows
    const int* kinds
    const int* starts
    const int* dims


cdef double _outside(const double* v, Cones cones) noexcept nogil:
    """The least t with v + t e in K over the cone rows (e: 1 on orthant rows, (1, 0, ...) per second-order cone)."""
    cdef Py_ssize_t k, r, head
    cdef double t = -1e300, tail
    for k in range(cones.count):
        head = cones.starts[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + cones.dims[k]):
                if -v[r] > t:
                    t = -v[r]
        elif cones.kinds[k] == SOC:
            tail = 0.0
            for r in range(head + 1, head + cones.dims[k]):
                tail += v[r] * v[r]
            tail = sqrt(tail) - v[head]
            if tail > t:
                t = tail
    return t


cdef void _add_identity(double* v, double t, Cones cones) noexcept nogil:
    """v += t e over the cone rows."""
    cdef Py_ssize_t k, r
    for k in range(cones.count):
        if cones.kinds[k] == ORTHANT:
            for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                v[r] += t
        elif cones.kinds[k] == SOC:
            v[cones.starts[k]] += t


cdef double _j_norm(const double* v, Py_ssize_t dim) noexcept nogil:
    """sqrt(v0^2 - |v1|^2) as sqrt((v0 - |v1|)(v0 + |v1|)), which keeps its digits near the boundary; NaN outside."""
    cdef Py_ssize_t j
    cdef double tail = 0.0, product
    for j in range(1, dim):
        tail += v[j] * v[j]
    tail = sqrt(tail)
    product = (v[0] - tail) * (v[0] + tail)
    if not product > 0.0 or not v[0] > 0.0:
        return NAN
    return sqrt(product)


cdef int _scaling(const double* s, const double* z, double* w, double* eta, double* lam, Cones cones) noexcept nogil:
    """The Nesterov-Todd scaling at (s, z): w (an orthant row: sqrt(s/z), its reciprocal at w[m + r]; a second-order
    cone: (a, v) at its rows), per cone k eta[k], 1 / eta[count + k] and 1 / (1 + a) at eta[2 count + k], and
    lambda = W z. 1 where a point is not inside its cone, else 0."""
    cdef Py_ssize_t k, r, head, dim
    cdef double sn, zn, dot, gamma
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                if not (s[r] > 0.0 and z[r] > 0.0):
                    return 1
                w[r] = sqrt(s[r] / z[r])
                w[cones.rows + r] = 1.0 / w[r]
                lam[r] = sqrt(s[r] * z[r])
        elif cones.kinds[k] == SOC:
            sn = _j_norm(s + head, dim)
            zn = _j_norm(z + head, dim)
            if not (sn > 0.0 and zn > 0.0):
                return 1
            dot = 0.0
            for r in range(head, head + dim):
                dot += (s[r] / sn) * (z[r] / zn)
            gamma = sqrt((1.0 + dot) / 2.0)
            w[head] = (s[head] / sn + z[head] / zn) / (2.0 * gamma)
            for r in range(head + 1, head + dim):
                w[r] = (s[r] / sn - z[r] / zn) / (2.0 * gamma)
            eta[k] = sqrt(sn / zn)
            eta[cones.count + k] = 1.0 / eta[k]
            eta[2 * cones.count + k] = 1.0 / (1.0 + w[head])
    _scale(z, lam, w, eta, cones, 0)
    return 0


cdef void _scale(const double* v, double* out, const double* w, const double* eta, Cones cones,
                 int inverse) noexcept nogil:
    """out = W v (``inverse``: W^-1 v) over the cone rows; out and v distinct."""
    cdef Py_ssize_t k, r, head, dim
    cdef double a, tail, shift, factor
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                out[r] = v[r] * w[cones.rows + r] if inverse else v[r] * w[r]
        elif cones.kinds[k] == SOC:
            a = w[head]
            tail = 0.0
            for r in range(head + 1, head + dim):
                tail += w[r] * v[r]
            shift = tail * eta[2 * cones.count + k]
            if inverse:
                factor = eta[cones.count + k]
                out[head] = (a * v[head] - tail) * factor
                for r in range(head + 1, head + dim):
                    out[r] = (v[r] - w[r] * v[head] + w[r] * shift) * factor
            else:
                out[head] = eta[k] * (a * v[head] + tail)
                for r in range(head + 1, head + dim):
                    out[r] = eta[k] * (v[r] + w[r] * v[head] + w[r] * shift)


cdef void _scale_rows(Py_ssize_t m, Py_ssize_t n, const double* A, double* out, const double* w, const double* eta,
                      double* tail, Cones cones) noexcept nogil:
    """out = W^-1 A (m x n, row-major) on the cone rows, every column at once (tail: n entries of work): _scale's
    inverse, the same operations entry by entry, along rows. Not _scale's loop over columns: that was 46 us a Fig. 3
    form against 35; nor one function for both: _scale's seven vector calls an iteration then cost a Fig. 2 form 20%
    more instructions."""
    cdef Py_ssize_t k, r, j, head, dim
    cdef double a, factor
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                factor = w[cones.rows + r]
                for j in range(n):
                    out[r * n + j] = A[r * n + j] * factor
        elif cones.kinds[k] == SOC:
            a = w[head]
            for j in range(n):
                tail[j] = 0.0
            for r in range(head + 1, head + dim):
                for j in range(n):
                    tail[j] += w[r] * A[r * n + j]
            factor = eta[cones.count + k]
            for j in range(n):
                out[head * n + j] = (a * A[head * n + j] - tail[j]) * factor
                tail[j] = tail[j] * eta[2 * cones.count + k]
            for r in range(head + 1, head + dim):
                for j in range(n):
                    out[r * n + j] = (A[r * n + j] - w[r] * A[head * n + j] + w[r] * tail[j]) * factor


cdef void _jordan(const double* u, const double* v, double* out, Cones cones) noexcept nogil:
    """out = u o v over the cone rows: an orthant row u_r v_r; a second-order cone (u'v, u0 v1 + v0 u1)."""
    cdef Py_ssize_t k, r, head, dim
    cdef double acc
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                out[r] = u[r] * v[r]
        elif cones.kinds[k] == SOC:
            acc = 0.0
            for r in range(head, head + dim):
                acc += u[r] * v[r]
            for r in range(head + 1, head + dim):
                out[r] = u[head] * v[r] + v[head] * u[r]
            out[head] = acc


cdef void _jordan_divide(const double* lam, const double* c, double* out, Cones cones) noexcept nogil:
    """out = lambda \\ c, the u with lambda o u = c, over the cone rows: for a second-order cone
    u0 = (l0 c0 - l1'c1) / (l0^2 - |l1|^2), u1 = (c1 - u0 l1) / l0."""
    cdef Py_ssize_t k, r, head, dim
    cdef double tail, cross, u0
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                out[r] = c[r] / lam[r]
        elif cones.kinds[k] == SOC:
            tail = 0.0
            cross = 0.0
            for r in range(head + 1, head + dim):
                tail += lam[r] * lam[r]
                cross += lam[r] * c[r]
            u0 = (lam[head] * c[head] - cross) / (lam[head] * lam[head] - tail)
            for r in range(head + 1, head + dim):
                out[r] = (c[r] - u0 * lam[r]) / lam[head]
            out[head] = u0


cdef double _step_to_boundary(const double* v, const double* d, Cones cones) noexcept nogil:
    """The largest t (1e300 for none) with v + t d in K over the cone rows, v inside: an orthant row's -v_r / d_r
    where d_r < 0; a second-order cone's least positive root of |v + t d|_J^2 = 0 (a t^2 + 2 b t + c)."""
    cdef Py_ssize_t k, r, head, dim
    cdef double best = 1e300, a, bb, c, disc, root, other, qq
    for k in range(cones.count):
        head, dim = cones.starts[k], cones.dims[k]
        if cones.kinds[k] == ORTHANT:
            for r in range(head, head + dim):
                if d[r] < 0.0 and -v[r] / d[r] < best:
                    best = -v[r] / d[r]
        elif cones.kinds[k] == SOC:
            a = d[head] * d[head]
            bb = v[head] * d[head]
            c = v[head] * v[head]
            for r in range(head + 1, head + dim):
                a -= d[r] * d[r]
                bb -= v[r] * d[r]
                c -= v[r] * v[r]
            if a == 0.0:
                if bb < 0.0 and -c / (2.0 * bb) < best:
                    best = -c / (2.0 * bb)
                continue
            disc = bb * bb - a * c
            if disc < 0.0:
                continue
            qq = -(bb + sqrt(disc)) if bb >= 0.0 else -(bb - sqrt(disc))
            root = qq / a
            other = c / qq if qq != 0.0 else -1.0
            if root > 0.0 and root < best:
                best = root
            if other > 0.0 and other < best:
                best = other
    return best


cdef struct Work:
    double* rx
    double* rp
    double* w
    double* eta
    double* lam
    double* Wt      # W^-1 A on the cone rows (m x n)
    double* K       # the reduced system, (n + me) square
    Py_ssize_t* pivots
    double* t
    double* u
    double* rhs
    double* dx
    double* dz
    double* ds
    double* dxa
    double* dza
    double* dsa
    double* tmp
    double* tmp2
    double* tail    # n entries of work for _scale_rows
    double* saved   # x, s, z before a step
    Py_ssize_t* equalities


cdef void _direction(Py_ssize_t m, Py_ssize_t n, Py_ssize_t me, const double* A, Cones cones, Work* wk,
                     const double* u, double* dx, double* dz, double* ds) noexcept nogil:
    """(dx, dz, ds) for the complementarity target whose lambda \\ c is u (module docstring), K factored."""
    cdef Py_ssize_t i, r, e, k, size = n + me
    cdef double acc
    _scale(wk.rp, wk.t, wk.w, wk.eta, cones, 1)
    for k in range(cones.count):
        if cones.kinds[k] != ZERO:
            for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                wk.t[r] += u[r]
    for i in range(n):
        wk.rhs[i] = -wk.rx[i]
    for k in range(cones.count):
        if cones.kinds[k] != ZERO:
            for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                acc = wk.t[r]
                for i in range(n):
                    wk.rhs[i] -= wk.Wt[r * n + i] * acc
    for e in range(me):
        wk.rhs[n + e] = -wk.rp[wk.equalities[e]]
    _lu_apply(size, wk.K, wk.pivots, wk.rhs)
    for i in range(n):
        dx[i] = wk.rhs[i]
    for k in range(cones.count):
        for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
            acc = 0.0
            for i in range(n):
                acc += A[r * n + i] * dx[i]
            if cones.kinds[k] == ZERO:
                ds[r] = 0.0
            else:
                ds[r] = -wk.rp[r] - acc
                acc = 0.0
                for i in range(n):
                    acc += wk.Wt[r * n + i] * dx[i]
                wk.tmp[r] = acc + wk.t[r]
    _scale(wk.tmp, dz, wk.w, wk.eta, cones, 1)
    for e in range(me):
        dz[wk.equalities[e]] = wk.rhs[n + e]


cdef int _solve_one(Py_ssize_t m, Py_ssize_t n, const double* A, const double* P, const double* q, const double* b,
                    double* x, double* s, double* z, Cones cones, Work* wk, int max_iterations, double tolerance,
                    int* iterations) noexcept nogil:
    """One form's interior-point solve into (x, s, z); the status (module docstring)."""
    cdef Py_ssize_t i, j, r, k, e, me = 0, size, degree = 0
    cdef double acc, gap, cost, scale_b = 1.0, scale_q = 1.0, primal, dual, step, sigma, mu, shift, trial
    cdef int it
    for k in range(cones.count):
        if cones.kinds[k] == ZERO:
            for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                wk.equalities[me] = r
                me += 1
        elif cones.kinds[k] == ORTHANT:
            degree += cones.dims[k]
        else:
            degree += 1
    iterations[0] = 0
    if degree == 0:
        return FAILED_
    for r in range(m):
        if fabs(b[r]) > scale_b:
            scale_b = fabs(b[r])
    for i in range(n):
        if fabs(q[i]) > scale_q:
            scale_q = fabs(q[i])
    # the start: [[P, A'], [A, -D]] (x, v) = (-q, b)
    size = n + m
    for i in range(size * size):
        wk.K[i] = 0.0
    for i in range(n):
        for j in range(n):
            wk.K[i * size + j] = P[i * n + j]
        for r in range(m):
            wk.K[i * size + n + r] = A[r * n + i]
        wk.rhs[i] = -q[i]
    for k in range(cones.count):
        for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
            for j in range(n):
                wk.K[(n + r) * size + j] = A[r * n + j]
            if cones.kinds[k] != ZERO:
                wk.K[(n + r) * size + n + r] = -1.0
            wk.rhs[n + r] = b[r]
    if _lu_factor(size, wk.K, wk.pivots):
        for i in range(n):
            x[i] = NAN
        for r in range(m):
            s[r] = NAN
            z[r] = NAN
        return FAILED_
    _lu_apply(size, wk.K, wk.pivots, wk.rhs)
    for i in range(n):
        x[i] = wk.rhs[i]
    for k in range(cones.count):
        for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
            z[r] = wk.rhs[n + r]
            s[r] = 0.0 if cones.kinds[k] == ZERO else -wk.rhs[n + r]
    shift = _outside(s, cones)
    if shift >= 0.0:
        _add_identity(s, 1.0 + shift, cones)
    shift = _outside(z, cones)
    if shift >= 0.0:
        _add_identity(z, 1.0 + shift, cones)
    size = n + me
    for it in range(max_iterations + 1):
        iterations[0] = it
        # residuals and the stopping test
        primal = 0.0
        cost = 0.0
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += P[i * n + j] * x[j]
            cost += x[i] * (0.5 * acc + q[i])
            wk.rx[i] = acc + q[i]
        for r in range(m):
            acc = z[r]
            for i in range(n):
                wk.rx[i] += A[r * n + i] * acc
        dual = 0.0
        for i in range(n):
            if fabs(wk.rx[i]) > dual:
                dual = fabs(wk.rx[i])
        gap = 0.0
        for k in range(cones.count):
            for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                acc = 0.0
                for j in range(n):
                    acc += A[r * n + j] * x[j]
                wk.rp[r] = acc + s[r] - b[r]
                if fabs(wk.rp[r]) > primal:
                    primal = fabs(wk.rp[r])
                if cones.kinds[k] != ZERO:
                    gap += s[r] * z[r]
        if (primal / scale_b <= tolerance and dual / scale_q <= tolerance
                and gap / (fabs(cost) if fabs(cost) > 1.0 else 1.0) <= tolerance):
            return CONVERGED_
        if it == max_iterations:
            return ITERATION_LIMIT_
        if not (isfinite(gap) and gap > 0.0):
            return STALLED_
        # the scaling and the reduced system [[P + G~'G~, A_eq'], [A_eq, 0]]
        if _scaling(s, z, wk.w, wk.eta, wk.lam, cones):
            return STALLED_
        _scale_rows(m, n, A, wk.Wt, wk.w, wk.eta, wk.tail, cones)
        for i in range(size * size):
            wk.K[i] = 0.0
        for i in range(n):
            for j in range(i + 1):
                wk.K[i * size + j] = P[i * n + j]
        for k in range(cones.count):  # G~'G~ by rows: a rank-one update of the lower triangle per cone row
            if cones.kinds[k] != ZERO:
                for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                    for i in range(n):
                        acc = wk.Wt[r * n + i]
                        if acc != 0.0:
                            for j in range(i + 1):
                                wk.K[i * size + j] += acc * wk.Wt[r * n + j]
        for i in range(n):
            for j in range(i):
                wk.K[j * size + i] = wk.K[i * size + j]
        for e in range(me):
            for j in range(n):
                wk.K[(n + e) * size + j] = A[wk.equalities[e] * n + j]
                wk.K[j * size + n + e] = A[wk.equalities[e] * n + j]
        if _lu_factor(size, wk.K, wk.pivots):
            return STALLED_
        # the predictor: u = lambda \ (-lambda o lambda) = -lambda
        for r in range(m):
            wk.u[r] = -wk.lam[r]
        _direction(m, n, me, A, cones, wk, wk.u, wk.dxa, wk.dza, wk.dsa)
        step = _step_to_boundary(s, wk.dsa, cones)
        trial = _step_to_boundary(z, wk.dza, cones)
        if trial < step:
            step = trial
        if step > 1.0:
            step = 1.0
        acc = 0.0
        for k in range(cones.count):
            if cones.kinds[k] != ZERO:
                for r in range(cones.starts[k], cones.starts[k] + cones.dims[k]):
                    acc += (s[r] + step * wk.dsa[r]) * (z[r] + step * wk.dza[r])
        sigma = acc / gap
        if sigma < 0.0:
            sigma = 0.0
        if sigma > 1.0:
            sigma = 1.0
        sigma = sigma * sigma * sigma
        mu = gap / degree
        # the corrector: c = -lambda o lambda - (W^-1 ds_a) o (W dz_a) + sigma mu e
        _scale(wk.dsa, wk.tmp, wk.w, wk.eta, cones, 1)
        _scale(wk.dza, wk.tmp2, wk.w, wk.eta, cones, 0)
        _jordan(wk.tmp, wk.tmp2, wk.u, cones)
        _jordan(wk.lam, wk.lam, wk.tmp, cones)
        for r in range(m):
            wk.tmp[r] = -wk.tmp[r] - wk.u[r]
        _add_identity(wk.tmp, sigma * mu, cones)
        _jordan_divide(wk.lam, wk.tmp, wk.u, cones)
        _direction(m, n, me, A, cones, wk, wk.u, wk.dx, wk.dz, wk.ds)
        step = _step_to_boundary(s, wk.ds, cones)
        trial = _step_to_boundary(z, wk.dz, cones)
        if trial < step:
            step = trial
        step = STEP_SHARE * step
        if step > 1.0:
            step = 1.0
        if not step > 0.0:
            return STALLED_
        for i in range(n):
            wk.saved[i] = x[i]
            x[i] += step * wk.dx[i]
        for r in range(m):
            wk.saved[n + r] = s[r]
            wk.saved[n + m + r] = z[r]
            s[r] += step * wk.ds[r]
            z[r] += step * wk.dz[r]
        acc = 0.0
        for i in range(n):
            acc += x[i]
        for r in range(m):
            acc += s[r] + z[r]
        if not isfinite(acc):
            for i in range(n):
                x[i] = wk.saved[i]
            for r in range(m):
                s[r] = wk.saved[n + r]
                z[r] = wk.saved[n + m + r]
            return STALLED_
    return ITERATION_LIMIT_


def solve_stack(const double[:, :, ::1] A, const double[:, :, ::1] P, const double[:, ::1] q,
                const double[:, ::1] b, const int[::1] kinds, const int[::1] starts, const int[::1] dims,
                int max_iterations, double tolerance):
    """(X (count, n), S (count, m), Z (count, m), iterations (count,) int32, status (count,) int32): each form's
    interior-point answer (module docstring), S zero on the equality rows."""
    cdef Py_ssize_t count = A.shape[0], m = A.shape[1], n = A.shape[2], i, width = n + m
    out_x = np.empty((count, n))
    out_s = np.empty((count, m))
    out_z = np.empty((count, m))
    out_iterations = np.zeros(count, dtype=np.int32)
    out_status = np.zeros(count, dtype=np.int32)
    cdef double[:, ::1] vx = out_x, vs = out_s, vz = out_z
    cdef int[::1] vi = out_iterations, vst = out_status
    cdef Cones cones
    cones.count = kinds.shape[0]
    cones.rows = m
    cones.kinds = &kinds[0] if cones.count else NULL
    cones.starts = &starts[0] if cones.count else NULL
    cones.dims = &dims[0] if cones.count else NULL
    cdef Work wk
    # one block for every vector (at least one entry each: malloc(0) may return NULL)
    # zeroed: the equality rows of the cone-row vectors are never written, and never read either
    cdef Py_ssize_t vectors = 6 * n + 24 * m + 12
    cdef double* block = <double*> calloc(vectors + m * n + width * width + 1, sizeof(double))
    cdef Py_ssize_t* indices = <Py_ssize_t*> malloc((width + m + 1) * sizeof(Py_ssize_t))
    if block == NULL or indices == NULL:
        free(block)
        free(indices)
        raise MemoryError()
    cdef double* cursor = block
    wk.rx = cursor; cursor += n
    wk.rp = cursor; cursor += m
    wk.w = cursor; cursor += 2 * m
    wk.eta = cursor; cursor += 3 * m + 3
    wk.lam = cursor; cursor += m
    wk.t = cursor; cursor += m
    wk.u = cursor; cursor += m
    wk.rhs = cursor; cursor += width
    wk.dx = cursor; cursor += n
    wk.dz = cursor; cursor += m
    wk.ds = cursor; cursor += m
    wk.dxa = cursor; cursor += n
    wk.dza = cursor; cursor += m
    wk.dsa = cursor; cursor += m
    wk.tmp = cursor; cursor += m
    wk.tmp2 = cursor; cursor += m
    wk.tail = cursor; cursor += n
    wk.saved = cursor; cursor += width + m
    wk.Wt = cursor; cursor += m * n
    wk.K = cursor
    wk.pivots = indices
    wk.equalities = indices + width
    try:
        with nogil:
            for i in range(count):
                vst[i] = _solve_one(m, n, &A[i, 0, 0], &P[i, 0, 0], &q[i, 0], &b[i, 0], &vx[i, 0], &vs[i, 0],
                                    &vz[i, 0], cones, &wk, max_iterations, tolerance, &vi[i])
    finally:
        free(block)
        free(indices)
    return out_x, out_s, out_z, out_iterations, out_status
