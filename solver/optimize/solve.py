"""optimize(): build the problem once, solve it with the named backend, verify, retry, report.

Backends by friction cone:
    exact   : auto (min_force, min_torque: the unconstrained optimum where no constraint is active, see
              conic.unconstrained; else Clarabel direct) | clarabel (Clarabel direct)  ·  cvxpy (cvxpy's choice)  ·
              ecos | scs | clarabel via cvxpy as "cvxpy-<name>" (or "ecos", "scs" directly)
    pyramid : auto (= osqp) | any installed qpsolvers backend (osqp, clarabel, ecos, highs, scs, ...)
Every answer passes :func:`verify` before it is returned; a failed verification or a backend error triggers
one retry (the other Clarabel formulation, or Clarabel on the same pyramid QP), and when the first answer came from
Clarabel's quick settings (a well-scaled reduced form) a third attempt solves that form with equilibration and
iterative refinement, and a fourth with a finer static regularization as well; if those fail too the status is
solver_error with the reason, never a silent wrong answer.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from ..errors import InvalidOptionsError, SolverFailureError, SolverNotFoundError
from ..subspaces import Analysis
from . import cvxpy_, qpsolvers_
from .clarabel_ import ClarabelBackend
from .diagnose import blocking_constraints, describe_blocking
from .problem import (MIN_SOLVE_BUDGET, BackendResult, ForceProblem, ForceSolution, FrictionCone, Objective,
                      OptimizeOptions, SolverInfo, Status)
from .standard_form import (
    LOOSE_CAP_RATIO, cap_is_loose, choose_formulation, force_reference, other_formulation, sizing_force,
)
from .margins import friction_margins
from .verify import verify

QP_ONLY = {"osqp", "highs", "proxqp", "quadprog", "daqp", "piqp", "qpalm", "qpoases", "qpswift", "hpipm", "kvxopt", "cvxopt"}


def available_solvers(cone: FrictionCone) -> list[str]:
    if cone is FrictionCone.PYRAMID:
        return ["auto"] + qpsolvers_.available()
    if not cvxpy_.available():  # without the `solvers` extra: Clarabel alone
        return ["auto", "clarabel"]
    names = cvxpy_.installed()
    return ["auto", "clarabel", "cvxpy"] + [f"cvxpy-{s}" for s in names] + [s for s in names if s != "clarabel"]


def resolve_backend(name: str, cone: FrictionCone):
    """The backend object for solver ``name`` and cone type; SolverNotFoundError lists the installed ones."""
    key = name.lower()
    if cone is FrictionCone.PYRAMID:  # auto: Clarabel direct on the pyramid QP, whose answer carries its certificate
        return qpsolvers_.ClarabelPyramidBackend() if key == "auto" else qpsolvers_.QpsolversBackend(key)
    if key in ("auto", "clarabel"):
        return ClarabelBackend()
    if (key == "cvxpy" or key.startswith("cvxpy-")) and not cvxpy_.available():
        raise SolverNotFoundError(name, available_solvers(cone))
    if key == "cvxpy":
        return cvxpy_.CvxpyBackend(None)
    if key.startswith("cvxpy-"):
        return cvxpy_.CvxpyBackend(key[len("cvxpy-"):])
    if key in cvxpy_.installed():
        return cvxpy_.CvxpyBackend(key)
    if key in QP_ONLY:
        raise InvalidOptionsError(f"{name} solves QPs only; use friction_cone='pyramid' or an SOCP solver "
                                  f"({', '.join(available_solvers(cone))})", field="options.solver")
    raise SolverNotFoundError(name, available_solvers(cone))


#: The second opinion on a pyramid QP that Clarabel direct could not answer in either formulation, nor finely
#: regularized (solver "auto", and after a named QP backend whose retry, Clarabel direct, failed too): another
#: algorithm, HiGHS's QP solver, where it is installed.
PYRAMID_SECOND_OPINION = "highs"


def _fallback(primary, result: BackendResult):
    """The second opinion after a failed answer, on the same problem: the other Clarabel formulation; for a QP
    backend, Clarabel direct on the same pyramids in the other formulation; for cvxpy, Clarabel direct. For Clarabel
    direct on pyramids, which has tried both formulations and the fine regularization already
    (qpsolvers_.certified_pyramid), HiGHS's QP solver (PYRAMID_SECOND_OPINION) where it is installed: Clarabel again
    would repeat the same solves."""
    if isinstance(primary, ClarabelBackend):  # Clarabel's own answer, not the interior-point method's
        return ClarabelBackend(interior_point=False), other_formulation(result.info.formulation)
    if isinstance(primary, qpsolvers_.ClarabelPyramidBackend):
        if PYRAMID_SECOND_OPINION in qpsolvers_.available():
            return qpsolvers_.QpsolversBackend(PYRAMID_SECOND_OPINION), None
        return primary, other_formulation(result.info.formulation)
    if isinstance(primary, qpsolvers_.QpsolversBackend):
        return qpsolvers_.ClarabelPyramidBackend(), other_formulation(result.info.formulation)
    return ClarabelBackend(interior_point=False), None


def _second_opinion_after(primary, retry_backend) -> bool:
    """After a QP backend other than PYRAMID_SECOND_OPINION, and Clarabel direct on the same pyramids after it,
    PYRAMID_SECOND_OPINION is asked (where installed), as auto's retry asks it after Clarabel direct."""
    return (isinstance(primary, qpsolvers_.QpsolversBackend) and primary.name != PYRAMID_SECOND_OPINION
            and isinstance(retry_backend, qpsolvers_.ClarabelPyramidBackend)
            and PYRAMID_SECOND_OPINION in qpsolvers_.available())


