"""Clarabel, called directly on the conic standard form (the default for exact friction cones)."""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass
from functools import lru_cache

import clarabel
import numpy as np

from ..errors import SolverFailureError
from ..linalg import abs_max, amax, amin
from .problem import BackendResult, ForceProblem, SolverInfo, Status
from .standard_form import ConicForm, build_conic_form

_CONES = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT, "soc": clarabel.SecondOrderConeT}
_SOLVED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
_INFEASIBLE = {clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible}
_UNBOUNDED = {clarabel.SolverStatus.DualInfeasible, clarabel.SolverStatus.AlmostDualInfeasible}

#: Interior-point tolerances: tighter than Clarabel's defaults so that the verification (1e-7) has room.
TOL_GAP = 1e-11
TOL_FEAS = 1e-11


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


@lru_cache(maxsize=256)
def _clarabel_cones(cones: tuple[tuple[str, int], ...]) -> tuple:
    """Clarabel's cone objects for a form's (kind, dim) list (about 10 us each to create; forms of one structure
    share them, and Clarabel only reads them when it builds a solver)."""
    return tuple(_CONES[kind](dim) for kind, dim in cones)


def _new_solver(form: ConicForm, settings):
    return clarabel.DefaultSolver(form.P, form.q, form.A, form.b, list(_clarabel_cones(tuple(form.cones))), settings)


def _cached_solver(form: ConicForm, settings, time_limit: float):
    """A Clarabel solver for ``form``: updated in place when this thread has one of the same structure.

    Only forms solved without equilibration are reused: their answer is a function of the data alone, bit for bit,
    whatever the solver solved before (the KKT system is factored anew and the initial point computed from the new
    data). With equilibration Clarabel keeps the scaling of the problem it was built for, so an updated solver takes
    other iterates than a new one and the answer would depend on the request before: those get a new solver.
    """
    key = form.structure_key
    if key is None or not form.well_scaled:
        return _new_solver(form, settings)
    cache = getattr(_local, "solvers", None)
    if cache is None:
        cache = _local.solvers = OrderedDict()
    key = key + (time_limit, form.well_scaled)
    solver = cache.get(key)
    if solver is not None:
        solver.update(P=form.P.data, q=form.q, A=form.A.data, b=form.b)
        cache.move_to_end(key)
        return solver
    solver = _new_solver(form, settings)
    cache[key] = solver
    if len(cache) > SOLVER_CACHE_SIZE:
        cache.popitem(last=False)
    return solver


@dataclass
class ConicResult:
    """What Clarabel returned: kind (solved | infeasible | unbounded | error), the primal x, slack s and dual z
    (None unless solved), iterations, solve time [s] and Clarabel's status text."""

    kind: str
    x: np.ndarray | None
    s: np.ndarray | None
    z: np.ndarray | None
    iterations: int
    solve_time: float
    message: str


def solve_conic_result(form: ConicForm, time_limit: float) -> ConicResult:
    """Solve a :class:`ConicForm` with Clarabel, keeping the duals (for :func:`certificate`)."""
    settings = _settings(time_limit, not form.well_scaled)
    try:
        try:
            solver = _cached_solver(form, settings, time_limit)
        except (TypeError, AttributeError):  # a binding that wants real scipy matrices
            solver = clarabel.DefaultSolver(form.P.to_scipy(), form.q, form.A.to_scipy(), form.b,
                                            list(_clarabel_cones(tuple(form.cones))), settings)
        solution = solver.solve()
    except BaseException as exc:  # Clarabel raises PanicException (a BaseException) on bad data
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise SolverFailureError(f"clarabel failed: {exc}") from exc
    status = solution.status
    solved = status in _SOLVED
    if solved:
        kind = "solved"
    elif status in _INFEASIBLE:
        kind = "infeasible"
    elif status in _UNBOUNDED:
        kind = "unbounded"
    else:
        kind = "error"
    # an unfinished solve (numerical trouble near the tight tolerances) still returns its last iterate: the
    # certificate, not the status, decides whether it is optimal
    unfinished = kind == "error" and status not in (clarabel.SolverStatus.Unsolved,)
    vector = (lambda v: np.asarray(v, dtype=float)) if solved or unfinished else (lambda v: None)
    return ConicResult(kind, vector(solution.x), vector(solution.s), vector(solution.z), int(solution.iterations),
                       float(solution.solve_time), str(status))


def solve_conic(form: ConicForm, time_limit: float) -> tuple[str, np.ndarray | None, int, float, str]:
    """Solve a :class:`ConicForm` with Clarabel: (kind, x or None, iterations, solve time [s], message), kind one of
    solved | infeasible | unbounded | error."""
    r = solve_conic_result(form, time_limit)
    return r.kind, r.x, r.iterations, r.solve_time, r.message


#: An optimality certificate passes when each KKT residual, relative to the sizes of the terms it sums, is below this.
CERTIFICATE_RTOL = 1e-7
#: The duality gap is relative to the objective, and to no less than this: forms are of order one, but an objective can
#: be small in the form's units (a margin of 0.04 N under a 23 N bound is 2e-3), and relative to 1 a gap of 7e-8 then
#: passed an optimum 4e-6 short of the true one (Clarabel's AlmostSolved). Clarabel's own absolute tolerance (TOL_GAP)
#: stays well inside it, so optima of zero still pass.
GAP_FLOOR = 1e-3
#: A dual or slack entry beyond this has diverged (the forms are of order one by construction): no certificate, and
#: no products that would overflow.
DIVERGED = 1e150


