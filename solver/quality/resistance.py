"""Task-wrench resistance: how large a load along a direction the grasp can hold, under the paper's restriction.

For a task wrench d (6,) [N, N·m]:

    max_scale = max s
        subject to  f = fh2_nom + s fp(d) + B_h1 y      (W f + s d = 0; fh2 held at its nominal value, as in
                                                       /v1/optimize; fp(d) the particular force of d)
                    f_c in F_c                          (exact friction sets)
                    fn_c <= max_normal_force            (the normal-force budget)
                    |J_S^T f| <= torque_limits          (when given)
                    s >= 0

status: optimal | unbounded (nothing limits s) | unbalanceable (d has a part outside R(W): no s > 0 balances it;
max_scale 0) | infeasible (not even s = 0 fits the limits; max_scale None: Clarabel's certificate, or where Clarabel
stops short, the elastic program of the rows at s = 0, conic.elastic) | solver_error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..optimize.margins import friction_margins
from ..optimize.problem import MIN_SOLVE_BUDGET, UNBALANCED_RTOL
from ..conic import ConeRows, add_friction_rows, plain_form, solve_conic
from ..conic.elastic import elastic_violation

#: The re-check of an optimal resistance force (equilibrium, cones, bounds) relative to the forces involved.
CHECK_RTOL = 1e-6
#: Where Clarabel stops short on the program, it is infeasible when its elastic program (conic.elastic) at s = 0
#: needs a relaxation above this fraction of the largest right-hand side or the force budget.
ELASTIC_RTOL = 1e-6
#: The attempts at the program, (careful, fine) each (conic.solve_conic), until one is answered infeasible or
#: unbounded, or solved with a force that passes the re-check: the first solve (equilibrated and refined already: the
#: program is not well scaled by construction, so a careful solve would repeat it), then finely regularized.
RETRIES = ((False, False), (True, True))


@dataclass(frozen=True)
class Resistance:
    wrench: np.ndarray
    max_scale: float | None
    status: str
    force: np.ndarray | None = None
    message: str = ""


def task_resistance(analysis, d: np.ndarray, *, max_normal_force: float, fh2_nominal: np.ndarray,
                    torque_limits: np.ndarray | None = None, time_limit: float = 1.0) -> Resistance:
    """The largest s >= 0 such that the load s d is held (see the module docstring)."""
    d = np.asarray(d, dtype=float)
    size = float(np.max(np.abs(d)))
    if size == 0.0:
        return Resistance(d, None, "unbounded", message="a zero task wrench is held at any scale")
    result = _unit_resistance(analysis, d / size, max_normal_force, fh2_nominal, torque_limits, time_limit)
    if result.max_scale is None or result.status != "optimal":
        return Resistance(d, result.max_scale, result.status, result.force, result.message)
    return Resistance(d, result.max_scale / size, "optimal", result.force)


def _unit_resistance(analysis, d, max_normal_force, fh2_nominal, torque_limits, time_limit) -> Resistance:
    """task_resistance for a task wrench scaled to a largest entry of 1 (so no load overflows)."""
    grasp = analysis.grasp
    fp, _, relative = analysis.particular_force(d)
    if relative > UNBALANCED_RTOL:
        return Resistance(d, 0.0, "unbalanceable", message=f"the task wrench has a part outside R(W) (relative "
                                                           f"{relative:.2e}): no contact force balances it")
    # any basis of the controllable internal forces spans the same program: the one orthonormal in f keeps its
    # columns of one size, where the metric's (contact stiffness over three decades, lifted contacts) made Clarabel
    # stop short of forces the check accepts (campaign seed 8297)
    B = analysis.bases["controllable_internal"]
    n, h1 = grasp.n, B.shape[1]
    lifted_dim = sum(grasp.contact_slices[i].friction.lifted_dim for i in grasp.friction.lifted)
    s_col = h1
    nx = h1 + 1 + lifted_dim
    F = np.zeros((n, nx))
    F[:, :h1] = B
    F[:, s_col] = fp
    rows = ConeRows(nx)
    add_friction_rows(rows, grasp, F, fh2_nominal, h1 + 1)
    normals = grasp.friction.normal_rows
    rows.add("nonneg", F[normals], max_normal_force - fh2_nominal[normals])
    if torque_limits is not None and grasp.z:
        T = grasp.J_act.T @ F
        t0 = grasp.J_act.T @ fh2_nominal
        rows.add("nonneg", T, torque_limits - t0)
        rows.add("nonneg", -T, torque_limits + t0)
    s_row = np.zeros((1, nx))
    s_row[0, s_col] = -1.0
    rows.add("nonneg", s_row, np.zeros(1))
    A, b, cones, _, _ = rows.assemble()
    q = np.zeros(nx)
    q[s_col] = -1.0
    form = plain_form(q, A, b, cones, formulation="resistance")
    deadline = time.perf_counter() + time_limit
    failure = ""
    for careful, fine in RETRIES:
        answer = solve_conic(form, max(deadline - time.perf_counter(), MIN_SOLVE_BUDGET), careful=careful, fine=fine)
        if answer.kind == "unbounded":
            return Resistance(d, None, "unbounded", message="nothing limits the load along this direction")
        if answer.kind == "infeasible":
            return Resistance(d, None, "infeasible", message="not even zero load fits the friction sets and limits "
                                                              "with fh2 at its nominal value")
        if answer.kind == "solved":
            scale = max(float(answer.x[s_col]), 0.0)
            f = F @ answer.x + fh2_nominal
            problem = _recheck(grasp, f, scale * d, max_normal_force, torque_limits)
            if not problem:
                return Resistance(d, scale, "optimal", force=f)
            failure = f"the resistance force failed its check: {problem}"
        else:
            failure = f"the solver failed: {answer.message}"
        if time.perf_counter() >= deadline:
            break
    return _unsolved(d, A, b, cones, s_col, max_normal_force, deadline - time.perf_counter(), failure)


def _unsolved(d, A, b, cones, s_col: int, max_normal_force: float, time_left: float, failure: str) -> Resistance:
    """A resistance program no attempt answered (``failure``: the last one's): infeasible when its elastic program at
    s = 0 proves it (the verdict a tolerance-bound certificate could not give), else solver_error."""
    violation = elastic_violation(A, b, cones, max(time_left, MIN_SOLVE_BUDGET), fixed=(s_col,))
    size = max(max_normal_force, float(np.max(np.abs(b))) if b.size else 0.0)
    if violation is not None and violation > ELASTIC_RTOL * size:
        return Resistance(d, None, "infeasible", message="not even zero load fits the friction sets and limits with "
                                                          f"fh2 at its nominal value (by {violation:.3g} at least)")
    return Resistance(d, None, "solver_error", message=failure)


def _recheck(grasp, f: np.ndarray, load: np.ndarray, max_normal_force: float, torque_limits) -> str:
    """'' when f holds the load within the cones and limits, relative to the force budget; else what fails."""
    size = max(float(np.abs(f).max()), max_normal_force)
    residual = grasp.W @ f + load
    wrench_ref = max(float(np.linalg.norm(load)), float(np.linalg.norm(grasp.W @ f)), max_normal_force)
    if np.linalg.norm(residual) > CHECK_RTOL * wrench_ref:
        return f"equilibrium residual {np.linalg.norm(residual) / wrench_ref:.2e}"
    margins = friction_margins(grasp, f)
    if margins.size and margins.min() < -CHECK_RTOL * size:
        return f"friction violated by {-margins.min():.2e} N"
    if np.max(f[grasp.friction.normal_rows]) > max_normal_force * (1 + CHECK_RTOL):
        return "normal force above max_normal_force"
    if torque_limits is not None and grasp.z:
        tau = grasp.J_act.T @ f
        if np.any(np.abs(tau) > torque_limits * (1 + CHECK_RTOL) + 1e-12):
            return "torque limit exceeded"
    return ""
