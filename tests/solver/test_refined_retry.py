"""The careful attempts (solve.settled): a quick reduced solve and the full formulation that both stop short of the
certificate get the reduced form once more with equilibration and iterative refinement, and then once more with a
finer static regularization of the KKT system; a full solve first (a wide grasp) and the reduced one get the full form
once more, finely regularized (its first solve is equilibrated already).

Since the polish takes up to POLISH_ROUNDS rounds (conic.polish), hardly a line reaches them: one in 116,640 of
`make batch-check`'s generator at seed 12, none in as many at seeds 20 and 21 (before, 160 at seed 12).
tests/data/refined_retry.jsonl holds that line and three more that reach them: max_margin on four fingertips with
soft rolling, point and plane contacts under a torque limit or a normal-force cap, whose least-squares stage holds
every margin within 3e-5 N of the best one, so that the cones leave the feasible set thin. The first was certified
at the refined attempt; since the compiled KKT kernels its best margin differs in the last bits and its
least-squares stage is certified at the first attempt (REACHES_THEM_NO_MORE). The other three (the grasps of seed
12 and 20 lines with their contacts in reverse order) stop short at every attempt, and their first optimum stands,
reported as such. The fifth is seed 12's line that reaches them now (line 46,151 of 116,640), certified at the
refined attempt. Each answer is either optimal and its objective equal to the independent cvxpy statement of the
same problem, or solver_error: never an uncertified optimum. Which line reaches which attempt moves with the last
bits of an answer, so the attempts before the refined one are also made to fail, to show that it certifies.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import graspforce
import graspforce.solver.optimize.clarabel_ as clarabel_module
from graspforce.schemas.examples import fingertip_grasp
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import to_grasp
from graspforce.solver.conic import ConicResult
from tests.reference_socp import reference_solve

DATA = Path(__file__).parent.parent / "data"
LINES = (DATA / "refined_retry.jsonl").read_bytes().splitlines()
#: The objective agrees with the cvxpy statement to this (relative), as every optimum of the service must.
OBJECTIVE_RTOL = 1e-7
REFINED = "clarabel/reduced (refined): "
FINE = "clarabel/reduced (refined, fine regularization): "


def _attempts(answer: dict) -> str:
    """Every attempt of an answer, its least-squares stage's included, as one text."""
    return "; ".join(answer["solver"]["attempts"])


#: The line that reached the careful attempts until the compiled KKT kernels (certified at the refined one), whose
#: least-squares stage is now certified at its first attempt.
REACHES_THEM_NO_MORE = 0


def test_the_careful_attempts_are_made_where_the_quick_ones_stop_short():
    answers = [graspforce.optimize(line) for line in LINES]
    for index, answer in enumerate(answers):
        attempts = _attempts(answer)
        if index == REACHES_THEM_NO_MORE:
            assert REFINED not in attempts and answer["status"] == "optimal", attempts
            continue
        assert REFINED in attempts
        if REFINED + "optimal" not in attempts:  # the refined attempt stopped short too: the fine one is the last
            assert FINE in attempts
            assert "the first optimum stands" in attempts
        else:
            assert FINE not in attempts
        assert answer["status"] in ("optimal", "solver_error")
    assert REFINED + "optimal" in _attempts(answers[-1])


@pytest.mark.parametrize("index", range(len(LINES)))
def test_a_careful_optimum_is_the_reference_optimum(index):
    assert_reference_optimum(json.loads(LINES[index]))


def assert_reference_optimum(doc: dict) -> None:
    """The answer's objective (max_margin: the best margin) is the independent cvxpy statement's."""
    answer = graspforce.optimize(doc)
    if answer["status"] != "optimal":
        pytest.skip("not certified: solver_error, as it should be then")
    grasp = to_grasp(OptimizeRequest.model_validate(doc))
    options = doc["options"]
    status, value, _ = reference_solve(grasp, np.array(doc["wrench"], dtype=float), objective=options["objective"],
                                       min_normal=options.get("min_normal_force", 0.0),
                                       max_normal=options.get("max_normal_force"),
                                       torque_limits=options.get("torque_limits"),
                                       min_margin=options.get("min_friction_margin", 0.0), strict=True)
    if status == "optimal_inaccurate":
        pytest.skip("cvxpy's solvers did not finish: no verdict")
    assert status == "optimal"
    assert abs(answer["objective_value"] - value) <= OBJECTIVE_RTOL * abs(value) + 1e-12, (answer["objective_value"],
                                                                                          value)


