"""An "infeasible" answer is Clarabel's Farkas certificate, and a certificate held only to a tolerance rules out the
points within a radius, not all of them (solver.conic.clarabel_.TOL_INFEASIBLE)."""

import contextlib
import copy

import clarabel
import numpy as np
import orjson
import pytest

from graspforce.app.config import Settings
from graspforce.app.services import parse_request, request_analysis, run_item
from graspforce.schemas.examples import fig2_dexterous
from graspforce.schemas.requests import GraspRequest
from graspforce.schemas.to_solver import to_grasp, to_options
from graspforce.solver.conic import clarabel_
from graspforce.solver.optimize.problem import ForceProblem
from graspforce.solver.optimize.standard_form import build_conic_form
from tests.campaign import draw
from tests.reference_socp import violation_at

#: Campaign seed 264496: six contacts (points with and without friction, a soft finger, a line, two planes), no load,
#: a minimum normal force of 0.057 N and a minimum friction margin of 0.076 N on pyramids. Every force meeting them
#: is of order 1e5 N (the contacts nearly oppose each other), 4e6 times the problem's force scale.
FAR_FEASIBLE_SEED = 264496


def _answer(doc: dict, solver: str) -> dict:
    item = copy.deepcopy(doc)
    item["options"]["solver"] = solver
    answer = run_item("optimize", item, Settings())
    assert answer["ok"], answer["error"]
    return answer["result"]


@pytest.fixture()
def far_feasible():
    doc, reference = draw(FAR_FEASIBLE_SEED)
    assert doc["options"]["friction_cone"] == "pyramid" and not any(doc["wrench"])
    return doc, reference


@contextlib.contextmanager
def _infeasibility_tolerance(tolerance: float):
    """Clarabel's solves at another infeasibility tolerance inside the block; the settings and the cached solvers,
    which carry the settings they were built with, made anew on the way in and out."""
    def fresh():
        clarabel_._settings.cache_clear()
        clarabel_._local.__dict__.clear()

    saved = clarabel_.TOL_INFEASIBLE
    clarabel_.TOL_INFEASIBLE = tolerance
    fresh()
    try:
        yield
    finally:
        clarabel_.TOL_INFEASIBLE = saved
        fresh()


def test_a_program_feasible_only_far_out_is_answered_optimal(far_feasible):
    """The answer is optimal, its forces meet every constraint of the independent statement (tests.reference_socp:
    an exact-cone statement, whose cones hold the pyramids, so a pyramid-feasible force is feasible there) and HiGHS,
    which solves the pyramid QP by another method, reaches the same minimum."""
    doc, reference = far_feasible
    ours = _answer(doc, "auto")
    assert ours["status"] == "optimal", ours["solver"]["attempts"]
    forces = np.array(ours["contact_forces"])
    assert np.max(np.abs(forces)) > 1e4  # the far-out optimum, not a rescaled small one
    grasp = to_grasp(GraspRequest.model_validate(doc))
    assert violation_at(grasp, np.array(doc["wrench"], dtype=float), forces, **reference) <= 1e-8
    highs = _answer(doc, "highs")
    assert highs["status"] == "optimal"
    assert abs(ours["objective_value"] - highs["objective_value"]) <= 1e-6 * highs["objective_value"]


def test_at_clarabels_default_infeasibility_tolerance_the_same_program_is_called_infeasible(far_feasible):
    """What the tolerance guards against: at Clarabel's default (1e-8) the certificate, good for no more than 1.6e6
    times the force scale, is taken for a proof and the answer is "infeasible"."""
    doc, _ = far_feasible
    with _infeasibility_tolerance(1e-8):
        assert _answer(doc, "auto")["status"] == "infeasible"
    assert _answer(doc, "auto")["status"] == "optimal"  # and back


def test_an_infeasible_program_stays_infeasible_with_a_certificate_that_reaches_far():
    """A Fig. 2 grasp asked for a minimum normal force its torque limits cannot give: still infeasible, and Clarabel's
    certificate z of the form (A'z = 0, b'z < 0, z in the dual cones) rules out every point within 1e9 of the form's
    scale (|x| >= -b'z / |A'z| for any x with b - Ax in the cones)."""
    doc = fig2_dexterous()
    doc["options"] = {"min_normal_force": 50.0, "torque_limits": [0.5] * 9}
    answer = _answer(doc, "clarabel")
    assert answer["status"] == "infeasible"
    request = parse_request("optimize", orjson.dumps(doc))
    problem = ForceProblem.build(request_analysis(request, Settings()), np.asarray(request.wrench, dtype=float),
                                 to_options(request, 1.0))
    form = build_conic_form(problem)
    solution = clarabel_._new_solver(form, clarabel_._settings(1.0, True)).solve()
    assert solution.status == clarabel.SolverStatus.PrimalInfeasible
    z = np.array(solution.z)
    start = 0
    for kind, size in form.cones:  # z in the dual cones, to rounding
        part = z[start:start + size]
        if kind == "nonneg":
            assert part.min() >= -1e-12 * np.abs(z).max()
        elif kind == "soc":
            assert part[0] >= np.linalg.norm(part[1:]) - 1e-12 * np.abs(z).max()
        start += size
    radius = -(form.b @ z) / np.linalg.norm(form.A.to_scipy().T @ z)
    assert radius >= 1e9


def test_a_program_every_solve_stops_short_on_is_infeasible_where_its_elastic_program_says_so(monkeypatch):
    """Campaign seed 381403: both formulations stop 9e-7 and 2e-6 short of an optimality certificate and the fine
    regularization reaches MaxIterations, without an infeasibility certificate at 1e-12; the elastic program (every
    friction set, bound and limit relaxed, diagnose.py) is feasible and bounded and ends in an optimum where the
    friction set of contacts[3] gives 0.50 N. The answer is infeasible, naming it, as the independent cvxpy statement
    finds; without the elastic verdict it was solver_error. A problem on the feasibility boundary (seed 378082:
    nothing to relax) stays solver_error."""
    from tests.campaign import check, request
    from graspforce.solver.optimize import solve

    assert check(381403, Settings()) == ("compared (infeasible)", [])
    doc, _, _ = request(381403)
    answer = run_item("optimize", copy.deepcopy(doc), Settings())["result"]
    assert answer["status"] == "infeasible" and answer["solver"]["attempts"][-1] == "elastic: infeasible"
    assert [b["field"] for b in answer["blocking"]] == ["contacts[3]"]
    assert answer["blocking"][0]["violation"] == pytest.approx(0.496, abs=0.01)
    assert run_item("optimize", request(378082)[0], Settings())["result"]["status"] == "solver_error"
    monkeypatch.setattr(solve, "_elastic_verdict", lambda problem, solution, deadline, attempts: solution)
    assert run_item("optimize", copy.deepcopy(doc), Settings())["result"]["status"] == "solver_error"
