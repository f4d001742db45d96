"""An independent cvxpy statement of the force optimization, written from DESIGN.md for the tests.

It shares nothing with solver/optimize: friction sets are written from the contact-model definitions in the
world frame (line and plane contacts as sums of end-point / corner forces), and "fh2 held at its nominal value"
is written as C (f - fh2_nom) in R(W^T) + R(J) (f - fh2_nom C-orthogonal to Gamma_h2 = N([W; J^T]), C the
metric: I by default, the contact compliance otherwise), as Gamma^T C (f - fh2_nom) = 0 with Gamma scipy's orthonormal
null space of [W; J^T] (and, where cvxpy's solvers cannot finish that, with free multipliers: C (f - fh2_nom) =
W^T a + J b), so no basis of the analysis is used.
"""

from __future__ import annotations

import functools
import math
import warnings

import cvxpy as cp
import numpy as np
import scipy.linalg

from graspforce.solver.contacts import ContactModel


#: Clarabel's tolerances (gap and feasibility) for the statement, and for its one retry when those end inaccurate.
TOLERANCE, RETRY_TOLERANCE = 1e-10, 1e-9


def _cone(F, normal, mu):
    """Constraints that world-frame force F (cvxpy 3-vector) lies in the Coulomb cone of axis ``normal``."""
    fn = normal @ F
    tangential = F - fn * normal
    return fn, cp.norm(tangential), mu


def friction_constraints(grasp, f):
    """(constraints, margins) keeping the cvxpy n-vector expression ``f`` in every contact's friction set, written
    from the contact-model definitions in the world frame; margins: expressions (one per elementary cone) that the
    max_margin objective bounds from below."""
    cons, margins = [], []
    for c, s in zip(grasp.contacts, grasp.contact_slices):
        fi = f[s.start:s.stop]
        n_, t1, t2 = c.normal, c.t1, c.t2
        if c.model is ContactModel.POINT_FRICTIONLESS:
            margins.append(fi[0])
            cons.append(fi[0] >= 0)
        elif c.model is ContactModel.POINT_FRICTION:
            cons.append(cp.norm(fi[1:3]) <= c.mu * fi[0])
            margins.append((c.mu * fi[0] - cp.norm(fi[1:3])) / math.sqrt(1 + c.mu ** 2))
        elif c.model is ContactModel.SOFT_FINGER:
            cons.append(cp.norm(cp.hstack([fi[1] / c.mu, fi[2] / c.mu, fi[3] / c.torsion])) <= fi[0])
            equivalent = cp.hstack([fi[1], fi[2], c.mu / c.torsion * fi[3]])
            margins.append((c.mu * fi[0] - cp.norm(equivalent)) / math.sqrt(1 + c.mu ** 2))
        elif c.model is ContactModel.SOFT_ROLLING:  # MuJoCo's condim-6 elliptic cone; the contact's length is rho
            rho = c.length
            cons.append(cp.norm(cp.hstack([fi[1] / c.mu, fi[2] / c.mu, fi[3] / c.torsion, fi[4] / rho,
                                           fi[5] / rho])) <= fi[0])
            equivalent = cp.hstack([fi[1], fi[2], c.mu / c.torsion * fi[3], c.mu / rho * fi[4], c.mu / rho * fi[5]])
            margins.append((c.mu * fi[0] - cp.norm(equivalent)) / math.sqrt(1 + c.mu ** 2))
        else:
            if c.model is ContactModel.LINE:
                offsets = [sgn * 0.5 * c.length * t1 for sgn in (1, -1)]
                moment_axes = [n_, t2]
            else:
                a_, b_ = c.half_extents
                offsets = [sa * a_ * t1 + sb * b_ * t2 for sa in (1, -1) for sb in (1, -1)]
                moment_axes = [n_, t1, t2]
            forces = [cp.Variable(3) for _ in offsets]
            total = sum(forces)
            torque = sum(cp.hstack([r[1] * F[2] - r[2] * F[1], r[2] * F[0] - r[0] * F[2], r[0] * F[1] - r[1] * F[0]])
                         for r, F in zip(offsets, forces))
            cons += [fi[0] == n_ @ total, fi[1] == t1 @ total, fi[2] == t2 @ total]
            # each moment row divided by the lever: Clarabel's equality tolerance is absolute, and the moments of
            # forces of 0.01 N about levers of 0.01 m, taken as they are, slipped by 2.5e-6 of themselves and
            # raised the corner margins by 1e-5 (campaign seed 279994)
            lever = max(float(np.linalg.norm(r)) for r in offsets)
            cons += [fi[3 + k] / lever == (e @ torque) / lever for k, e in enumerate(moment_axes)]
            for F in forces:
                fn, tangential, mu = _cone(F, n_, c.mu)
                cons.append(tangential <= mu * fn)
                margins.append((mu * fn - tangential) / math.sqrt(1 + mu ** 2))
    return cons, margins