def certificate(form: ConicForm, x: np.ndarray, s: np.ndarray, z: np.ndarray) -> tuple[dict[str, float], str]:
    """Optimality of (x, s, z) for min 1/2 x'Px + q'x s.t. Ax + s = b, s in K, recomputed here from the returned
    vectors (KKT): primal residual Ax + s - b, dual residual Px + q + A'z, duality gap x'Px + q'x + b'z, and z in
    the dual cone K* (= K: zero cones free, orthants and second-order cones self-dual), s in K. Each relative to the
    norms of its terms. Returns (residuals, '' or what fails)."""
    size = max(1.0, abs_max(z), abs_max(s))
    if not size <= DIVERGED:  # NaN included
        residuals = dict.fromkeys(("primal_residual", "dual_residual", "duality_gap", "cone_residual"), math.inf)
        return residuals, f"the dual or slack diverged (largest entry {size:.1e})"
    Px = form.P_dense @ x
    if form.A_dense is not None:
        Ax, ATz = form.A_dense @ x, z @ form.A_dense
    else:
        Ax, ATz = form.A.matvecs(x, z)
    primal = abs_max(Ax + s - form.b) / max(1.0, abs_max(form.b), abs_max(Ax))
    dual = abs_max(Px + form.q + ATz) / max(1.0, abs_max(form.q), abs_max(Px), abs_max(ATz))
    xPx = float(x @ Px)
    primal_objective = 0.5 * xPx + float(form.q @ x)
    dual_objective = -0.5 * xPx - float(form.b @ z)
    gap = abs(primal_objective - dual_objective) / max(GAP_FLOOR, abs(primal_objective), abs(dual_objective))
    cones = _cone_indices(tuple(form.cones))
    cone = 0.0
    if cones.zero.size:
        cone = abs_max(s[cones.zero])
    if cones.nonneg.size:
        cone = max(cone, -amin(z[cones.nonneg]), -amin(s[cones.nonneg]))
    if cones.soc_heads.size:
        for v in (z, s):  # ||v[1:]|| - v[0] per second-order cone
            tails = v[cones.soc_tails]
            outside = np.sqrt(np.add.reduceat(tails * tails, cones.soc_tail_starts)) - v[cones.soc_heads]
            cone = max(cone, amax(outside))
    cone /= size
    residuals = {"primal_residual": float(primal), "dual_residual": float(dual), "duality_gap": float(gap),
                 "cone_residual": float(cone)}
    # "not <=": a NaN residual (a NaN dual or slack from the solver) fails instead of passing every comparison
    failures = [f"{name} {value:.1e}" for name, value in residuals.items() if not value <= CERTIFICATE_RTOL]
    return residuals, "; ".join(failures)


@dataclass(frozen=True)
class _ConeIndices:
    zero: np.ndarray  # rows of zero cones
    nonneg: np.ndarray  # rows of orthants
    soc_heads: np.ndarray  # first row of each second-order cone
    soc_tails: np.ndarray  # the other rows, cone after cone
    soc_tail_starts: np.ndarray  # where each cone's tail starts in soc_tails


@lru_cache(maxsize=256)
def _cone_indices(cones: tuple[tuple[str, int], ...]) -> _ConeIndices:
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
    return _ConeIndices(*(np.array(v, dtype=np.intp) for v in (zero, nonneg, heads, tails, starts)))


class ClarabelBackend:
    """Exact friction cones (SOCP) through Clarabel's own API, reduced or full formulation; with ``pyramid_edges``
    the same on the inscribed-pyramid QP (the certified reference a QP backend's optimum is checked against)."""

    name = "clarabel"
    cone_types = ("exact",)

    def solve(self, problem: ForceProblem, formulation: str | None = None,
              pyramid_edges: int | None = None) -> BackendResult:
        form = build_conic_form(problem, formulation, pyramid_edges=pyramid_edges)
        t0 = time.perf_counter()
        r = solve_conic_result(form, problem.options.time_limit)
        label = form.formulation if pyramid_edges is None else f"pyramid-{form.formulation}"
        info = SolverInfo(name=self.name, iterations=r.iterations, solve_time=r.solve_time or time.perf_counter() - t0,
                          build_time=form.build_time, formulation=label, message=r.message)
        if r.kind == "infeasible":
            return BackendResult(Status.INFEASIBLE, None, info)
        # a solved answer, or an unfinished one (numerical trouble near the tight tolerances): the certificate decides
        if r.kind in ("solved", "error") and r.x is not None and np.logical_and.reduce(np.isfinite(r.x), axis=None):
            residuals, failure = certificate(form, r.x, r.s, r.z)
            info.certificate = residuals
            if not failure:
                if r.kind == "error":
                    info.message = f"{r.message}, certified"
                return BackendResult(Status.OPTIMAL, form.force_map @ r.x + form.force_offset, info)
            if r.kind == "solved":
                info.message = f"optimality certificate failed: {failure}"
        return BackendResult(Status.SOLVER_ERROR, None, info)