def objective_value(objective: Objective, f: np.ndarray, tau: np.ndarray, margins: np.ndarray) -> float:
    if objective is Objective.MIN_TORQUE:
        return float(tau @ tau)
    if objective is Objective.MIN_FORCE:
        return float(f @ f)
    return float(np.min(margins)) if margins.size else 0.0


def optimize(analysis: Analysis, wrench, options: OptimizeOptions | None = None) -> ForceSolution:
    """Optimal controllable contact forces for external ``wrench`` (6,) [N, N·m] (see problem.py)."""
    options = options or OptimizeOptions()
    return solve_problem(ForceProblem.build(analysis, np.asarray(wrench, dtype=float), options))


def solve_problem(problem: ForceProblem) -> ForceSolution:
    """optimize() of a built problem."""
    options, analysis = problem.options, problem.analysis
    if not problem.balanceable:
        u = problem.unbalanced_wrench
        return ForceSolution(Status.UNBALANCEABLE, problem, SolverInfo(name="none"),
                             message=f"the wrench has a part outside R(W) of size {np.linalg.norm(u):.3g} "
                                     f"(relative {problem.unbalanced_relative:.2e}): force {np.round(u[:3], 9).tolist()} N, "
                                     f"moment {np.round(u[3:], 9).tolist()} N·m")
    backend = resolve_backend(options.solver, options.friction_cone)
    if problem.h1 == 0 and not analysis.grasp.friction.lifted:
        return _explained(_fixed_force(problem))
    start = time.perf_counter()
    deadline = start + options.time_limit  # one budget for every solve of the request: it bounds the answer's time
    return _with_unique_margin(problem, _optimum(problem, backend, start, deadline), backend, start, deadline)


def answer_from(problem: ForceProblem, backend, result: BackendResult, start: float, deadline: float,
                verification: tuple | None = None) -> ForceSolution:
    """solve_problem's answer to a problem without a loose cap whose first solve is done already (``result``, and
    ``verification`` when it was verified too): the batch lane's way in (optimize.batch)."""
    solution = _explained(settled(problem, backend, result, start, deadline, verification), deadline)
    return _with_unique_margin(problem, solution, backend, start, deadline)


def _with_unique_margin(problem: ForceProblem, solution: ForceSolution, backend, start: float,
                        deadline: float) -> ForceSolution:
    """An optimal max_margin answer made unique (its least-squares stage); any other answer as it is."""
    if problem.options.objective is Objective.MAX_MARGIN and solution.status is Status.OPTIMAL:
        return _least_squares_at_best_margin(problem, solution, backend, start, deadline)
    return solution


def _optimum(problem: ForceProblem, backend, start: float, deadline: float) -> ForceSolution:
    uncapped = _without_loose_cap(problem)
    if uncapped is not None:
        solution = _answer_without_cap(problem, _solved(uncapped, backend, start, deadline), deadline)
        if solution is not None:
            return solution
    return _explained(_solved(problem, backend, start, deadline), deadline)


#: max_margin's answer is the least-squares force among those whose margin is within this fraction of
#: max(t*, F_ref) of the best margin t* (the margin is linear: its optimal set is a face, and on it the forces of
#: two formulations or two contact orders differ by anything up to the face's size).
MARGIN_TIE_RTOL = 1e-6