def _metric_diagonal(n: int, compliance) -> np.ndarray:
    """The metric C's diagonal (n,): the compliance, or I, divided by its largest entry. The condition
    C (f - f0) in R(W^T) + R(J) is the same for any positive multiple of C: compliances of 1e-5 to 1e-2 m/N taken as
    they are left cvxpy's solvers 1e-4 off that subspace and below the true optimum."""
    C = np.ones(n) if compliance is None else np.asarray(compliance, dtype=float)
    return C / np.max(C)


def _fh2_held(grasp, C: np.ndarray, deviation, multipliers: bool = False) -> list:
    """C (f - fh2_nom) in R(W^T) + R(J), written as Gamma^T C (f - fh2_nom) = 0 with Gamma an orthonormal basis of
    N([W; J^T]) (scipy.linalg.null_space, its own rank rule): the same set as free multipliers a, b with
    C (f - fh2_nom) = W^T a + J b (``multipliers``), but rows of unit scale. Those multipliers, beside forces of
    0.01 N and a compliance metric spanning 1e3, left cvxpy's Clarabel 5e-8 off the condition and 1.3e-5 below the
    optimum (campaign seed 279994)."""
    if multipliers:
        span = grasp.W.T @ cp.Variable(6) + (grasp.J_act @ cp.Variable(grasp.z) if grasp.z else 0)
        return [cp.multiply(C, deviation) == span]
    gamma = scipy.linalg.null_space(np.vstack((grasp.W, grasp.J_act.T)) if grasp.z else grasp.W)
    return [gamma.T @ cp.multiply(C, deviation) == 0] if gamma.shape[1] else []


def reference_solve(grasp, wrench, *, objective="min_torque", min_normal=0.0, max_normal=None, torque_limits=None,
                    fh2_nominal=None, solver="CLARABEL", compliance=None, hold_fh2=True,
                    min_margin=0.0, objective_scale=1.0, strict=False):
    """(status, objective value, f) of the optimization for a geometric ``grasp``; ``compliance`` (n,) the
    diagonal of the metric C (default I); ``hold_fh2=False`` drops the fh2 condition (any balancing force);
    ``objective_scale`` divides the quadratic objectives (the caller's choice of units; the value returned is not
    divided); ``strict`` keeps cvxpy's "optimal_inaccurate" (otherwise read as optimal).

    Where the solvers cannot finish the statement of unit rows (thin feasible sets: max_margin's least-squares stage),
    the statement with free multipliers for the fh2 condition gives the verdict, where it finishes."""
    statement = functools.partial(_solved_statement, grasp, wrench, objective, min_normal, max_normal, torque_limits,
                                  fh2_nominal, solver, compliance, hold_fh2, min_margin, objective_scale, strict)
    verdict = statement(multipliers=False)
    if verdict[0] != "optimal_inaccurate" or not hold_fh2:
        return verdict
    second = statement(multipliers=True)
    return verdict if second[0] == "optimal_inaccurate" else second


def _solved_statement(grasp, wrench, objective, min_normal, max_normal, torque_limits, fh2_nominal, solver, compliance,
                      hold_fh2, min_margin, objective_scale, strict, multipliers):
    """reference_solve's verdict on one statement of the fh2 condition (_fh2_held)."""
    n = grasp.n
    J = grasp.J_act  # the actuated Jacobian (J itself without couplings)
    C = _metric_diagonal(n, compliance)
    f = cp.Variable(n)
    nominal = np.zeros(n) if fh2_nominal is None else fh2_nominal
    cons = [grasp.W @ f + wrench == 0]
    if hold_fh2:
        cons += _fh2_held(grasp, C, f - nominal, multipliers)
    t = cp.Variable()
    friction, margins = friction_constraints(grasp, f)
    cons += friction
    for s in grasp.contact_slices:
        fi = f[s.start:s.stop]
        if min_normal > 0:
            cons.append(fi[0] >= min_normal)
        if max_normal is not None:
            cons.append(fi[0] <= max_normal)
    tau = J.T @ f
    if torque_limits is not None:
        cons.append(cp.abs(tau) <= np.asarray(torque_limits))
    if objective == "min_torque":
        goal = cp.Minimize(cp.sum_squares(tau) / objective_scale)
    elif objective == "min_force":
        goal = cp.Minimize(cp.sum_squares(f) / objective_scale)
    else:
        cons += [mg >= t for mg in margins] + [t >= min_margin]
        goal = cp.Maximize(t)
    if min_margin > 0 and objective != "max_margin":
        cons += [mg >= min_margin for mg in margins]
    problem = cp.Problem(goal, cons)
    kwargs = dict.fromkeys(("tol_gap_abs", "tol_gap_rel", "tol_feas"), TOLERANCE) if solver == "CLARABEL" else {}
    try:
        problem.solve(solver=solver, **kwargs)
        # the iteration limit, with no verdict (seen: Clarabel diverging to 1e117 on an infeasible grasp with a
        # normal-force cap, campaign seed 212685): the other interior-point code's verdict
        stopped = problem.status == "user_limit" and solver != "ECOS"
    except cp.error.SolverError:  # out of Clarabel's reach on extreme scales: ECOS, another interior-point code
        stopped = True
    # Clarabel could not finish (thin feasible sets: max_margin's least-squares stage): ECOS's verdict where it
    # finishes, else none
    inaccurate = not stopped and problem.status == "optimal_inaccurate" and strict and solver != "ECOS"
    if inaccurate and solver == "CLARABEL":
        # 1e-10 can lie at the edge of double precision (campaign seeds 280615, 280675: the rows of unit scale reach
        # 1e-9 and not 1e-10); 1e-9 is still a thousandth of what the campaign compares
        problem.solve(solver=solver, **dict.fromkeys(kwargs, RETRY_TOLERANCE))
        inaccurate = problem.status != "optimal"
    if stopped or inaccurate:
        problem.solve(solver="ECOS", abstol=1e-10, reltol=1e-10, feastol=1e-10, max_iters=500)
        if inaccurate and problem.status != "optimal":
            return "optimal_inaccurate", None, None
    status = {"optimal": "optimal", "optimal_inaccurate": "optimal_inaccurate" if strict else "optimal",
              "infeasible": "infeasible", "infeasible_inaccurate": "infeasible"}.get(problem.status, problem.status)
    value = None if problem.value is None else float(problem.value)
    if value is not None and objective != "max_margin":
        value *= objective_scale
    return status, value, f.value


