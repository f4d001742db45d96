"""The Clarabel call every conic program goes through: settings, a per-thread cache of solvers updated in place for
forms of one structure, and the answer as a :class:`ConicResult`."""

from __future__ import annotations

import threading
from collections import OrderedDict
from functools import lru_cache

import clarabel
import numpy as np

from ..errors import SolverFailureError
from .csc import CscArrays
from .form import ConicForm, ConicResult

_CONES = {"zero": clarabel.ZeroConeT, "nonneg": clarabel.NonnegativeConeT, "soc": clarabel.SecondOrderConeT}
_SOLVED = {clarabel.SolverStatus.Solved, clarabel.SolverStatus.AlmostSolved}
_INFEASIBLE = {clarabel.SolverStatus.PrimalInfeasible, clarabel.SolverStatus.AlmostPrimalInfeasible}
_UNBOUNDED = {clarabel.SolverStatus.DualInfeasible, clarabel.SolverStatus.AlmostDualInfeasible}

#: Interior-point tolerances: tighter than Clarabel's defaults so that the verification (1e-7) has room.
TOL_GAP = 1e-11
TOL_FEAS = 1e-11
#: Infeasibility tolerances (Clarabel's default is 1e-8): a primal infeasibility verdict is a Farkas certificate z
#: (A'z = 0, b'z < 0, z in the dual cones) that holds to this, and such a z only rules out the points x with
#: |x| < -b'z / |A'z|. At the default, a form whose feasible points lie 4e6 F_ref out (forces of 1.5e5 N against a
#: minimum normal force of 0.06 N) was called infeasible by a certificate good to 1.6e6 F_ref; at 1e-12 Clarabel
#: goes on to the optimum, and the certificates it calls exact (PrimalInfeasible) reach 2e9-2e11 F_ref one or two
#: iterations later (docs/method.md: the approximate ones).
TOL_INFEASIBLE = 1e-12
#: The same for forms of order one by construction (ConicForm.well_scaled), where an absolute 1e-10 is 1e-10 of the
#: answer: 1e-11 there only adds iterations at the edge of double precision (Fig. 3's lifted form: 11 iterations
#: ending AlmostSolved, against 9 Solved).
TOL_WELL_SCALED = 1e-10


#: Clarabel's static regularization of the KKT system in the last attempt at a form (its default is 1e-8). Near a
#: stall (AlmostSolved on lifted plane and rolling cones, a duality gap of 1e-7) the default's perturbation of the
#: system is what keeps the answer from its certificate; a hundredth of it, with iterative refinement, certifies
#: most of those answers (tests/solver/test_refined_retry.py).
FINE_REGULARIZATION = 1e-10


@lru_cache(maxsize=16)
def _settings(time_limit: float, equilibrate: bool = True, regularization: float | None = None) -> clarabel.DefaultSettings:
    """Settings per time limit, built once (Clarabel only reads them when a solver is constructed).

    Equilibration and iterative refinement are skipped for forms that are of order one by construction
    (ConicForm.well_scaled): equilibration costs a third of the solve time there and refinement a quarter, and
    neither is needed for the answer to pass its KKT certificate (checked on every answer; a failure is retried in
    the other formulation, which keeps both).
    """
    settings = clarabel.DefaultSettings()
    settings.equilibrate_enable = equilibrate
    settings.iterative_refinement_enable = equilibrate
    settings.verbose = False
    settings.time_limit = float(time_limit)
    tolerance = TOL_WELL_SCALED if not equilibrate else None
    settings.tol_gap_abs = tolerance or TOL_GAP
    settings.tol_gap_rel = tolerance or TOL_GAP
    settings.tol_feas = tolerance or TOL_FEAS
    settings.tol_infeas_abs = settings.tol_infeas_rel = TOL_INFEASIBLE
    settings.presolve_enable = False  # no redundant rows by construction; presolve would also forbid updates
    settings.input_sparse_dropzeros = False  # keep the dense pattern of reduced forms (see csc.dense_pattern_csc)
    if regularization is not None:
        settings.static_regularization_constant = regularization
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
    # every array as a list: the binding reads lists of numbers faster than numpy arrays (a 66 x 60 full form
    # builds its solver in 140 us against 165), and the values are the same float64s
    return clarabel.DefaultSolver(_listed(form.P), form.q.tolist(), _listed(form.A), form.b.tolist(),
                                  list(_clarabel_cones(tuple(form.cones))), settings)


def _listed(matrix) -> CscArrays:
    """A CSC matrix with its index and value arrays as lists (what Clarabel's constructor reads)."""
    return CscArrays(shape=matrix.shape, indptr=matrix.indptr.tolist(), indices=matrix.indices.tolist(),
                     data=matrix.data.tolist(), has_canonical_format=getattr(matrix, "has_canonical_format", True),
                     has_sorted_indices=getattr(matrix, "has_sorted_indices", True))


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
        # as lists: the binding reads a list of floats in a fifth of the time it takes over a numpy array (the same
        # float64 values either way)
        solver.update(P=form.P.data.tolist(), q=form.q.tolist(), A=form.A.data.tolist(), b=form.b.tolist())
        cache.move_to_end(key)
        return solver
    solver = _new_solver(form, settings)
    cache[key] = solver
    if len(cache) > SOLVER_CACHE_SIZE:
        cache.popitem(last=False)
    return solver


def solve_conic(form: ConicForm, time_limit: float, careful: bool = False, fine: bool = False) -> ConicResult:
    """Solve a :class:`ConicForm` with Clarabel: the kind of answer, the primal x and, for :func:`certificate`, the
    slack s and dual z. ``careful``: with equilibration and iterative refinement even for a well-scaled form (on a
    solver of its own), the settings of a later attempt at a form whose quick solve stopped short; ``fine``: careful,
    and with the static regularization FINE_REGULARIZATION (the last attempt)."""
    careful = careful or fine
    settings = _settings(time_limit, careful or not form.well_scaled, FINE_REGULARIZATION if fine else None)
    try:
        try:
            solver = _new_solver(form, settings) if careful else _cached_solver(form, settings, time_limit)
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
