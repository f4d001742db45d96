"""The force optimization written directly in cvxpy, on f itself: any cvxpy conic solver can run it.

    minimize    objective(f)
    subject to  W f + w = 0                       (rank W independent rows)
                Q_h2^T R (f - fh2_nom) = 0         (fh2 held: Gamma_h2 ⊥ the other three subspaces in the metric C = R^2)
                f_i = L_i g_i, g in its cones      (cp.SOC per elementary cone)
                normal-force bounds, |J^T f| <= limits

It uses W, J and a basis of Gamma_h2 = N([W; J^T]) only, not the reduced parametrization f = fp + B y the
Clarabel backend solves. (The tests' independent reference is a separate statement, tests/reference_socp.py.)
cvxpy and its solvers come with the `solvers` extra; without it this backend lists no solver.
"""

from __future__ import annotations

import time

import numpy as np

from ..contacts import ConeKind
from ..errors import SolverFailureError, SolverNotFoundError
from .problem import BackendResult, ForceProblem, Objective, SolverInfo, Status


#: The solver `solver: "cvxpy"` runs, the first one installed: each gets the request's tolerances and time limit.
DEFAULT_ORDER = ("CLARABEL", "ECOS", "SCS")


def available() -> bool:
    """cvxpy is installed (the `solvers` extra)."""
    import importlib.util

    return importlib.util.find_spec("cvxpy") is not None


def installed() -> list[str]:
    try:
        import cvxpy as cp
    except ImportError:  # the `solvers` extra is not installed
        return []

    return sorted(s.lower() for s in cp.installed_solvers() if s in {"CLARABEL", "ECOS", "SCS", "MOSEK", "GUROBI", "CVXOPT"})


def build_cvxpy_problem(problem: ForceProblem):
    """(cvxpy.Problem, f variable, margin variable or None)."""
    import cvxpy as cp

    analysis, options = problem.analysis, problem.options
    grasp = analysis.grasp
    n = grasp.n
    f = cp.Variable(n)
    constraints = []
    U = analysis.range_W_left
    if U.shape[1]:
        W_rows = U.T @ (analysis.wrench_scale[:, None] * grasp.W)
        constraints.append(W_rows @ f == -(U.T @ (analysis.wrench_scale * problem.wrench)))
    Q_h2 = analysis.metric_bases["uncontrollable_internal"]
    if Q_h2.shape[1]:
        M = Q_h2.T * analysis.metric_sqrt[None, :]
        constraints.append(M @ f == M @ problem.fh2_nominal)
    t = cp.Variable() if options.objective is Objective.MAX_MARGIN else None
    if t is not None:
        constraints.append(t >= options.min_friction_margin)  # a best margin below it means infeasible cones
    for s in grasp.contact_slices:
        fs = s.friction
        f_i = f[s.start:s.stop]
        if fs.is_lifted:
            g = cp.Variable(fs.lifted_dim)
            constraints.append(fs.lifting @ g == f_i)
        else:
            g = f_i
        offset = 0
        for cone in fs.cones:
            gi = g[offset:offset + cone.dim]
            offset += cone.dim
            slack = cone.margin_scale() * (options.min_friction_margin if t is None else t)
            if cone.kind is ConeKind.NONNEGATIVE:
                constraints.append(gi[0] >= slack)
            else:
                scale = cone.soc_scale()
                constraints.append(cp.SOC(scale[0] * gi[0] - slack, cp.multiply(scale[1:], gi[1:])))
    normals = [s.start for s in grasp.contact_slices]
    if options.min_normal_force > 0:
        constraints.append(f[normals] >= options.min_normal_force)
    if options.max_normal_force is not None:
        constraints.append(f[normals] <= options.max_normal_force)
    tau = grasp.J_act.T @ f  # actuator forces (joint torques without couplings)
    if options.torque_limits is not None and grasp.z:
        constraints.append(cp.abs(tau) <= np.asarray(options.torque_limits, dtype=float))
    if options.objective is Objective.MIN_TORQUE:
        objective = cp.Minimize(cp.sum_squares(tau)) if grasp.z else cp.Minimize(0)
    elif options.objective is Objective.MIN_FORCE:
        objective = cp.Minimize(cp.sum_squares(f))
    else:
        objective = cp.Maximize(t)
    return cp.Problem(objective, constraints), f, t


class CvxpyBackend:
    """The cvxpy formulation above, solved by a named cvxpy solver (default: cvxpy's own choice)."""

    cone_types = ("exact",)

    def __init__(self, solver: str | None = None) -> None:
        names = installed()
        if solver is not None and solver.lower() not in names:
            raise SolverNotFoundError(solver, ["cvxpy"] + names)
        self.solver = None if solver is None else solver.upper()
        self.name = "cvxpy" if solver is None else solver.lower()

    def solve(self, problem: ForceProblem, formulation: str | None = None) -> BackendResult:
        import cvxpy as cp

        t0 = time.perf_counter()
        cvx_problem, f, margin = build_cvxpy_problem(problem)
        build = time.perf_counter() - t0
        kwargs: dict[str, object] = {}
        solver = self.solver or next((s for s in DEFAULT_ORDER if s.lower() in installed()), None)
        if solver == "SCS":
            kwargs.update(eps_abs=1e-9, eps_rel=1e-9, max_iters=200000, time_limit_secs=problem.options.time_limit)
        elif solver == "CLARABEL":
            kwargs.update(tol_gap_abs=1e-9, tol_gap_rel=1e-9, tol_feas=1e-9, time_limit=problem.options.time_limit)
        elif solver == "ECOS":  # ECOS has no time limit; its iterations are bounded
            kwargs.update(abstol=1e-9, reltol=1e-9, feastol=1e-9, max_iters=200)
        t1 = time.perf_counter()
        try:
            cvx_problem.solve(solver=solver, **kwargs)
        except cp.error.SolverError as exc:
            return BackendResult(Status.SOLVER_ERROR, None, SolverInfo(name=self.name, message=str(exc), build_time=build))
        except Exception as exc:
            raise SolverFailureError(f"cvxpy/{self.name} failed: {exc}") from exc
        stats = cvx_problem.solver_stats
        info = SolverInfo(name=self.name if self.solver else f"cvxpy-{stats.solver_name.lower()}",
                          iterations=stats.num_iters, solve_time=stats.solve_time or (time.perf_counter() - t1),
                          build_time=build, formulation="cvxpy", message=str(cvx_problem.status))
        if cvx_problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and f.value is not None:
            if margin is not None and margin.value is not None:
                info.maximized_margin = float(margin.value)
            return BackendResult(Status.OPTIMAL, np.asarray(f.value, dtype=float), info)
        if cvx_problem.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            return BackendResult(Status.INFEASIBLE, None, info)
        return BackendResult(Status.SOLVER_ERROR, None, info)