def _least_squares_at_best_margin(problem: ForceProblem, best: ForceSolution, backend, start: float,
                                  deadline: float) -> ForceSolution:
    """The unique max_margin answer: the best margin t* [N] (the margin maximized: pyramids' own for pyramids) and
    the force of least ||f||^2 that keeps every contact's margin at least t* - MARGIN_TIE_RTOL max(t*, F_ref),
    found as the min_force problem with that minimum friction margin (verified and certified as every answer)."""
    t_star = best.info.maximized_margin if best.info.maximized_margin is not None else best.objective_value
    tie = MARGIN_TIE_RTOL * max(abs(t_star), force_reference(problem))
    options = problem.options
    second = replace(problem, options=replace(options, objective=Objective.MIN_FORCE,
                                              min_friction_margin=max(options.min_friction_margin, t_star - tie)))
    if _budgeted(second, deadline) is None:
        best.info.attempts.append("least-squares stage: no time left; the first optimum stands")
        return _reporting_margin(best, t_star)
    unique = _optimum(second, backend, start, deadline)
    if unique.status is not Status.OPTIMAL:
        best.info.attempts.append(f"least-squares stage: {unique.status.value} ({unique.message}); the first "
                                  "optimum stands")
        return _reporting_margin(best, t_star)
    unique.problem = problem
    unique.objective_value = t_star
    unique.info.maximized_margin = t_star
    unique.info.attempts = best.info.attempts + [f"least-squares force within {tie:.3g} N of the best margin "
                                                 f"{t_star:.9g} N: " + "; ".join(unique.info.attempts)]
    return unique


def _reporting_margin(best: ForceSolution, t_star: float) -> ForceSolution:
    """The first optimum, standing without its least-squares stage, reports the margin it maximized, as the unique
    answer does: for pyramids the pyramid margin, not the exact cones' (friction_margins has those)."""
    best.objective_value = t_star
    return best


def _without_loose_cap(problem: ForceProblem) -> ForceProblem | None:
    """The problem without its maximum normal force when that cap is loose; None otherwise.

    A cap above LOOSE_CAP_RATIO times the force that sizes a min-force or min-torque optimum (the load, the minimum
    normal force) hardly ever binds, but solved with, it would be the form's force reference and forces a thousandth
    of it and less are more than Clarabel resolves at the verification's 1e-7. Dropping it is exact: the optimum without the cap, when it stays below the cap,
    is the optimum with it (a smaller feasible set that still holds the larger set's optimum). max_margin keeps its
    cap: the margin grows to it."""
    if not cap_is_loose(problem, sizing_force(problem, with_cap=False)):
        return None
    return replace(problem, options=replace(problem.options, max_normal_force=None))


def _answer_without_cap(problem: ForceProblem, uncapped: ForceSolution, deadline: float) -> ForceSolution | None:
    """``problem``'s answer from the solve without its loose cap: that optimum verified again with the cap, or its
    infeasibility (no force meets the other constraints, so none meets them below a cap either; the blocking
    constraints are those without the cap). None when the optimum exceeds the cap or the solve failed: the caller
    then solves with the cap."""
    cap = problem.options.max_normal_force
    if uncapped.status is Status.INFEASIBLE:
        solution = replace(_explained(uncapped, deadline), problem=problem)
        note = "infeasible without it, so below it too"
    elif uncapped.status is Status.OPTIMAL:
        solution = _finish(problem, uncapped.f, uncapped.info)
        if solution.status is not Status.OPTIMAL:
            return None
        solution.residuals = {**uncapped.residuals, **solution.residuals}  # the certificate's, then this verification's
        note = "its answer stays below it"
    else:
        return None
    solution.info.attempts = uncapped.info.attempts + [
        f"max_normal_force ({cap:g} N) more than {LOOSE_CAP_RATIO:g}x the load: left out of the solve; {note}"]
    return solution


def _solved(problem: ForceProblem, backend, start: float, deadline: float) -> ForceSolution:
    """One backend's verified answer to ``problem``, with its retries (see the module docstring)."""
    return settled(problem, backend, _backend_result(backend, problem, None), start, deadline)


