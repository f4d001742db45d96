"""Inscribed-pyramid friction cones as a QP, through qpsolvers (OSQP by default, any installed backend by name).

    minimize ½ x^T P x + q^T x   subject to   G x <= h,   A x = b

built from the same standard form as the exact problem with every round cone replaced by its inscribed
pyramid (see standard_form), so the answer also lies in the exact cone.
"""

from __future__ import annotations

import time
from dataclasses import replace
from functools import lru_cache

import numpy as np

from ..errors import SolverFailureError, SolverNotFoundError
from ..conic import solve_conic
from .clarabel_ import ClarabelBackend
from .problem import MIN_SOLVE_BUDGET, BackendResult, ForceProblem, SolverInfo, Status
from .standard_form import build_conic_form, choose_formulation, other_formulation


def _qpsolvers():
    """qpsolvers, imported on first use: it loads every installed QP backend (~0.15 s), which the default paths
    (Clarabel direct, exact cones and pyramids alike) never call."""
    import qpsolvers

    return qpsolvers


@lru_cache(maxsize=1)
def polish_option() -> str:
    """OSQP's name for solution polishing (1.x renamed it)."""
    try:
        import osqp
    except Exception:  # pragma: no cover - osqp missing: qpsolvers will not list it
        return "polish"
    return "polishing" if int(osqp.__version__.split(".")[0]) >= 1 else "polish"

#: Absolute feasibility/optimality tolerance passed to backends that take one (OSQP's eps_abs, eps_rel).
QP_TOLERANCE = 1e-9
#: The share of the request's time limit a QP backend may spend: a first-order method that has not converged by then
#: rarely does, and the retry (Clarabel on the same pyramids) needs the rest. Every backend that takes a time limit
#: gets one, so none can run past the request's budget.
QP_TIME_SHARE = 0.5
#: Each backend's own name for its time limit [s] (ECOS has none; it is a few-iteration interior-point method).
TIME_LIMIT_OPTION = {"osqp": "time_limit", "scs": "time_limit_secs", "highs": "time_limit", "clarabel": "time_limit"}


def available() -> list[str]:
    return sorted(_qpsolvers().available_solvers)


class QpsolversBackend:
    """The pyramid QP solved by one named qpsolvers backend."""

    cone_types = ("pyramid",)

    def __init__(self, solver: str = "osqp") -> None:
        if solver not in _qpsolvers().available_solvers:
            raise SolverNotFoundError(solver, available())
        self.name = solver

    def solve(self, problem: ForceProblem, formulation: str | None = None) -> BackendResult:
        # the reduced form is dense in y: with many contacts and many facets it grows as n^2 k, so large grasps
        # take the sparse full form, as the exact cones do
        form = build_conic_form(problem, formulation or choose_formulation(problem),
                                pyramid_edges=problem.options.pyramid_edges)
        A = form.A.to_scipy()
        zero = sum(dim for kind, dim in form.cones if kind == "zero")
        A_eq, b_eq = (A[:zero], form.b[:zero]) if zero else (None, None)
        G, h = (A[zero:], form.b[zero:]) if A.shape[0] > zero else (None, None)
        from scipy import sparse  # with qpsolvers: only when a QP backend is asked for

        P = sparse.csc_matrix(form.P_dense + 1e-12 * np.eye(form.P_dense.shape[0]))  # some backends need P > 0
        qp = _qpsolvers().Problem(P, form.q, G, h, A_eq, b_eq)
        kwargs: dict[str, object] = {}
        if self.name == "osqp":
            kwargs.update(eps_abs=QP_TOLERANCE, eps_rel=QP_TOLERANCE, max_iter=200000, raise_error=False,
                          **{polish_option(): True})
        elif self.name == "scs":
            kwargs.update(eps_abs=QP_TOLERANCE, eps_rel=QP_TOLERANCE)
        if self.name in TIME_LIMIT_OPTION:
            kwargs[TIME_LIMIT_OPTION[self.name]] = QP_TIME_SHARE * problem.options.time_limit
        t0 = time.perf_counter()
        try:
            solution = _qpsolvers().solve_problem(qp, solver=self.name, **kwargs)
        except Exception as exc:
            raise SolverFailureError(f"{self.name} failed: {exc}") from exc
        elapsed = time.perf_counter() - t0
        extras = solution.extras or {}
        iterations = None
        info_obj = extras.get("info") if isinstance(extras, dict) else None
        if info_obj is not None and hasattr(info_obj, "iter"):
            iterations = int(info_obj.iter)
        info = SolverInfo(name=self.name, iterations=iterations, solve_time=elapsed, build_time=form.build_time,
                          formulation=f"pyramid-{form.formulation}")
        if solution.found and solution.x is not None and np.all(np.isfinite(solution.x)):
            info.maximized_margin = form.margin(solution.x)
            return BackendResult(Status.OPTIMAL, form.force_map @ solution.x + form.force_offset, info)
        info.message = str(getattr(info_obj, "status", None) or f"{self.name} found no solution")
        # backends report infeasibility in their own words: let Clarabel certify it on the same QP, within what
        # is left of the time limit
        remaining = problem.options.time_limit - elapsed
        if remaining <= MIN_SOLVE_BUDGET:
            info.attempts.append("clarabel certificate: no time left")
            return BackendResult(Status.SOLVER_ERROR, None, info)
        answer = solve_conic(form, remaining)
        kind, message = answer.kind, answer.message
        info.attempts.append(f"clarabel certificate: {message}")
        if kind == "infeasible":
            return BackendResult(Status.INFEASIBLE, None, info)
        return BackendResult(Status.SOLVER_ERROR, None, info)


class ClarabelPyramidBackend:
    """Clarabel direct on the pyramid QP, with its KKT certificate: the retry after a failed QP backend (a retry on
    the exact cones would answer another problem: exact-cone forces can lie outside the requested pyramids)."""

    name = "clarabel"
    cone_types = ("pyramid",)

    def solve(self, problem: ForceProblem, formulation: str | None = None) -> BackendResult:
        return certified_pyramid(problem, formulation)


def certified_pyramid(problem: ForceProblem, formulation: str | None = None) -> BackendResult:
    """Clarabel on the pyramid QP in ``formulation`` (default: choose_formulation), with its KKT certificate (the
    reference a QP backend's optimum is checked against); the other formulation when the first one's certificate
    fails, and then the first once more with the fine regularization (conic.clarabel_.FINE_REGULARIZATION), within
    the time limit: the two formulations are different interior-point problems, and one may stop short of the
    certificate's gap where the other does not; where both stop short, a primal residual of 7e-7 left by the default
    regularization (campaign seed 307057: forces of 9,000 N for a 0.17 N minimum normal force) is certified finely
    regularized."""
    start = time.perf_counter()
    first = formulation or choose_formulation(problem)
    result = _clarabel_pyramid(problem, first)
    for attempt, fine in ((other_formulation(first), False), (first, True)):
        remaining = problem.options.time_limit - (time.perf_counter() - start)
        if result.status in (Status.OPTIMAL, Status.INFEASIBLE) or remaining < MIN_SOLVE_BUDGET:
            return result
        result = _clarabel_pyramid(replace(problem, options=replace(problem.options, time_limit=remaining)), attempt,
                                   fine)
    return result


def _clarabel_pyramid(problem: ForceProblem, formulation: str, fine: bool = False) -> BackendResult:
    return ClarabelBackend().solve(problem, formulation, pyramid_edges=problem.options.pyramid_edges, fine=fine)
