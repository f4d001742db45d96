"""The optimizations of a batch answered together: each the answer :func:`~.solve.optimize` gives it alone, to the
last bit, with the work around the solver calls done once per stack.

    solutions = optimize_many([(analysis, wrench, options), ...])   # a ForceSolution, or the exception, each

The common case takes the batch lane: an exact-cone problem for Clarabel, balanceable, with controllable internal
forces and no loose normal-force cap. The forms of problems of one structure are built together (form_stack); their
unconstrained optima are looked for together (conic.unconstrained_optima: where no constraint is active that is
the optimum, with no solver call); each of the others is solved by Clarabel, once per grasp. Then the certificates
of forms of one structure are checked in one stacked pass (conic.certificate_many) and the answers of grasps of one
shape verified in another (verify_many), each quantity the one the single problem gives. From there every problem
goes on as alone (solve.answer_from): a failed certificate or verification retries, an infeasible answer is
explained, max_margin takes its least-squares stage. Everything else is answered by optimize itself.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..conic import ConicForm, ConicResult
from ..conic.interior_point import INTERIOR_POINT, interior_point_many, takes_interior_point
from ..conic.polish import certified_answers
from ..conic.unconstrained import unconstrained_optima
from ..errors import SolverFailureError
from ..subspaces import Analysis
from .clarabel_ import ClarabelBackend, has_candidate, passed
from .problem import BackendResult, ForceProblem, ForceSolution, FrictionCone, OptimizeOptions, SolverInfo, Status
from .solve import _without_loose_cap, answer_from, optimize, solve_problem
from .form_stack import build_conic_forms
from .verify import verify, verify_many


@dataclass
class _Pending:
    """A lane problem between its solve and its answer."""

    index: int
    problem: ForceProblem
    start: float
    deadline: float
    form: ConicForm
    answer: ConicResult
    info: SolverInfo
    result: BackendResult | None = None


def optimize_many(requests: Sequence[tuple[Analysis, np.ndarray, OptimizeOptions | None]]) -> list[ForceSolution | Exception]:
    """optimize(analysis, wrench, options) of each request, or the exception it raises (module docstring)."""
    if len(requests) == 1:  # one problem: optimize itself, without a stack's bookkeeping
        try:
            return [optimize(*requests[0])]
        except Exception as exc:  # noqa: BLE001 - handed to the caller
            return [exc]
    out: list[ForceSolution | Exception | None] = [None] * len(requests)
    backend = ClarabelBackend()
    lane: list[_Pending] = []
    entering: list[tuple[int, ForceProblem, float]] = []
    problems = ForceProblem.build_many([(analysis, wrench, options or OptimizeOptions())
                                        for analysis, wrench, options in requests])
    for index, problem in enumerate(problems):
        try:
            if isinstance(problem, Exception):
                raise problem
            if not _in_lane(problem):
                out[index] = solve_problem(problem)
                continue
            entering.append((index, problem, time.perf_counter()))
        except Exception as exc:  # noqa: BLE001 - the item's own error, as optimize raises it
            out[index] = exc
    forms = build_conic_forms([problem for _, problem, _ in entering])
    unconstrained = _unconstrained(entering, forms)
    for (index, problem, start), form, optimum, interior in zip(entering, forms, unconstrained,
                                                                _interior(forms, unconstrained)):
        try:
            if isinstance(form, Exception):
                raise form
            form, answer, info = backend.run(problem, None, form=form, unconstrained=optimum, interior=interior)
            lane.append(_Pending(index, problem, start, start + problem.options.time_limit, form, answer, info))
        except SolverFailureError:  # Clarabel raised on it: alone it is retried (solve._backend_result), so here too
            out[index] = _alone(problem)
        except Exception as exc:  # noqa: BLE001
            out[index] = exc
    _certify(lane)
    verifications = _verify([p for p in lane if p.result is not None and p.result.status is Status.OPTIMAL
                             and p.result.f is not None])
    for pending in lane:
        if pending.result is None:
            out[pending.index] = _alone(pending.problem)
            continue
        try:
            out[pending.index] = answer_from(pending.problem, backend, pending.result, pending.start,
                                             pending.deadline, verifications.get(pending.index))
        except Exception as exc:  # noqa: BLE001
            out[pending.index] = exc
    return out


def _alone(problem: ForceProblem) -> ForceSolution | Exception:
    """The problem answered as a single request answers it, or the exception that raises."""
    try:
        return solve_problem(problem)
    except Exception as exc:  # noqa: BLE001 - handed to the caller
        return exc


def _in_lane(problem: ForceProblem) -> bool:
    """optimize would solve it with Clarabel directly, without dropping a loose cap (see module docstring)."""
    options = problem.options
    return (problem.balanceable and options.friction_cone is FrictionCone.EXACT
            and options.solver.lower() in ("auto", "clarabel")
            and (problem.h1 > 0 or bool(problem.analysis.grasp.friction.lifted))
            and _without_loose_cap(problem) is None)


def _unconstrained(entering: list[tuple[int, ForceProblem, float]], forms: list) -> list[tuple | None]:
    """(the unconstrained optimum or None,) of each form whose first solve looks for it (conic.unconstrained: forms
    of one structure in one stacked pass), None for the others (and for a form that failed to build)."""
    asked = [k for k, ((_, problem, _), form) in enumerate(zip(entering, forms))
             if not isinstance(form, Exception) and ClarabelBackend.tries_unconstrained(problem)]
    out: list[tuple | None] = [None] * len(forms)
    try:
        found = unconstrained_optima([forms[k] for k in asked])
    except Exception:  # noqa: BLE001 - an extreme item: each form looks on its own (run does)
        return out
    for k, optimum in zip(asked, found):
        out[k] = (optimum,)
    return out


def _interior(forms: list, unconstrained: list[tuple | None]) -> list[tuple | None]:
    """(the interior-point answer or None,) of each form whose first solve looked for its unconstrained optimum and
    found none, and that takes one (conic.interior_point: forms of one structure in one compiled call); (None,) for
    the other forms that looked; None for the rest (and for a form that failed to build)."""
    out: list[tuple | None] = [None if looked is None else (None,) for looked in unconstrained]
    asked = [k for k, looked in enumerate(unconstrained) if looked is not None and looked[0] is None
             and takes_interior_point(forms[k])]
    try:
        found = interior_point_many([forms[k] for k in asked])
    except Exception:  # noqa: BLE001 - an extreme item: each form looks on its own (run does)
        return [None] * len(forms)
    for k, answer in zip(asked, found):
        out[k] = (answer,)
    return out


def _certify(lane: list[_Pending]) -> None:
    """Each lane problem's backend result: its candidate polished and certified with the others of its structure
    (conic.polish); an interior-point answer whose certificate fails is replaced by Clarabel's, judged alone
    (ClarabelBackend.clarabel_instead, as for a single problem)."""
    candidates = [p for p in lane if has_candidate(p.answer)]
    try:
        certified = certified_answers([p.form for p in candidates], [p.answer for p in candidates])
    except Exception:  # noqa: BLE001 - an extreme item: each form on its own
        certified = [certified_answers([p.form], [p.answer])[0] for p in candidates]
    by_index = {}
    for p, (answer, certificate) in zip(candidates, certified):
        p.answer, by_index[p.index] = answer, certificate
    backend = ClarabelBackend()
    for p in lane:
        certificate = by_index.get(p.index)
        if p.info.name == INTERIOR_POINT and not passed(certificate):
            try:
                p.form, p.answer, p.info, certificate = backend.clarabel_instead(p.problem, p.form, p.answer, p.info,
                                                                                 certificate)
            except SolverFailureError:  # Clarabel raised on it: answered alone, as optimize_many's first solves
                p.result = None
                continue
        p.result = ClarabelBackend.result(p.form, p.answer, p.info, certificate)


def _verify(optimal: list[_Pending]) -> dict[int, tuple]:
    """index -> (tau, verify's answer) of each optimal lane answer, grasps of one shape verified together."""
    try:
        verified = verify_many([p.problem for p in optimal], [p.result.f for p in optimal])
    except Exception:  # noqa: BLE001 - an extreme item: each answer on its own
        verified = []
        for p in optimal:
            tau = p.problem.analysis.grasp.J_act.T @ p.result.f
            verified.append((tau, verify(p.problem, p.result.f, tau)))
    return {p.index: v for p, v in zip(optimal, verified)}
