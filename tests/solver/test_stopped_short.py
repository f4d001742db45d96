"""Answers where Clarabel stops short of the certificate and the polish's later rounds reach the optimum
(conic.polish.POLISH_ROUNDS): certified at the first attempt, equal to the independent cvxpy statement.

tests/data/stopped_short.jsonl holds fifteen such requests, four fingertips with line or plane contacts among soft and
point ones (lifted reduced forms), under random rigid motions, loads and options. The first nine (min_torque, from
`make batch-check`'s lines of seeds 17 to 199) took the careful attempts before the polish; the other six are
max_margin with soft rolling, point and plane contacts (seeds 12 and 20), whose least-squares stage holds every margin
within 3e-5 N of the best one, so that the cones leave the feasible set thin: Clarabel stopped short there at every
attempt (residuals of 1e-7 to 1e-3, outside the region where the first round's two Newton steps reach rounding), and
the first optimum stood, which is not unique. Reversed, those contacts now give the same forces."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import numpy as np
import pytest

import graspforce
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import to_grasp, to_options
from graspforce.solver import analyze
from graspforce.solver.conic import polish
from graspforce.solver.optimize.problem import ForceProblem
from graspforce.solver.optimize.solve import MARGIN_TIE_RTOL
from graspforce.solver.optimize.standard_form import force_reference
from tests.reference_socp import reference_solve
from tests.solver.test_refined_retry import OBJECTIVE_RTOL, assert_reference_optimum

LINES = (Path(__file__).parent.parent / "data" / "stopped_short.jsonl").read_bytes().splitlines()
MARGIN_LINES = [k for k, line in enumerate(LINES) if json.loads(line)["options"]["objective"] == "max_margin"]
#: The reversed statement's forces agree to this, relative to the largest force (a least-squares optimum on a thin
#: feasible set: its forces move by up to 1e6 times a change of its margin bound, which the best margin of the two
#: statements has at rounding).
REVERSED_RTOL = 1e-8


def _first_attempts(answer: dict) -> list[str]:
    """The attempts of each stage: the first stage's, and max_margin's least-squares stage's."""
    attempts = answer["solver"]["attempts"]
    stages = [attempts[0]]
    if len(attempts) > 1 and attempts[1].startswith("least-squares force within"):
        stages.append(attempts[1].split(" N: ", 1)[1])
    return stages


def _certified_at_first_attempts(index: int, answer: dict) -> bool:
    stages = 2 if index in MARGIN_LINES else 1
    return (answer["status"] == "optimal" and len(answer["solver"]["attempts"]) == stages
            and _first_attempts(answer) == ["clarabel/reduced: optimal"] * stages)


@pytest.mark.parametrize("index", range(len(LINES)))
def test_each_stage_is_certified_at_its_first_attempt(index):
    answer = graspforce.optimize(json.loads(LINES[index]))
    assert _certified_at_first_attempts(index, answer), answer["solver"]["attempts"]


#: The line whose first round reaches rounding since the compiled kernel assembles its Newton systems (its form is
#: wider than polish.COMPILED_MAX_WIDTH: LAPACK solves the kernel's systems, where numpy's assembly left it short).
ONE_ROUND_SUFFICES = {13}


def test_one_round_of_the_polish_leaves_them_short(monkeypatch):
    """Without the later rounds every other one of these lines takes the retries (or max_margin's first optimum
    stands)."""
    monkeypatch.setattr(polish, "POLISH_ROUNDS", 1)
    for index, line in enumerate(LINES):
        answer = graspforce.optimize(json.loads(line))
        assert _certified_at_first_attempts(index, answer) == (index in ONE_ROUND_SUFFICES), \
            answer["solver"]["attempts"]


@pytest.mark.parametrize("index", range(len(LINES)))
def test_the_optimum_is_the_reference_optimum(index):
    assert_reference_optimum(json.loads(LINES[index]))


@pytest.mark.parametrize("index", MARGIN_LINES)
def test_the_least_squares_stage_is_the_reference_least_squares_force(index):
    """max_margin's forces: the least ||f||^2 among those whose margins are within the tie of the best margin t*, as
    the cvxpy statement of min_force under that minimum friction margin gives it."""
    doc = json.loads(LINES[index])
    answer = graspforce.optimize(doc)
    request = OptimizeRequest.model_validate(doc)
    grasp = to_grasp(request)
    wrench = np.array(doc["wrench"], dtype=float)
    problem = ForceProblem.build(analyze(grasp), wrench, to_options(request, 10.0))
    t_star = answer["objective_value"]
    tie = MARGIN_TIE_RTOL * max(abs(t_star), force_reference(problem))
    options = doc["options"]
    status, _, f_ref = reference_solve(grasp, wrench, objective="min_force",
                                       max_normal=options.get("max_normal_force"),
                                       torque_limits=options.get("torque_limits"), min_margin=t_star - tie,
                                       strict=True)
    if status == "optimal_inaccurate":
        pytest.skip("cvxpy's solvers did not finish: no verdict")
    assert status == "optimal"
    f = np.array(answer["contact_forces"])
    assert abs(f @ f - f_ref @ f_ref) <= OBJECTIVE_RTOL * (f_ref @ f_ref)
    assert min(c["friction_margin"] for c in answer["contacts"]) >= t_star - tie * (1 + 1e-6)


@pytest.mark.parametrize("index", MARGIN_LINES)
def test_the_contacts_reversed_give_the_same_forces(index):
    doc = json.loads(LINES[index])
    for contact, slice_ in zip(doc["contacts"], graspforce.analyze(doc)["contact_slices"]):
        contact["direction"] = slice_["frame"]["t1"]  # a rigid frame, which the order of the contacts leaves
    reversed_ = copy.deepcopy(doc)
    reversed_["contacts"] = reversed_["contacts"][::-1]
    base, other = graspforce.optimize(doc), graspforce.optimize(reversed_)
    assert "first optimum stands" not in "; ".join(base["solver"]["attempts"] + other["solver"]["attempts"])
    forces = {c["name"]: np.array(c["force"]) for c in base["contacts"]}
    scale = max(np.abs(f).max() for f in forces.values())
    for contact in other["contacts"]:
        np.testing.assert_allclose(contact["force"], forces[contact["name"]], rtol=0, atol=REVERSED_RTOL * scale)
