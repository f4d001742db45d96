"""Independent statements of the quality measures for the tests: cvxpy programs on f itself (friction sets from
tests/reference_socp.py, written in the world frame) and a plain scipy ConvexHull with default options."""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np
from scipy.spatial import ConvexHull

from tests.reference_socp import friction_constraints

TOLERANCES = {"tol_gap_abs": 1e-10, "tol_gap_rel": 1e-10, "tol_feas": 1e-10}


def _solve(problem: cp.Problem) -> None:
    """Clarabel at tight tolerances; ECOS when Clarabel cannot finish (a second, unrelated interior-point code)."""
    try:
        with warnings.catch_warnings():  # cvxpy warns of an inaccurate solution: that is the ECOS case below
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver="CLARABEL", **TOLERANCES)
        if problem.status not in ("optimal_inaccurate",):
            return
    except cp.error.SolverError:
        pass
    problem.solve(solver="ECOS", abstol=1e-10, reltol=1e-10, feastol=1e-10, max_iters=500)


def reference_closure_margin(grasp) -> float | None:
    """max t: W f = 0, sum fn = 1, f_c - t e_c in F_c."""
    f, t = cp.Variable(grasp.n), cp.Variable()
    normals = np.array([s.start for s in grasp.contact_slices])
    e = np.zeros(grasp.n)
    e[normals] = 1.0
    cons, _ = friction_constraints(grasp, f - t * e)
    cons += [grasp.W @ f == 0, cp.sum(f[normals]) == 1]
    problem = cp.Problem(cp.Maximize(t), cons)
    _solve(problem)
    return float(t.value) if problem.status in ("optimal", "optimal_inaccurate") else None


def reference_task_resistance(grasp, d, *, max_normal_force=1.0, torque_limits=None, fh2_nominal=None,
                              compliance=None) -> tuple[str, float | None, np.ndarray | None]:
    """max s: W f + s d = 0, cones, fn <= max, |J_S^T f| <= limits, C (f - fh2_nom) in R(W^T) + R(J_S) (fh2 held)."""
    n, z = grasp.n, grasp.z
    J = grasp.J_act
    C = np.ones(n) if compliance is None else compliance / np.max(compliance)  # see reference_socp.reference_solve
    f, s = cp.Variable(n), cp.Variable()
    a = cp.Variable(6)
    b = cp.Variable(z) if z else None
    nominal = np.zeros(n) if fh2_nominal is None else fh2_nominal
    cons, _ = friction_constraints(grasp, f)
    normals = np.array([sl.start for sl in grasp.contact_slices])
    cons += [grasp.W @ f + s * np.asarray(d) == 0, s >= 0, f[normals] <= max_normal_force,
             cp.multiply(C, f - nominal) == grasp.W.T @ a + (J @ b if z else 0)]
    if torque_limits is not None:
        cons.append(cp.abs(J.T @ f) <= np.asarray(torque_limits))
    problem = cp.Problem(cp.Maximize(s), cons)
    _solve(problem)
    status = {"optimal": "optimal", "optimal_inaccurate": "optimal", "infeasible": "infeasible",
              "unbounded": "unbounded"}.get(problem.status, problem.status)
    return status, (float(s.value) if status == "optimal" else None), (f.value if status == "optimal" else None)


def reference_hull(points: np.ndarray) -> tuple[float, float]:
    """(epsilon, volume) from scipy's ConvexHull with its default options; points (N, 6). With the origin outside,
    epsilon is minus the distance from the origin to the hull (a cvxpy QP over convex combinations)."""
    hull = ConvexHull(points)
    epsilon = float(np.min(-hull.equations[:, -1]))
    if epsilon < 0:
        epsilon = -reference_distance(points)
    return epsilon, float(hull.volume)


def reference_distance(points: np.ndarray) -> float:
    """The distance from the origin to conv(points (N, 6)): a cvxpy QP over convex combinations, no hull needed."""
    weights = cp.Variable(points.shape[0])
    problem = cp.Problem(cp.Minimize(cp.norm(points.T @ weights)), [weights >= 0, cp.sum(weights) == 1])
    _solve(problem)
    return float(problem.value)


def reference_primitives(grasp, rho: float, edges: int) -> np.ndarray:
    """(N, 6) primitive wrenches written from the contacts' world geometry: unit-normal-force edges of each friction
    cone at every point where the contact model puts a hard finger, plus the soft finger's +-gamma torsion."""
    origin = grasp.origin
    out = []

    def wrench(point, force, moment=np.zeros(3)):
        return np.concatenate((force, (np.cross(point - origin, force) + moment) / rho))

    theta = 2 * np.pi * np.arange(edges) / edges
    for c in grasp.contacts:
        n, t1, t2, p = c.normal, c.t1, c.t2, c.position
        ring = [n + c.mu * (np.cos(a) * t1 + np.sin(a) * t2) for a in theta]
        model = c.model.value
        if model == "point_frictionless":
            out.append(wrench(p, n))
        elif model == "point_friction":
            out += [wrench(p, g) for g in ring]
        elif model == "soft_finger":
            out += [wrench(p, g) for g in ring] + [wrench(p, n, sign * c.torsion * n) for sign in (1, -1)]
        else:
            corners = ([p + sg * 0.5 * c.length * t1 for sg in (1, -1)] if model == "line" else
                       [p + sa * c.half_extents[0] * t1 + sb * c.half_extents[1] * t2 for sa in (1, -1) for sb in (1, -1)])
            out += [wrench(q, g) for q in corners for g in ring]
    return np.array(out)