def _backend_result(backend, problem: ForceProblem, formulation: str | None, **settings) -> BackendResult:
    """``backend.solve(problem, formulation)``, its failure (SolverFailureError: the backend raised on a valid
    problem, as ECOS does on a P it cannot factor) a solver_error result, so that the retry on another backend runs
    instead of the request failing."""
    try:
        return backend.solve(problem, formulation, **settings)
    except SolverFailureError as exc:
        info = SolverInfo(name=getattr(backend, "name", type(backend).__name__), message=exc.message,
                          formulation=formulation or choose_formulation(problem))
        return BackendResult(Status.SOLVER_ERROR, None, info)


def settled(problem: ForceProblem, backend, result: BackendResult, start: float, deadline: float,
            verification: tuple | None = None) -> ForceSolution:
    """_solved from the backend's first ``result``: accepted (with its ``verification``, (tau, verify's answer),
    when it was verified already), or retried: in the other formulation, then (a quick first solve) carefully."""
    solution = _accept(problem, result, backend, deadline, verification)
    attempts = [result.info.replaced] if result.info.replaced else []  # an interior-point answer Clarabel replaced
    attempts.append(_attempt(result, solution))
    if solution is None or solution.status is Status.SOLVER_ERROR:
        remaining = _budgeted(problem, deadline)
        if remaining is None:
            attempts.append(f"no retry: the solver time limit ({problem.options.time_limit:g} s) is spent")
            second = None
        else:
            retry_backend, formulation = _fallback(backend, result)
            retry = _backend_result(retry_backend, remaining, formulation)
            # after Clarabel direct on pyramids, its failed first result is the certified optimum a second opinion
            # would be compared with: solving it again would repeat the same solves
            known = result if isinstance(backend, qpsolvers_.ClarabelPyramidBackend) else None
            second = _accept(problem, retry, retry_backend, deadline, reference=known)
            attempts.append(_attempt(retry, second))
            if (second is None or second.status is Status.SOLVER_ERROR) and _second_opinion_after(backend,
                                                                                                  retry_backend):
                # a QP backend and Clarabel direct after it both failed: the second opinion auto gets there, compared
                # with the certified solve that just failed rather than that solve repeated
                remaining = _budgeted(problem, deadline)
                if remaining is not None:
                    opinion_backend = qpsolvers_.QpsolversBackend(PYRAMID_SECOND_OPINION)
                    opinion = _backend_result(opinion_backend, remaining, None)
                    third = _accept(problem, opinion, opinion_backend, deadline, reference=retry)
                    attempts.append(_attempt(opinion, third))
                    if third is not None and third.status is not Status.SOLVER_ERROR:
                        second = third
        if (second is None or second.status is Status.SOLVER_ERROR) and _refinable(problem, backend, result):
            # the reduced form's quick solve once more, refined and equilibrated; then (alone for a full form, whose
            # solve is equilibrated already) with a finer static regularization (conic.clarabel_.FINE_REGULARIZATION)
            for fine in (False, True) if result.info.formulation == "reduced" else (True,):
                remaining = _budgeted(problem, deadline)
                if remaining is None:
                    break
                refined = _backend_result(ClarabelBackend(), remaining, result.info.formulation, careful=True,
                                          fine=fine)
                third = _accept(problem, refined, backend, deadline)
                attempts.append(_attempt(refined, third))
                if third is not None and third.status is not Status.SOLVER_ERROR:
                    second = third
                    break
        if second is not None and second.status is not Status.SOLVER_ERROR:
            solution = second
        elif solution is None:
            reason = "" if second is None else second.message
            solution = ForceSolution(Status.SOLVER_ERROR, problem, result.info,
                                     message=f"no backend produced a verified answer ({'; '.join(attempts)}) {reason}".strip())
    if solution.status is Status.SOLVER_ERROR:
        solution = _elastic_verdict(problem, solution, deadline, attempts)
    solution.info.attempts = attempts
    solution.info.solve_time = solution.info.solve_time or (time.perf_counter() - start)
    return solution


def _elastic_verdict(problem: ForceProblem, solution: ForceSolution, deadline: float,
                     attempts: list[str]) -> ForceSolution:
    """A problem every solve stopped short on is infeasible where its elastic program (diagnose.py) must relax some
    constraint by more than BLOCKING_RTOL of F_ref: that program is feasible and bounded, so it ends in an optimum
    rather than a certificate held to Clarabel's 1e-12 infeasibility tolerance (campaign seed 381403: both
    formulations stopped 9e-7 short of an optimality certificate, where the friction set of contacts[3] must give
    0.50 N). Nothing to relax leaves the solver_error: a problem on the feasibility boundary, or a feasible one that
    no solve answered."""
    budgeted = _budgeted(problem, deadline)
    if budgeted is None:
        return solution
    blocking = blocking_constraints(budgeted)
    if not blocking:
        return solution
    attempts.append("elastic: infeasible")
    return ForceSolution(Status.INFEASIBLE, problem, solution.info, blocking=blocking,
                         message="no controllable internal force satisfies the friction cones and limits (every solve "
                                 "stopped short; the elastic program's least violation is positive)"
                                 + describe_blocking(blocking))


