"""Force closure on the exact friction sets, with a margin.

    closure_margin = max t
        subject to  W f = 0                       (an internal force)
                    sum_c fn_c = 1 [N]            (unit total normal force)
                    f_c - t e_c in F_c            (every contact keeps t [N] of normal force beyond what its cone
                                                   needs; e_c its unit normal component; line/plane through the
                                                   lifting, exactly as in /v1/optimize)

None when no internal force has sum fn = 1 (decided on the internal bases: with t free the program is otherwise always
feasible); a solve that stops short, at the default and the fine regularization, raises SolverFailureError. The
grasp is force closure when rank W = 6 and closure_margin > 0: an internal force strictly inside every friction set
exists, so every wrench can be resisted by adding a multiple of it to a particular force (the classical test, here
on the exact cones rather than pyramids).
"""

from __future__ import annotations

import math

import numpy as np

from ..conic import ConeRows, add_friction_rows, plain_form, solve_conic
from ..errors import SolverFailureError

#: The internal forces reach a unit total normal force unless sum fn vanishes on all of N(W): |e^T B| at most this
#: (B an orthonormal basis of N(W), e the normal components' indicator, relative to |e|). Then the program's
#: equalities W f = 0 and sum fn = 1 have no common solution, which Clarabel, at its 1e-12 infeasibility tolerance,
#: can take 200 iterations not to certify (two frictionless contacts).
NORMAL_SUM_RTOL = 1e-9


def closure_margin(analysis, time_limit: float = 1.0) -> tuple[float | None, np.ndarray | None]:
    """(closure margin [N] or None, the internal force f (n,) that attains it)."""
    grasp = analysis.grasp
    n = grasp.n
    normals = grasp.friction.normal_rows
    internal = np.hstack((analysis.bases["controllable_internal"], analysis.bases["uncontrollable_internal"]))
    reach = internal[normals].sum(axis=0) if internal.size else np.zeros(0)
    if not reach.size or float(np.max(np.abs(reach))) <= NORMAL_SUM_RTOL * math.sqrt(len(normals)):
        return None, None  # every internal force has sum fn = 0: W f = 0 and sum fn = 1 have no common solution
    lifted_dim = sum(grasp.contact_slices[i].friction.lifted_dim for i in grasp.friction.lifted)
    nx = n + lifted_dim + 1
    t = nx - 1
    rows = ConeRows(nx)
    E = analysis.equilibrium_rows
    if E.shape[0]:
        A_eq = np.zeros((E.shape[0], nx))
        A_eq[:, :n] = E
        rows.add("zero", A_eq, np.zeros(E.shape[0]))
    total = np.zeros((1, nx))
    total[0, grasp.friction.normal_rows] = 1.0
    rows.add("zero", total, np.ones(1))
    shifted = np.zeros((n, nx))  # f' = f - t e
    shifted[:, :n] = np.eye(n)
    shifted[grasp.friction.normal_rows, t] = -1.0
    add_friction_rows(rows, grasp, shifted, np.zeros(n), n)
    A, b, cones, _, _ = rows.assemble()
    q = np.zeros(nx)
    q[t] = -1.0
    form = plain_form(q, A, b, cones, formulation="closure")
    answer = solve_conic(form, time_limit)
    if answer.kind not in ("solved", "infeasible"):  # t <= fn <= 1: never unbounded; stopped short: finely regularized
        answer = solve_conic(form, time_limit, fine=True)
    if answer.kind == "infeasible":
        return None, None
    if answer.kind != "solved":  # None would say that no internal force has a unit total normal force
        raise SolverFailureError(f"the closure margin's program did not finish ({answer.message})")
    return float(answer.x[t]), answer.x[:n]
