"""Clarabel, called directly on the conic standard form (the default for exact friction cones)."""

from __future__ import annotations

import time

import numpy as np

from ..conic import ConicForm, ConicResult, solve_conic
from ..conic.polish import certified_answers
from ..conic.unconstrained import unconstrained_optimum
from .problem import BackendResult, ForceProblem, SolverInfo, Status
from .standard_form import build_conic_form

#: SolverInfo.name of an answer that needed no solver: the objective's unconstrained minimizer met every constraint.
UNCONSTRAINED = "unconstrained"


class ClarabelBackend:
    """Exact friction cones (SOCP) through Clarabel's own API, reduced or full formulation; with ``pyramid_edges``
    the same on the inscribed-pyramid QP (the certified reference a QP backend's optimum is checked against). For
    solver "auto" a first attempt takes the form's unconstrained optimum instead, where no constraint is active there
    (conic.unconstrained): Clarabel is not called."""

    name = "clarabel"
    cone_types = ("exact",)

    def solve(self, problem: ForceProblem, formulation: str | None = None,
              pyramid_edges: int | None = None, careful: bool = False, fine: bool = False) -> BackendResult:
        form, answer, info = self.run(problem, formulation, pyramid_edges, careful=careful, fine=fine)
        if not has_candidate(answer):
            return self.result(form, answer, info, None)
        answer, certified = certified_answers([form], [answer])[0]
        return self.result(form, answer, info, certified)

    def run(self, problem: ForceProblem, formulation: str | None = None, pyramid_edges: int | None = None,
            form: ConicForm | None = None, careful: bool = False, fine: bool = False,
            unconstrained: tuple[ConicResult | None] | None = None) -> tuple[ConicForm, ConicResult, SolverInfo]:
        """The form (``form``: built already) and its answer, not yet judged (:meth:`result` does, with the answer's
        certificate): for solver "auto" and a first attempt, :func:`first_solve`'s; else Clarabel's
        (``careful``, ``fine``: see conic.solve_conic). ``unconstrained``: (the form's unconstrained optimum or
        None,) when it was looked for already (the batch's stacked pass, conic.unconstrained_optima)."""
        if form is None:
            form = build_conic_form(problem, formulation, pyramid_edges=pyramid_edges)
        t0 = time.perf_counter()
        if unconstrained is None:
            unconstrained = (unconstrained_optimum(form) if self.tries_unconstrained(problem, careful or fine)
                             else None,)
        if unconstrained[0] is not None:
            r, name = unconstrained[0], UNCONSTRAINED
        else:
            r, name = solve_conic(form, problem.options.time_limit, careful, fine), self.name
        label = form.formulation if pyramid_edges is None else f"pyramid-{form.formulation}"
        if fine:
            label += " (refined, fine regularization)"
        elif careful:
            label += " (refined)"
        info = SolverInfo(name=name, iterations=r.iterations, solve_time=r.solve_time or time.perf_counter() - t0,
                          build_time=form.build_time, formulation=label, message=r.message)
        return form, r, info

    @staticmethod
    def tries_unconstrained(problem: ForceProblem, careful: bool = False) -> bool:
        """A first quick attempt of solver "auto" (exact cones or pyramids): it looks for the unconstrained optimum
        first."""
        return not careful and problem.options.solver.lower() == "auto"

    @staticmethod
    def result(form: ConicForm, r: ConicResult, info: SolverInfo,
               certified: tuple[dict[str, float], str] | None) -> BackendResult:
        """The backend's result from Clarabel's answer and (for a candidate: :func:`has_candidate`) its
        certificate (residuals, '' or what fails)."""
        if r.kind == "infeasible":
            return BackendResult(Status.INFEASIBLE, None, info)
        # a solved answer, or an unfinished one (numerical trouble near the tight tolerances): the certificate decides
        if certified is not None:
            residuals, failure = certified
            info.certificate = residuals
            if not failure:
                if r.kind == "error":
                    info.message = f"{r.message}, certified"
                info.maximized_margin = form.margin(r.x)
                return BackendResult(Status.OPTIMAL, form.force_map @ r.x + form.force_offset, info)
            if r.kind == "solved":
                info.message = f"optimality certificate failed: {failure}"
        return BackendResult(Status.SOLVER_ERROR, None, info)


def first_solve(form: ConicForm, time_limit: float) -> tuple[ConicResult, str]:
    """The first solve of a form for solver "auto", and the name of what answered: the objective's
    unconstrained minimizer when it meets every constraint (conic.unconstrained: exact, no iteration), else Clarabel
    with its quick settings."""
    r = unconstrained_optimum(form)
    if r is not None:
        return r, UNCONSTRAINED
    return solve_conic(form, time_limit), ClarabelBackend.name


def has_candidate(r: ConicResult) -> bool:
    """A solved or unfinished answer with a finite x: what the certificate judges."""
    return r.kind in ("solved", "error") and r.x is not None and bool(np.logical_and.reduce(np.isfinite(r.x), axis=None))
