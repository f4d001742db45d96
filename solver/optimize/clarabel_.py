"""Clarabel, called directly on the conic standard form (the default for exact friction cones)."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from functools import lru_cache

import clarabel
import numpy as np

from ..errors import SolverFailureError
from .problem import BackendResult, ForceProblem, SolverInfo, Status
from .standard_form import ConicForm, build_conic_form

_CONES = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT, "soc": clarabel.SecondOrderConeT}
_SOLVED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
_INFEASIBLE = {clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible}
_UNBOUNDED = {clarabel.SolverStatus.DualInfeasible, clarabel.SolverStatus.AlmostDualInfeasible}

#: Interior-point tolerances: tighter than Clarabel's defaults so that the verification (1e-7) has room.
TOL_GAP = 1e-9
TOL_FEAS = 1e-9


@lru_cache(maxsize=16)
def _settings(time_limit: float, equilibrate: bool = True) -> clarabel.DefaultSettings:
    """Settings per time limit, built once (Clarabel only reads them when a solver is constructed).

    Equilibration is skipped for forms that are of order one by construction (ConicForm.well_scaled): it costs
    a third of the solve time there (Fig. 2: 42 -> 30 us, 9 -> 6 iterations) and changes nothing else.
    """
    settings = clarabel.DefaultSettings()
    settings.equilibrate_enable = equilibrate
    settings.verbose = False
    settings.time_limit = float(time_limit)
    settings.tol_gap_abs = TOL_GAP
    settings.tol_gap_rel = TOL_GAP
    settings.tol_feas = TOL_FEAS
    settings.presolve_enable = False  # no redundant rows by construction; presolve would also forbid updates
    settings.input_sparse_dropzeros = False  # keep the dense pattern of reduced forms (see csc.dense_pattern_csc)
    return settings


#: Solvers kept per thread for reuse on grasps of the same structure (Clarabel objects are not thread-safe).
SOLVER_CACHE_SIZE = 32
_local = threading.local()


def _cached_solver(form: ConicForm, cones, settings, time_limit: float):
    """A Clarabel solver for ``form``: updated in place when this thread has one of the same structure.

    Only forms solved without equilibration are reused: their answer is a function of the data alone, bit for bit,
    whatever the solver solved before (the KKT system is factored anew and the initial point computed from the new
    data). With equilibration Clarabel keeps the scaling of the problem it was built for, so an updated solver takes
    other iterates than a new one and the answer would depend on the request before: those get a new solver.
    """
    key = form.structure_key
    if key is None or not form.well_scaled:
        return clarabel.DefaultSolver(form.P, form.q, form.A, form.b, cones, settings)
    cache = getattr(_local, "solvers", None)
    if cache is None:
        cache = _local.solvers = OrderedDict()
    key = key + (time_limit, form.well_scaled)
    solver = cache.get(key)
    if solver is not None:
        solver.update(P=form.P.data, q=form.q, A=form.A.data, b=form.b)
        cache.move_to_end(key)
        return solver
    solver = clarabel.DefaultSolver(form.P, form.q, form.A, form.b, cones, settings)
    cache[key] = solver
    if len(cache) > SOLVER_CACHE_SIZE:
        cache.popitem(last=False)
    return solver


def solve_conic(form: ConicForm, time_limit: float) -> tuple[str, np.ndarray | None, int, float, str]:
    """Solve a :class:`ConicForm` with Clarabel: (kind, x or None, iterations, solve time [s], message), kind one of
    solved | infeasible | unbounded | error."""
    cones = [_CONES[kind](dim) for kind, dim in form.cones]
    settings = _settings(time_limit, not form.well_scaled)
    try:
        try:
            solver = _cached_solver(form, cones, settings, time_limit)
        except (TypeError, AttributeError):  # a binding that wants real scipy matrices
            solver = clarabel.DefaultSolver(form.P.to_scipy(), form.q, form.A.to_scipy(), form.b, cones, settings)
        solution = solver.solve()
    except BaseException as exc:  # Clarabel raises PanicException (a BaseException) on bad data
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise SolverFailureError(f"clarabel failed: {exc}") from exc
    status = solution.status
    x = np.asarray(solution.x, dtype=float) if status in _SOLVED else None
    if status in _SOLVED:
        kind = "solved"
    elif status in _INFEASIBLE:
        kind = "infeasible"
    elif status in _UNBOUNDED:
        kind = "unbounded"
    else:
        kind = "error"
    return kind, x, int(solution.iterations), float(solution.solve_time), str(status)


class ClarabelBackend:
    """Exact friction cones (SOCP) through Clarabel's own API, reduced or full formulation."""

    name = "clarabel"
    cone_types = ("exact",)

    def solve(self, problem: ForceProblem, formulation: str | None = None) -> BackendResult:
        form = build_conic_form(problem, formulation)
        t0 = time.perf_counter()
        kind, x, iterations, solve_time, message = solve_conic(form, problem.options.time_limit)
        info = SolverInfo(name=self.name, iterations=iterations, solve_time=solve_time or time.perf_counter() - t0,
                          build_time=form.build_time, formulation=form.formulation, message=message)
        if kind == "solved":
            return BackendResult(Status.OPTIMAL, form.force_map @ x + form.force_offset, info)
        if kind == "infeasible":
            return BackendResult(Status.INFEASIBLE, None, info)
        return BackendResult(Status.SOLVER_ERROR, None, info)