def _refinable(problem: ForceProblem, backend, result: BackendResult) -> bool:
    """Both formulations failed, so the first one solved again is a third opinion: a reduced form's carefully (its
    quick settings skip equilibration and iterative refinement), and either finely regularized a fourth. On lifted
    reduced forms with plane and rolling cones Clarabel can stop short there (AlmostSolved after a few iterations, a
    duality gap of 1e-7 to 1e-5), and the full formulation too; on the full forms of six contacts with planes (26 and
    24 components, a compliance metric) it stopped with NumericalError or a certificate 2e-6 short in both, where the
    fine regularization of the full form certifies the optimum (campaign seed 322129, at the independent statement's
    to 2e-10) and an infeasibility (seed 321278, as the statement finds)."""
    if not isinstance(backend, ClarabelBackend) or result.info.formulation not in ("reduced", "full"):
        return False
    if problem.options.friction_cone is not FrictionCone.EXACT:
        return False
    return problem.analysis.metric_is_identity or bool(problem.analysis.grasp.friction.lifted)


def _budgeted(problem: ForceProblem, deadline: float) -> ForceProblem | None:
    """The problem with its time limit cut to what is left of the request's budget; None when it is spent."""
    remaining = deadline - time.perf_counter()
    if remaining < MIN_SOLVE_BUDGET:
        return None
    return replace(problem, options=replace(problem.options, time_limit=remaining))


def _explained(solution: ForceSolution, deadline: float | None = None) -> ForceSolution:
    """An infeasible answer names the constraints that make it so (one elastic solve, see diagnose.py), when the
    request's time budget still allows it."""
    if solution.status is Status.INFEASIBLE and not solution.blocking:  # not named already (_elastic_verdict)
        problem = solution.problem if deadline is None else _budgeted(solution.problem, deadline)
        if problem is None:
            solution.message += "; the time limit left no time to find the blocking constraints"
            return solution
        solution.blocking = blocking_constraints(problem)
        solution.message += describe_blocking(solution.blocking)
    return solution


def _attempt(result: BackendResult, solution: ForceSolution | None) -> str:
    text = f"{result.info.name}/{result.info.formulation}: {result.status.value}"
    if solution is not None and solution.status is Status.SOLVER_ERROR:
        text += f" ({solution.message})"
    elif result.status is Status.SOLVER_ERROR and result.info.message:
        text += f" ({result.info.message})"
    return text


#: A backend's optimum is accepted when it is within this (relative, plus OBJECTIVE_ATOL) of Clarabel's certified one.
OBJECTIVE_RTOL, OBJECTIVE_ATOL = 1e-6, 1e-12
#: A pyramid max_margin optimum is also allowed this fraction of F_ref below the certified pyramid margin
#: (standard_form.force_reference: the force the margin grows to): a margin is a force, resolved to the forces'
#: scale, and the optimum may be zero.
MARGIN_ATOL = 1e-9


def _accept(problem: ForceProblem, result: BackendResult, backend, deadline: float,
            verification: tuple | None = None, reference: BackendResult | None = None) -> ForceSolution | None:
    """Verify an OPTIMAL result (feasibility, then optimality); pass INFEASIBLE through; None for a backend error.

    Optimality: Clarabel answers carry a KKT certificate checked in clarabel_.certificate; any other backend's
    objective is compared with Clarabel's certified optimum of the same problem (``reference`` when it was solved
    already, else one more solve, within what is left of the request's time budget ``deadline``; none left:
    solver_error rather than an uncertified answer)."""
    if result.status is Status.INFEASIBLE:
        return ForceSolution(Status.INFEASIBLE, problem, result.info,
                             message="no controllable internal force satisfies the friction cones and limits")
    if result.status is not Status.OPTIMAL or result.f is None:
        return None
    solution = _finish(problem, result.f, result.info, verification)
    if solution.status is not Status.OPTIMAL:
        return solution
    if result.info.certificate:
        solution.residuals.update(result.info.certificate)
        return solution
    remaining = _budgeted(problem, deadline)
    if remaining is None:
        return ForceSolution(Status.SOLVER_ERROR, problem, solution.info, residuals=solution.residuals,
                             margins=solution.margins, message="no time left to certify the answer's optimality")
    return _cross_certified(remaining, solution, reference)


