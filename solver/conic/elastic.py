"""How far a cone program is from feasible: the elastic program of its rows, for a verdict where the program's own
solve stops short.

    v* = min v   subject to   A x + s = b,   s + v e in K,   v >= 0,   x_j = 0 (j in ``fixed``)

e relaxes every inequality by the same v: each nonnegative row by v, each second-order cone by v on its first row
(s_0 + v >= ||s_rest||). Equalities are not relaxed: the programs that call this hold only definitions there (a
lifted contact's force in terms of its end-point or corner forces), which a free variable always meets. The elastic
program is feasible (a large v meets every inequality) and bounded below by 0, so Clarabel ends it with an optimum,
not with a certificate held to a tolerance: v* > 0 proves that no x meets the rows, and by how much, in the rows'
own units. A program whose solve ended in numerical trouble at the tight infeasibility tolerance (conic.clarabel_,
TOL_INFEASIBLE) gets its verdict here.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .clarabel_ import solve_conic
from .form import plain_form


def elastic_violation(A: np.ndarray, b: np.ndarray, cones: list[tuple[str, int]], time_limit: float,
                      fixed: Sequence[int] = ()) -> float | None:
    """v* of the module docstring for the rows A (m, nx) x + s = b, s in ``cones`` (zero, nonneg, soc, in that order),
    with the variables ``fixed`` held at 0; None when Clarabel cannot finish the elastic program either."""
    A = np.asarray(A, dtype=float)
    m, nx = A.shape
    relax = np.zeros(m)
    row = 0
    for kind, dim in cones:
        if kind == "nonneg":
            relax[row:row + dim] = 1.0
        elif kind == "soc":
            relax[row] = 1.0
        row += dim
    zero = sum(dim for kind, dim in cones if kind == "zero")
    pins = np.zeros((len(fixed), nx + 1))
    pins[np.arange(len(fixed)), list(fixed)] = 1.0
    v_row = np.zeros((1, nx + 1))
    v_row[0, nx] = -1.0  # v >= 0
    relaxed = np.hstack((A, -relax[:, None]))
    rows = np.vstack((relaxed[:zero], pins, v_row, relaxed[zero:]))
    rhs = np.concatenate((b[:zero], np.zeros(len(fixed)), [0.0], b[zero:]))
    elastic_cones = [("zero", zero + len(fixed))] if zero + len(fixed) else []
    elastic_cones += [("nonneg", 1)] + [cone for cone in cones if cone[0] != "zero"]
    q = np.zeros(nx + 1)
    q[nx] = 1.0
    form = plain_form(q, rows, rhs, elastic_cones, formulation="elastic")
    answer = solve_conic(form, time_limit)
    if answer.kind != "solved":  # feasible and bounded: a solve that stops short, once more finely regularized
        answer = solve_conic(form, time_limit, fine=True)
    return max(float(answer.x[nx]), 0.0) if answer.kind == "solved" else None
