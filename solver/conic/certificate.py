"""The KKT certificate of a conic answer, recomputed here from the solver's (x, s, z): an optimum is accepted by these
residuals, not by the solver's status.

A form that keeps A dense (every force program up to the width its builder keeps it for) is checked by the compiled
kernel (conic._kkt.certificate_terms), alone or in a stack: the same loops for each form, so a batch and a single
request get the same bits, and a few microseconds where numpy's forty calls on vectors of a dozen entries cost some
thirty. A sparse form (the widest full forms) is checked here in numpy, alone or in a stack of one pattern."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..linalg import (abs_max, amax, amin, contiguous_stack, layouts, row_abs_max, row_extremes, stack_like,
                      stacked_dots, stacked_matvec)
from . import _kkt
from .form import ConicForm


#: An optimality certificate passes when each KKT residual, relative to the sizes of the terms it sums, is below this.
CERTIFICATE_RTOL = 1e-7
#: The duality gap is relative to the objective, and to no less than this: forms are of order one, but an objective can
#: be small in the form's units (a margin of 0.04 N under a 23 N bound is 2e-3), where a gap relative to 1 would pass
#: optima short of the true one. Clarabel's own absolute tolerance (TOL_GAP) stays well inside it, so optima of zero
#: still pass.
GAP_FLOOR = 1e-3
#: A dual or slack entry beyond this has diverged (the forms are of order one by construction): no certificate, and
#: no products that would overflow.
DIVERGED = 1e150


def certificate(form: ConicForm, x: np.ndarray, s: np.ndarray, z: np.ndarray) -> tuple[dict[str, float], str]:
    """Optimality of (x, s, z) for min 1/2 x'Px + q'x s.t. Ax + s = b, s in K, recomputed here from the returned
    vectors (KKT): primal residual Ax + s - b, dual residual Px + q + A'z, duality gap x'Px + q'x + b'z, and z in
    the dual cone K* (= K: zero cones free, orthants and second-order cones self-dual), s in K. Each relative to the
    norms of its terms. Returns (residuals, '' or what fails)."""
    if form.A_dense is not None:
        return _dense_certificates([form], [x], [s], [z])[0]
    cones = cone_indices(tuple(form.cones))
    zs = np.concatenate((z, s))
    size = max(1.0, abs_max(zs))
    if not size <= DIVERGED:  # NaN included
        return _diverged(size)
    Px = form.P_dense @ x
    Ax, ATz = form.A.matvecs(x, z)
    primal_rows, dual_rows = Ax + s - form.b, Px + form.q + ATz
    # the seven largest magnitudes in one reduction: max|v| of each vector is exact, whichever way it is taken
    terms = (primal_rows, form.b, Ax, dual_rows, form.q, Px, ATz)
    sizes = tuple(v.size for v in terms)
    if all(sizes):
        peaks = np.maximum.reduceat(np.abs(np.concatenate(terms)), _starts(sizes)).tolist()
    else:  # reduceat has no empty segments
        peaks = [abs_max(v) for v in terms]
    r_p, b_max, Ax_max, r_d, q_max, Px_max, ATz_max = peaks
    primal = r_p / max(1.0, b_max, Ax_max)
    dual = r_d / max(1.0, q_max, Px_max, ATz_max)
    xPx = float(x @ Px)
    primal_objective = 0.5 * xPx + float(form.q @ x)
    dual_objective = -0.5 * xPx - float(form.b @ z)
    gap = abs(primal_objective - dual_objective) / max(GAP_FLOOR, abs(primal_objective), abs(dual_objective))
    cone = 0.0
    if cones.zero.size:
        cone = abs_max(s[cones.zero])
    if cones.nonneg.size:
        cone = max(cone, -amin(zs[cones.nonneg_both]))
    if cones.soc_heads.size:  # ||v[1:]|| - v[0] per second-order cone, of z and s at once
        tails = zs[cones.soc_tails_both]
        outside = np.sqrt(np.add.reduceat(tails * tails, cones.soc_tail_starts_both)) - zs[cones.soc_heads_both]
        cone = max(cone, amax(outside))
    return _verdict(float(primal), float(dual), float(gap), float(cone / size))


def _verdict(primal: float, dual: float, gap: float, cone: float) -> tuple[dict[str, float], str]:
    """(the four residuals, '' or what fails) of a certificate."""
    residuals = {"primal_residual": primal, "dual_residual": dual, "duality_gap": gap, "cone_residual": cone}
    # "not <=": a NaN residual (a NaN dual or slack from the solver) fails instead of passing every comparison
    failures = [f"{name} {value:.1e}" for name, value in residuals.items() if not value <= CERTIFICATE_RTOL]
    return residuals, "; ".join(failures)


def _diverged(size: float) -> tuple[dict[str, float], str]:
    """The certificate of an answer whose dual or slack diverged (largest entry ``size``)."""
    residuals = dict.fromkeys(("primal_residual", "dual_residual", "duality_gap", "cone_residual"), math.inf)
    return residuals, f"the dual or slack diverged (largest entry {size:.1e})"


def _dense_certificates(forms: list[ConicForm], xs, ss, zs) -> list[tuple[dict[str, float], str]]:
    """:func:`certificate` of each (form, x, s, z) of forms of one structure that keep A dense, by the compiled
    kernel: each form's residuals by the same loops, in a stack or alone."""
    kinds, starts, dims = cone_plan(tuple(forms[0].cones))
    stack = contiguous_stack
    terms = _kkt.certificate_terms(stack([f.A_dense for f in forms]), stack([f.P_dense for f in forms]),
                                   stack([f.q for f in forms]), stack([f.b for f in forms]), stack(xs), stack(ss),
                                   stack(zs), kinds, starts, dims, GAP_FLOOR).tolist()
    out = []
    for peak, primal, dual, gap, cone in terms:
        size = max(1.0, peak)
        out.append(_verdict(primal, dual, gap, cone / size) if size <= DIVERGED else _diverged(size))
    return out


