"""The careful attempts (solve.settled): a quick reduced solve and the full formulation that both stop short of the
certificate get the reduced form once more with equilibration and iterative refinement, and then once more with a
finer static regularization of the KKT system.

tests/data/refined_retry.jsonl holds nine requests where both stop short, polish included (conic.polish): four
fingertips with line or plane contacts among soft and point ones (lifted reduced forms), under random rigid motions,
loads and options (`make batch-check` finds them among seeds 17 to 199's lines: 22 of them still take the careful
attempts, where before the polish 82 did). Each answer is either optimal and equal to the independent cvxpy statement
of the same problem, or solver_error: never an uncertified optimum. Since the polish, the fine regularization
certifies none of those 22 by itself: the one that reaches it stays solver_error.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import graspforce
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import to_grasp
from tests.reference_socp import reference_solve

LINES = (Path(__file__).parent.parent / "data" / "refined_retry.jsonl").read_bytes().splitlines()
#: The objective agrees with the cvxpy statement to this (relative), as every optimum of the service must.
OBJECTIVE_RTOL = 1e-7


def test_the_careful_attempts_certify_what_the_quick_ones_did_not():
    answers = [graspforce.optimize(line) for line in LINES]
    refined = [a for a in answers if a["status"] == "optimal"]
    # without the careful attempts every one of them is solver_error; the refined one certifies 8
    assert len(refined) >= 8
    fine = 0
    for answer in answers:
        attempts = answer["solver"]["attempts"]
        assert attempts[2].startswith("clarabel/reduced (refined): ")
        if len(attempts) == 4:  # the refined attempt stopped short too: the fine regularization's
            assert attempts[3].startswith("clarabel/reduced (refined, fine regularization): ")
            fine += 1
        else:
            assert len(attempts) == 3 and answer["status"] == "optimal"
        assert answer["status"] in ("optimal", "solver_error")
    assert fine >= 1  # the last attempt is made where the refined one stops short


@pytest.mark.parametrize("index", range(len(LINES)))
def test_a_refined_optimum_is_the_reference_optimum(index):
    doc = json.loads(LINES[index])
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