def violation_at(grasp, wrench, f, *, fh2_nominal=None, compliance=None, hold_fh2=True, min_normal=0.0,
                 max_normal=None, torque_limits=None, min_margin=0.0, objective=None, objective_scale=1.0,
                 solver=None, strict=False) -> float:
    """The largest violation of the statement's constraints at the force ``f`` (n,), relative to its largest
    component (0 where every constraint holds): equilibrium, the fh2 condition (C (f - fh2_nom) in R(W^T) + R(J),
    by a least-squares projection), the normal-force bounds, the torque limits and every friction set (the best
    smallest margin over the liftings of line and plane contacts at f, an SOCP of the corner forces alone, on f
    divided by its size, or the load's where that is larger). A point this finds feasible with a lower objective
    than a reference optimum proves that optimum short. Infinite where that SOCP does not finish (seen at forces of
    1e-16 N, and at a plane contact's force on its friction set's edge): then nothing is proved. It takes
    reference_solve's keywords; those of the objective and the solver do not enter."""
    f = np.asarray(f, dtype=float)
    size = max(float(np.max(np.abs(f))), float(np.max(np.abs(wrench))), 1e-300)
    J = grasp.J_act
    violations = [float(np.max(np.abs(grasp.W @ f + wrench))) / size]
    if hold_fh2:
        C = _metric_diagonal(grasp.n, compliance)
        target = C * (f - (np.zeros(grasp.n) if fh2_nominal is None else fh2_nominal))
        span = np.hstack((grasp.W.T, J)) if grasp.z else grasp.W.T
        coefficients = np.linalg.lstsq(span, target, rcond=None)[0]
        violations.append(float(np.max(np.abs(target - span @ coefficients))) / size)
    for s in grasp.contact_slices:
        if min_normal > 0:
            violations.append((min_normal - f[s.start]) / size)
        if max_normal is not None:
            violations.append((f[s.start] - max_normal) / size)
    if torque_limits is not None:
        violations.append(float(np.max(np.abs(J.T @ f) - np.asarray(torque_limits))) / size)
    cons, margins = friction_constraints(grasp, cp.Constant(f / size))
    # a point contact's cone at a fixed force is a constant constraint, which cvxpy judges exactly (a force on the
    # cone's surface can fail it by rounding): its margin, bounding t, measures it instead
    cons = [c for c in cons if c.variables()]
    t = cp.Variable()
    problem = cp.Problem(cp.Maximize(t), cons + [m >= t for m in margins])
    # Clarabel tight, else at its default tolerances, else ECOS: margins of 4e-8 of the forces (campaign seed 294541:
    # forces of 1.7e6 N held at a minimum margin of 0.077 N) leave Clarabel inaccurate at both
    attempts = (("CLARABEL", dict.fromkeys(("tol_gap_abs", "tol_gap_rel", "tol_feas"), TOLERANCE)), ("CLARABEL", {}),
                ("ECOS", {}))
    for solver, tolerances in attempts:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an inaccurate solve is taken again by the next attempt
            try:
                problem.solve(solver=solver, **tolerances)
            except cp.error.SolverError:
                continue
        if problem.status == "optimal":
            break
    else:
        return float("inf")
    violations.append(max(min_margin / size - float(t.value), 0.0) if min_margin > 0 else -float(t.value))
    return max(0.0, *violations)
