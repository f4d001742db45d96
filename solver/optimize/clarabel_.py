"""Clarabel, called directly on the conic standard form (the default for exact friction cones)."""

from __future__ import annotations

import time

import numpy as np

from ..conic import ConicForm, ConicResult, solve_conic
from ..conic.interior_point import INTERIOR_POINT, interior_point_many, takes_interior_point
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
    (conic.unconstrained), and else, for a small dense form, graspforce's own interior-point solve
    (conic.interior_point): Clarabel is called only where neither gives a certified answer."""

    name = "clarabel"
    cone_types = ("exact",)

    def __init__(self, interior_point: bool = True) -> None:
        #: whether a first attempt may take the interior-point answer (False: a retry's or a reference's Clarabel)
        self.interior_point = interior_point

    def solve(self, problem: ForceProblem, formulation: str | None = None,
              pyramid_edges: int | None = None, careful: bool = False, fine: bool = False) -> BackendResult:
        form, answer, info = self.run(problem, formulation, pyramid_edges, careful=careful, fine=fine)
        answer, certified = judged(form, answer)
        if info.name == INTERIOR_POINT and not passed(certified):
            form, answer, info, certified = self.clarabel_instead(problem, form, answer, info, certified, formulation,
                                                                  pyramid_edges, careful, fine)
        return self.result(form, answer, info, certified)

    def clarabel_instead(self, problem: ForceProblem, form: ConicForm, answer: ConicResult, info: SolverInfo,
                         certified: tuple[dict[str, float], str] | None, formulation: str | None = None,
                         pyramid_edges: int | None = None, careful: bool = False,
                         fine: bool = False) -> tuple[ConicForm, ConicResult, SolverInfo, tuple | None]:
        """(form, answer, info, certificate) of Clarabel's solve of ``form``, judged, in place of the interior-point
        ``answer`` whose certificate failed (``certified``); its info lists the replaced attempt first
        (:func:`replaced_attempt`). A single problem (:meth:`solve`) and a batch's (optimize.batch) both come here."""
        replaced = replaced_attempt(info, answer, certified)
        form, answer, info = self.run(problem, formulation, pyramid_edges, form=form, careful=careful, fine=fine,
                                      unconstrained=(None,), interior=(None,))
        info.replaced = replaced
        answer, certified = judged(form, answer)
        return form, answer, info, certified

    def run(self, problem: ForceProblem, formulation: str | None = None, pyramid_edges: int | None = None,
            form: ConicForm | None = None, careful: bool = False, fine: bool = False,
            unconstrained: tuple[ConicResult | None] | None = None,
            interior: tuple[ConicResult | None] | None = None) -> tuple[ConicForm, ConicResult, SolverInfo]:
        """The form (``form``: built already) and its answer, not yet judged (:meth:`result` does, with the answer's
        certificate): for solver "auto" and a first attempt, the unconstrained optimum or else (a backend made with
        ``interior_point``) the interior-point answer where the form takes one (:meth:`solve` and the batch call
        Clarabel when that answer's certificate fails); else Clarabel's (``careful``, ``fine``: see
        conic.solve_conic). ``unconstrained``, ``interior``: (the form's unconstrained optimum or None,) and (its
        interior-point answer or None,) when they were looked for already (the batch's stacked passes; (None,) each
        for Clarabel's answer)."""
        if form is None:
            form = build_conic_form(problem, formulation, pyramid_edges=pyramid_edges)
        t0 = time.perf_counter()
        first = self.tries_unconstrained(problem, careful or fine)
        if unconstrained is None:
            unconstrained = (unconstrained_optimum(form) if first else None,)
        if interior is None:
            interior = (interior_point_many([form])[0] if first and self.interior_point and pyramid_edges is None
                        and unconstrained[0] is None and takes_interior_point(form) else None,)
        if unconstrained[0] is not None:
            r, name = unconstrained[0], UNCONSTRAINED
        elif interior[0] is not None:
            r, name = interior[0], INTERIOR_POINT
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
        first, and then (a form that takes one) for the interior-point answer."""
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
    unconstrained minimizer when it meets every constraint (conic.unconstrained: exact, no iteration), else the
    interior-point answer where the form takes one and it converged, else Clarabel with its quick settings."""
    r = unconstrained_optimum(form)
    if r is not None:
        return r, UNCONSTRAINED
    if takes_interior_point(form):
        r = interior_point_many([form])[0]
        if r.kind == "solved":
            return r, INTERIOR_POINT
    return solve_conic(form, time_limit), ClarabelBackend.name


def has_candidate(r: ConicResult) -> bool:
    """A solved or unfinished answer with a finite x: what the certificate judges."""
    return r.kind in ("solved", "error") and r.x is not None and bool(np.logical_and.reduce(np.isfinite(r.x), axis=None))


def judged(form: ConicForm, r: ConicResult) -> tuple[ConicResult, tuple[dict[str, float], str] | None]:
    """(the answer, polished where it is polishable, and its certificate), or (``r``, None) when it is no candidate
    (:func:`has_candidate`)."""
    if not has_candidate(r):
        return r, None
    return certified_answers([form], [r])[0]


def passed(certified: tuple[dict[str, float], str] | None) -> bool:
    """Whether a certificate (residuals, '' or what fails) is there and passed."""
    return certified is not None and not certified[1]


def replaced_attempt(info: SolverInfo, r: ConicResult, certified: tuple[dict[str, float], str] | None) -> str:
    """The attempts entry of an interior-point answer that Clarabel replaces: why it was not taken (what its
    certificate failed, or the method's own status when it gave no candidate)."""
    return f"{info.name}/{info.formulation}: not certified ({certified[1] if certified else r.message})"
