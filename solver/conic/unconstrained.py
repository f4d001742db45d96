"""The unconstrained optimum of a conic form, which is the form's optimum when no constraint is active there.

For min 1/2 x'Px + q'x s.t. Ax + s = b, s in K, with no equality rows, let x* minimize the objective alone:
P x* = -q (the least-squares solution when P is singular: the cone variables of lifted line and plane contacts have
directions that the force does not see). When s* = b - A x* lies in K, then (x*, s*, z = 0) meets every KKT
condition:

    A x* + s* = b,   P x* + q + A'z = 0,   s* in K,   z in K*,   s*'z = 0

So x* is an optimum. It is found without an interior-point iteration, and it is exact instead of being within the
solver's tolerance. This is the case of grasps whose least-torque (or least-force) internal force already satisfies
every friction cone and limit. An example is a power grasp whose idle contacts carry no force (Fig. 4). At those
contacts the force sits at the cone's apex and so does the dual, so an interior-point method converges only
linearly: 15 Clarabel iterations on Fig. 4 against 9 on Fig. 3, and forces that are 1e-5 off the exact optimum.

The answer is a :class:`ConicResult` like Clarabel's, and the same KKT certificate judges it.
"""

from __future__ import annotations

import math
import time
from functools import lru_cache

import numpy as np

from ..linalg import layouts, least_squares, solve_squares, stack_like, stacked_matvec
from .certificate import ConeIndices, cone_indices, soc_excess
from .form import ConicForm, ConicResult

#: s* may lie outside K by this much, relative to max(1, max|b|), and still count as inside: roundoff where s* sits
#: on a cone's apex or boundary (an idle contact's zero force lands about 1e-15 outside). The certificate takes up to
#: 1e-7.
INSIDE_RTOL = 1e-12

#: The message of an answer found here, where Clarabel's status text would be.
MESSAGE = "unconstrained optimum: no friction cone or limit is active"


def unconstrained_optimum(form: ConicForm) -> ConicResult | None:
    """The optimum of ``form`` when it is the objective's unconstrained minimizer (module docstring); None when the
    form has equality rows or a linear objective (max_margin), or when the minimizer leaves the cones."""
    rows = _eligible(form)
    if rows is None:
        return None
    start = time.perf_counter()
    x = _minimizers(form.free_directions, form.P_dense, -form.q[:, None])[:, 0]
    return _judged(form, x, form.b - form.A_dense @ x, rows, time.perf_counter() - start)


def unconstrained_optima(forms: list[ConicForm]) -> list[ConicResult | None]:
    """:func:`unconstrained_optimum` of each form: forms of one structure (cones, shapes, layouts) together, in
    (b, ...) stacks, each answer the one the form gets alone, to the last bit: LAPACK's gesv or gelsd per matrix and
    one BLAS product per matrix, as alone, and the same test of the cones."""
    out: list[ConicResult | None] = [None] * len(forms)
    groups: dict[tuple, list[int]] = {}
    for index, form in enumerate(forms):
        if _eligible(form) is not None:
            key = (tuple(form.cones), form.free_directions, layouts(form.P_dense, form.A_dense))
            groups.setdefault(key, []).append(index)
    for members in groups.values():
        group = [forms[i] for i in members]
        if len(group) == 1:
            out[members[0]] = unconstrained_optimum(group[0])
            continue
        start = time.perf_counter()
        X = _minimizers(group[0].free_directions, np.array([form.P_dense for form in group]),
                        -np.array([form.q for form in group])[:, :, None])[:, :, 0]
        B = np.array([form.b for form in group])
        S = B - stacked_matvec(stack_like([form.A_dense for form in group]), X)
        rows = _eligible(group[0])
        near = _near_cones(S, B, cone_indices(tuple(group[0].cones))).tolist()
        share = (time.perf_counter() - start) / len(group)
        for index, form, x, s, candidate in zip(members, group, X, S, near):
            if candidate:  # the exact test of each candidate is the single form's
                out[index] = _judged(form, x, s, rows, share)
    return out


#: A stack's minimizers whose slack is outside a cone by more than this, relative to max(1, max|b|, max|s|), are out
#: at once: a million times INSIDE_RTOL and far beyond any rounding between the stacked test and the single one, so
#: only a form that fails alone is left out.
CLEARLY_OUTSIDE = 1e-6


def _near_cones(S: np.ndarray, B: np.ndarray, cones: ConeIndices) -> np.ndarray:
    """(b,) bool: each slack S[i] within CLEARLY_OUTSIDE of the cones (NaN: not), in a few stacked operations."""
    with np.errstate(invalid="ignore", over="ignore"):
        scale = np.maximum(1.0, np.maximum(np.max(np.abs(S), axis=1), np.max(np.abs(B), axis=1)))
        worst = np.full(S.shape[0], np.inf)
        if cones.soc_heads.size:
            worst = -np.max(soc_excess(S, cones.soc_heads, cones.soc_tails, cones.soc_tail_starts), axis=1)
        if cones.nonneg.size:
            worst = np.minimum(worst, np.min(S[:, cones.nonneg], axis=1))
        return worst >= -CLEARLY_OUTSIDE * scale


def _eligible(form: ConicForm):
    """The form's cone rows (_rows) when it may have an unconstrained optimum: a quadratic objective, a dense A (the
    reduced formulation), no equality rows; else None."""
    return _rows(tuple(form.cones)) if form.quadratic and form.A_dense is not None else None


def _minimizers(free_directions: bool, P: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Minimizers x of 1/2 x'Px - Q'x: P x = Q, the least-squares solution of least norm where P is singular by
    construction (free directions); NaN where LAPACK fails."""
    return least_squares(P, Q) if free_directions else solve_squares(P, Q)


def _judged(form: ConicForm, x: np.ndarray, s: np.ndarray, rows, seconds: float) -> ConicResult | None:
    """The answer (x, s, z = 0) when x is finite and s = b - A x lies in the cones, else None."""
    values = s.tolist()
    if not all(map(math.isfinite, x.tolist())):
        return None
    tolerance = INSIDE_RTOL * max(1.0, max(map(abs, form.b.tolist()), default=0.0))
    if not _inside(values, rows, tolerance):
        return None
    return ConicResult("solved", x, s, np.zeros_like(s), 0, seconds, MESSAGE)


def _inside(s: list[float], rows: tuple[tuple[int, ...], tuple[tuple[int, int], ...]], tolerance: float) -> bool:
    """s in K, each cone within ``tolerance`` (NaN is outside): the second-order cones first, where a minimizer that
    is not the optimum leaves K."""
    nonneg, socs = rows
    for head, stop in socs:
        if not s[head] - math.sqrt(math.fsum(v * v for v in s[head + 1:stop])) >= -tolerance:
            return False
    return all(s[i] >= -tolerance for i in nonneg)


@lru_cache(maxsize=256)
def _rows(cones: tuple[tuple[str, int], ...]) -> tuple[tuple[int, ...], tuple[tuple[int, int], ...]] | None:
    """(nonnegative rows, (head, stop) of each second-order cone) of a form's cones, from the certificate's
    ConeIndices (a one-row second-order cone is s0 >= 0); None when there are equality rows (the full
    formulation)."""
    indices = cone_indices(cones)
    if indices.zero.size:
        return None
    ends = np.append(indices.soc_tail_starts[1:], indices.soc_tails.size)
    stops = indices.soc_heads + 1 + (ends - indices.soc_tail_starts)
    return tuple(indices.nonneg.tolist()), tuple(zip(indices.soc_heads.tolist(), stops.tolist()))