def _cross_certified(problem: ForceProblem, solution: ForceSolution,
                     reference: BackendResult | None = None) -> ForceSolution:
    """Compare a non-Clarabel optimum with Clarabel's certified one on the same (exact or pyramid) problem: the
    objective of the two forces, or for pyramid max_margin the pyramid margin each maximized (``reference``: that
    solve's result, when it was made already)."""
    if reference is None:
        reference = (qpsolvers_.certified_pyramid(problem) if problem.options.friction_cone is FrictionCone.PYRAMID
                     else ClarabelBackend(interior_point=False).solve(problem, None))
    if reference.status is not Status.OPTIMAL or reference.f is None:
        solution.residuals["objective_gap"] = float("nan")
        return solution  # nothing certified to compare with: the verified answer stands
    maximize = problem.options.objective is Objective.MAX_MARGIN
    pyramid_margins = (maximize and problem.options.friction_cone is FrictionCone.PYRAMID
                       and solution.info.maximized_margin is not None and reference.info.maximized_margin is not None)
    if pyramid_margins:
        # the pyramid margins the two maximized, which the exact cones' margins of the two forces (points of one
        # optimal face, or one short of it) do not order
        value, best = solution.info.maximized_margin, reference.info.maximized_margin
    else:
        tau = problem.analysis.grasp.J_act.T @ reference.f
        best = objective_value(problem.options.objective, reference.f, tau,
                               friction_margins(problem.analysis.grasp, reference.f, problem.options.time_limit))
        value = solution.objective_value
    worse = (best - value) if maximize else (value - best)
    gap = worse / max(abs(best), OBJECTIVE_ATOL)
    solution.residuals["objective_gap"] = float(max(gap, 0.0))
    slack = MARGIN_ATOL * force_reference(problem) if pyramid_margins else OBJECTIVE_ATOL
    if worse > OBJECTIVE_RTOL * abs(best) + slack:
        return ForceSolution(Status.SOLVER_ERROR, problem, solution.info, residuals=solution.residuals,
                             margins=solution.margins,
                             message=f"{solution.info.name} answer is feasible but not optimal: objective {value:.9g} "
                                     f"against the certified {best:.9g}")
    return solution


def _finish(problem: ForceProblem, f: np.ndarray, info: SolverInfo, verification: tuple | None = None) -> ForceSolution:
    """The answer ``f`` verified (``verification``: (tau, verify's answer) when that is done already)."""
    if verification is None:
        tau = problem.analysis.grasp.J_act.T @ f  # actuator forces J_S^T f (= joint torques J^T f without couplings)
        verification = (tau, verify(problem, f, tau))
    tau, (passed, residuals, margins, components, message) = verification
    if not passed:
        return ForceSolution(Status.SOLVER_ERROR, problem, info, residuals=residuals, margins=margins,
                             message=f"{info.name} answer failed verification: {message}")
    joint_torques = tau if problem.analysis.grasp.couplings is None else problem.analysis.grasp.J.T @ f
    return ForceSolution(Status.OPTIMAL, problem, info, f=f, tau=tau, joint_torques=joint_torques,
                         components=components, margins=margins,
                         objective_value=objective_value(problem.options.objective, f, tau, margins),
                         residuals=residuals)


def _fixed_force(problem: ForceProblem) -> ForceSolution:
    """No controllable internal force: f = fp + fh2_nom is the only candidate; it holds or it does not."""
    info = SolverInfo(name="none", iterations=0, formulation="fixed (dim Gamma_h1 = 0)")
    solution = _finish(problem, problem.fixed.copy(), info)
    if solution.status is Status.SOLVER_ERROR:
        return ForceSolution(Status.INFEASIBLE, problem, info, residuals=solution.residuals, margins=solution.margins,
                             message="the grasp has no controllable internal force and the wrench-determined force "
                                     "violates a friction cone or limit: " + solution.message.split(": ", 1)[-1])
    return solution


__all__ = ["optimize", "resolve_backend", "available_solvers", "choose_formulation"]