@lru_cache(maxsize=256)
def cone_plan(cones: tuple[tuple[str, int], ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The compiled kernels' statement of a form's cones: each cone's kind (_kkt.KIND_ZERO, KIND_ORTHANT, KIND_SOC; a
    one-row second-order cone is an orthant, s0 >= 0), first row and rows, as int32 arrays."""
    kinds, starts, dims = [], [], []
    row = 0
    for kind, dim in cones:
        kinds.append(_kkt.KIND_ZERO if kind == "zero" else
                     _kkt.KIND_ORTHANT if kind == "nonneg" or dim == 1 else _kkt.KIND_SOC)
        starts.append(row)
        dims.append(dim)
        row += dim
    return tuple(np.array(v, dtype=np.int32) for v in (kinds, starts, dims))


def certificate_many(forms: list[ConicForm], xs: list[np.ndarray], ss: list[np.ndarray],
                     zs: list[np.ndarray]) -> list[tuple[dict[str, float], str]]:
    """:func:`certificate` of each (form, x, s, z): forms of one structure (shapes and cones) are checked together,
    in (b, ...) arrays. Every quantity is the one a single form gives, to the last bit: dense forms by the compiled
    kernel's loops; sparse ones (a form alone takes :func:`certificate`) by numpy's stacked matmul (one BLAS call
    per form, as alone), sums of segments one 1-D reduceat, extremes exact (a zero one is taken again from its own
    row, where the sign of a zero depends on the order)."""
    out: list = [None] * len(forms)
    groups: dict[tuple, list[int]] = {}
    for index, form in enumerate(forms):
        dense = form.A_dense is not None
        key = (form.A.shape, tuple(form.cones), dense, None if dense else layouts(form.P_dense))
        groups.setdefault(key, []).append(index)
    for (*_, dense, _), members in groups.items():
        if dense:
            results = _dense_certificates([forms[i] for i in members], [xs[i] for i in members],
                                          [ss[i] for i in members], [zs[i] for i in members])
        elif len(members) == 1:  # one form: the single statement (its own few calls)
            results = [certificate(forms[members[0]], xs[members[0]], ss[members[0]], zs[members[0]])]
        else:
            results = _certificates([forms[i] for i in members], [xs[i] for i in members], [ss[i] for i in members],
                                [zs[i] for i in members])
        for index, result in zip(members, results):
            out[index] = result
    return out


def _sparse_matvecs(forms: list[ConicForm], X: np.ndarray, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A x, A^T z) of each sparse form (b, rows) and (b, cols), each CscArrays.matvecs' own: for forms of one pattern
    one np.bincount over the stack, each output bin summing its own products in the order matvecs sums them (its
    products in index order, which offsetting each form's bins keeps); form by form otherwise."""
    A = forms[0].A
    if not all(f.A.indptr is A.indptr and f.A.indices is A.indices
               or np.array_equal(f.A.indptr, A.indptr) and np.array_equal(f.A.indices, A.indices) for f in forms):
        products = [f.A.matvecs(x, z) for f, x, z in zip(forms, X, Z)]
        return np.array([p[0] for p in products]), np.array([p[1] for p in products])
    count, (rows, cols) = len(forms), A.shape
    columns = np.repeat(np.arange(cols), np.diff(A.indptr))
    data = np.array([f.A.data for f in forms])
    offsets = np.arange(count)[:, None]
    Ax = np.bincount((A.indices + rows * offsets).ravel(), weights=(data * X[:, columns]).ravel(),
                     minlength=count * rows).reshape(count, rows)
    ATz = np.bincount((columns + cols * offsets).ravel(), weights=(data * Z[:, A.indices]).ravel(),
                      minlength=count * cols).reshape(count, cols)
    return Ax, ATz


def _certificates(forms, xs, ss, zs) -> list[tuple[dict[str, float], str]]:
    """certificate_many of sparse forms of one structure."""
    first = forms[0]
    cones = cone_indices(tuple(first.cones))
    X, S, Z = np.array(xs, dtype=float), np.array(ss, dtype=float), np.array(zs, dtype=float)
    ZS = np.concatenate((Z, S), axis=1)
    with np.errstate(over="ignore", invalid="ignore"):  # diverged rows are answered without these products below
        sizes = row_abs_max(ZS)
        q, b = np.array([f.q for f in forms]), np.array([f.b for f in forms])
        Px = stacked_matvec(stack_like([f.P_dense for f in forms]), X)
        Ax, ATz = _sparse_matvecs(forms, X, Z)
        primal_rows, dual_rows = Ax + S - b, Px + q + ATz
        peaks = [row_abs_max(v) for v in (primal_rows, b, Ax, dual_rows, q, Px, ATz)]
        xPx = stacked_dots(X, Px)
        qx, bz = stacked_dots(q, X), stacked_dots(b, Z)
        zero_part = row_abs_max(S[:, cones.zero]) if cones.zero.size else None
        cone_parts = []
        if cones.nonneg.size:
            cone_parts.append([-v for v in row_extremes(ZS[:, cones.nonneg_both], np.ndarray.min, amin)])
        if cones.soc_heads.size:  # ||v[1:]|| - v[0] per second-order cone, of z and s at once
            cone_parts.append(row_extremes(soc_excess(ZS, cones.soc_heads_both, cones.soc_tails_both,
                                                      cones.soc_tail_starts_both), np.ndarray.max, amax))
    out = []
    for i in range(len(forms)):
        size = max(1.0, sizes[i])
        if not size <= DIVERGED:  # NaN included
            out.append(_diverged(size))
            continue
        r_p, b_max, Ax_max, r_d, q_max, Px_max, ATz_max = (peak[i] for peak in peaks)
        primal = r_p / max(1.0, b_max, Ax_max)
        dual = r_d / max(1.0, q_max, Px_max, ATz_max)
        primal_objective = 0.5 * xPx[i] + qx[i]
        dual_objective = -0.5 * xPx[i] - bz[i]
        gap = abs(primal_objective - dual_objective) / max(GAP_FLOOR, abs(primal_objective), abs(dual_objective))
        cone = 0.0 if zero_part is None else zero_part[i]  # as certificate: a NaN there stays
        for part in cone_parts:
            cone = max(cone, part[i])
        out.append(_verdict(float(primal), float(dual), float(gap), float(cone / size)))
    return out


def soc_excess(V: np.ndarray, heads: np.ndarray, tails: np.ndarray, tail_starts: np.ndarray) -> np.ndarray:
    """(b, cones): ||v[tail]|| - v[head] of each second-order cone (positive: outside it) of each row v of V (b, rows),
    from ConeIndices' rows, the squares of each tail summed as one 1-D segment of a reduceat."""
    tail = V[:, tails]
    width, count = tail.shape[1], tail_starts.size
    starts = (tail_starts[None, :] + width * np.arange(len(V))[:, None]).ravel()
    norms = np.sqrt(np.add.reduceat((tail * tail).ravel(), starts)).reshape(len(V), count)
    return norms - V[:, heads]


@dataclass(frozen=True)
class ConeIndices:
    zero: np.ndarray  # rows of zero cones
    nonneg: np.ndarray  # rows of orthants
    soc_heads: np.ndarray  # first row of each second-order cone
    soc_tails: np.ndarray  # the other rows, cone after cone
    soc_tail_starts: np.ndarray  # where each cone's tail starts in soc_tails
    # the same rows in the concatenation (z, s), so that one gather checks both vectors
    nonneg_both: np.ndarray
    soc_heads_both: np.ndarray
    soc_tails_both: np.ndarray
    soc_tail_starts_both: np.ndarray


@lru_cache(maxsize=256)
def _starts(sizes: tuple[int, ...]) -> np.ndarray:
    """Where each of consecutive vectors of ``sizes`` starts in their concatenation."""
    return np.cumsum((0,) + sizes[:-1], dtype=np.intp)


@lru_cache(maxsize=256)
def cone_indices(cones: tuple[tuple[str, int], ...]) -> ConeIndices:
    """Row indices of each cone kind of a form (cached: forms of one structure share their cones)."""
    zero, nonneg, heads, tails, starts = [], [], [], [], []
    row = 0
    for kind, dim in cones:
        if kind == "zero":
            zero.extend(range(row, row + dim))
        elif kind == "nonneg" or (kind == "soc" and dim == 1):  # a one-row second-order cone is s0 >= 0
            nonneg.extend(range(row, row + dim))
        elif kind == "soc":
            heads.append(row)
            starts.append(len(tails))
            tails.extend(range(row + 1, row + dim))
        row += dim
    zero, nonneg, heads, tails, starts = (np.array(v, dtype=np.intp) for v in (zero, nonneg, heads, tails, starts))
    return ConeIndices(zero, nonneg, heads, tails, starts, np.concatenate((nonneg, nonneg + row)),
                        np.concatenate((heads, heads + row)), np.concatenate((tails, tails + row)),
                        np.concatenate((starts, starts + tails.size)))