#: Which careful attempt is let finish (the attempts before it are made to stop short), and the attempts made then.
CAREFUL_ATTEMPTS = {
    "refined": (lambda careful, fine: careful, ["clarabel/reduced", "clarabel/full", "clarabel/reduced (refined)"],
                REFINED),
    "fine": (lambda careful, fine: fine, ["clarabel/reduced", "clarabel/full", "clarabel/reduced (refined)",
                                          "clarabel/reduced (refined, fine regularization)"], FINE),
}


@pytest.mark.parametrize("finishing", sorted(CAREFUL_ATTEMPTS))
def test_a_careful_attempt_certifies_what_the_attempts_before_it_did_not(finishing, monkeypatch):
    """Which line of the generator's reaches which careful attempt moves with an answer's last bits (none reaches the
    fine regularization and is certified there), so the attempts before the one tested are made to fail: its answer
    is then the optimum the quick attempt finds (both polished to rounding), and no later attempt is made."""
    finishes, expected_attempts, label = CAREFUL_ATTEMPTS[finishing]
    doc = fingertip_grasp(4, models=["soft_finger", "point_friction", "line", "plane"])
    doc["options"] = {"objective": "min_torque"}
    expected = graspforce.optimize(doc)
    assert expected["status"] == "optimal" and len(expected["solver"]["attempts"]) == 1
    solve = clarabel_module.solve_conic

    def only_it_finishes(form, time_limit, careful=False, fine=False):
        if finishes(careful, fine):
            return solve(form, time_limit, careful, fine)
        return ConicResult("error", None, None, None, 0, 0.0, "NumericalError")

    monkeypatch.setattr(clarabel_module, "solve_conic", only_it_finishes)
    answer = graspforce.optimize(doc)
    attempts = answer["solver"]["attempts"]
    assert [a.split(": ")[0] for a in attempts] == expected_attempts
    assert attempts[-1] == label + "optimal" and answer["status"] == "optimal"
    scale = np.abs(expected["contact_forces"]).max()
    np.testing.assert_allclose(answer["contact_forces"], expected["contact_forces"], rtol=0, atol=1e-9 * scale)


FULL_FINE = "clarabel/full (refined, fine regularization): "


def test_a_full_form_first_gets_its_fine_regularization_once(monkeypatch):
    """A grasp wide enough for the full formulation first (eight fingertips: 24 components) whose full and reduced
    solves both stop short gets the full form once more, finely regularized (its quick solve is equilibrated
    already, so no refined attempt without it), and its answer is the quick attempt's optimum."""
    doc = fingertip_grasp(8)
    doc["options"] = {"objective": "min_force"}
    expected = graspforce.optimize(doc)
    assert expected["status"] == "optimal" and expected["solver"]["attempts"] == ["clarabel/full: optimal"]
    solve = clarabel_module.solve_conic

    def only_fine_finishes(form, time_limit, careful=False, fine=False):
        if fine:
            return solve(form, time_limit, careful, fine)
        return ConicResult("error", None, None, None, 0, 0.0, "NumericalError")

    monkeypatch.setattr(clarabel_module, "solve_conic", only_fine_finishes)
    answer = graspforce.optimize(doc)
    attempts = answer["solver"]["attempts"]
    assert [a.split(": ")[0] for a in attempts] == ["clarabel/full", "clarabel/reduced",
                                                    "clarabel/full (refined, fine regularization)"]
    assert attempts[-1] == FULL_FINE + "optimal" and answer["status"] == "optimal"
    scale = np.abs(expected["contact_forces"]).max()
    np.testing.assert_allclose(answer["contact_forces"], expected["contact_forces"], rtol=0, atol=1e-9 * scale)


@pytest.mark.parametrize("seed, verdict", [(322129, "optimal"), (321278, "infeasible")])
def test_full_forms_clarabel_stops_short_on_are_answered_finely_regularized(seed, verdict):
    """Campaign seeds 322129 and 321278: six contacts with planes (26 and 24 components, a compliance metric) whose
    full and reduced solves stop with NumericalError or a certificate 2e-6 short. The fine regularization of the full
    form answers them as the independent cvxpy statement does: the optimum to 2e-10, the infeasibility (before:
    solver_error both)."""
    from graspforce.app.config import Settings
    from tests.campaign import check

    assert check(seed, Settings()) == (f"compared ({verdict})", [])
