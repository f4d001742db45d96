"""Optima are unique, so any formulation may be used: the same grasp with its contacts listed in another order, or
moved by a rigid motion and referred to another object origin, gives the same forces in the contact frames, for
every objective and both cone kinds (max_margin through its least-squares stage)."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import graspforce
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from tests.helpers import random_rotation, transform_document

#: The forces of equivalent requests agree to this, relative to the largest force: answers are polished to the
#: optimum (conic.polish; Clarabel's own were up to 2e-6 apart, and the mixed fingertips' pyramid min_force 2e-9).
#: Fig. 4 at min torque too, whose optimum of zero torques is found in closed form (an interior-point answer there
#: was only as precise as the solver's absolute tolerance, about 1e-5).
FORCE_RTOL = 1e-9

GRASPS = {**PAPER_GRASPS, "mixed_fingertips": lambda: fingertip_grasp(
    5, models=["soft_finger", "point_friction", "line", "soft_finger", "point_friction"],
    wrench=[0.3, -0.2, -2.0, 0.01, 0.0, 0.005]),
    # beyond 21 force components: the full formulation, polished too (its answers were up to 1.2e-7 apart before),
    # of point contacts under the Euclidean metric, and with lifted line and plane cones
    "20_fingertips": lambda: fingertip_grasp(20),
    "8_mixed_fingertips": lambda: fingertip_grasp(8, models=["soft_finger", "point_friction", "line", "soft_finger",
                                                            "point_friction", "plane", "line", "point_friction"])}
OBJECTIVES = {"min_torque": {}, "min_force": {}, "max_margin": {"max_normal_force": 10.0}}
#: Forms the polish leaves (a full form wider than standard_form.FULL_FORM_POLISH_MAX: 20 fingertips' pyramids,
#: 226 wide): Clarabel's own answers, 8.6e-9 apart at most here.
UNPOLISHED_RTOL = {("20_fingertips", "pyramid"): 1e-7}


def forces_by_contact(answer: dict) -> dict[str, np.ndarray]:
    return {c["name"]: np.array(c["force"]) for c in answer["contacts"]}


def moved_elsewhere(doc: dict, seed: int) -> dict:
    """The grasp under a rigid motion, its wrench the same load about a new origin 5 cm away."""
    rng = np.random.default_rng(seed)
    rotation, translation = random_rotation(rng), rng.normal(0, 0.2, 3)
    moved = transform_document(doc, rotation, translation)
    old_origin = np.asarray(moved["object"]["origin"])
    new_origin = old_origin + rng.normal(0, 0.05, 3)
    force = rotation @ np.asarray(doc["wrench"][:3])
    moment = rotation @ np.asarray(doc["wrench"][3:]) + np.cross(old_origin - new_origin, force)
    moved["object"]["origin"] = new_origin.tolist()
    moved["wrench"] = force.tolist() + moment.tolist()
    return moved


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
@pytest.mark.parametrize("objective", sorted(OBJECTIVES))
@pytest.mark.parametrize("name", sorted(GRASPS))
def test_equivalent_requests_give_the_same_forces(name, objective, cone):
    doc = GRASPS[name]()
    doc["options"] = {"objective": objective, "friction_cone": cone, **OBJECTIVES[objective]}
    # every contact names its t1 (a default t1 comes from the world axes, which a rigid motion does not carry along)
    frames = graspforce.analyze(doc)["contact_slices"]
    for contact, slice_ in zip(doc["contacts"], frames):
        contact["direction"] = slice_["frame"]["t1"]
    base = graspforce.optimize(doc)
    assert base["status"] == "optimal", base["message"]
    reference = forces_by_contact(base)
    scale = max(np.abs(f).max() for f in reference.values())
    rtol = UNPOLISHED_RTOL.get((name, cone), FORCE_RTOL)
    reversed_ = copy.deepcopy(doc)
    reversed_["contacts"] = reversed_["contacts"][::-1]
    for variant in (reversed_, moved_elsewhere(doc, 7)):
        answer = graspforce.optimize(variant)
        assert answer["status"] == "optimal", answer["message"]
        for contact, force in forces_by_contact(answer).items():
            np.testing.assert_allclose(force, reference[contact], rtol=0, atol=rtol * scale,
                                       err_msg=f"{name} {objective} {cone} {contact}")
        assert answer["objective_value"] == pytest.approx(base["objective_value"], rel=1e-7, abs=1e-12)


@pytest.mark.parametrize("cone", ["exact", "pyramid"])
def test_a_first_optimum_standing_without_its_second_stage_reports_the_margin_it_maximized(cone, monkeypatch):
    from graspforce.solver.optimize import solve
    from graspforce.solver.optimize.problem import ForceSolution, Objective, SolverInfo, Status

    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc["options"] = {"objective": "max_margin", "friction_cone": cone, "max_normal_force": 10.0}
    unique = graspforce.optimize(doc)
    first_stage = solve._optimum

    def second_stage_fails(problem, backend, start, deadline):
        if problem.options.objective is Objective.MIN_FORCE and problem.options.min_friction_margin > 0:
            return ForceSolution(Status.SOLVER_ERROR, problem, SolverInfo(name="test"), message="made to fail")
        return first_stage(problem, backend, start, deadline)

    monkeypatch.setattr(solve, "_optimum", second_stage_fails)
    standing = graspforce.optimize(doc)
    assert "the first optimum stands" in standing["solver"]["attempts"][-1]
    assert standing["objective_value"] == pytest.approx(unique["objective_value"], rel=1e-6)
    exact = min(c["friction_margin"] for c in standing["contacts"])
    if cone == "pyramid":  # the margin to the inscribed pyramids, below the exact cones' own
        assert standing["objective_value"] < exact - 1e-3 * abs(exact)
    else:
        assert standing["objective_value"] == pytest.approx(exact, rel=1e-6)
