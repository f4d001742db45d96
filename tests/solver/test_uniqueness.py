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

#: The forces of equivalent requests agree to this, relative to the largest force; an optimum whose objective is
#: ~0 (Fig. 4 at min torque: ||tau||^2 ~ 1e-14, the torque map's conditioning) is as precise as the solver's
#: absolute tolerance allows, about 1e-5 (FLAT_OPTIMUM_RTOL).
FORCE_RTOL = 1e-6
FLAT_OPTIMUM_RTOL = 1e-5

GRASPS = {**PAPER_GRASPS, "mixed_fingertips": lambda: fingertip_grasp(
    5, models=["soft_finger", "point_friction", "line", "soft_finger", "point_friction"],
    wrench=[0.3, -0.2, -2.0, 0.01, 0.0, 0.005])}
OBJECTIVES = {"min_torque": {}, "min_force": {}, "max_margin": {"max_normal_force": 10.0}}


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
    rtol = FLAT_OPTIMUM_RTOL if abs(base["objective_value"]) < 1e-9 else FORCE_RTOL
    reversed_ = copy.deepcopy(doc)
    reversed_["contacts"] = reversed_["contacts"][::-1]
    for variant in (reversed_, moved_elsewhere(doc, 7)):
        answer = graspforce.optimize(variant)
        assert answer["status"] == "optimal", answer["message"]
        for contact, force in forces_by_contact(answer).items():
            np.testing.assert_allclose(force, reference[contact], rtol=0, atol=rtol * scale,
                                       err_msg=f"{name} {objective} {cone} {contact}")
        assert answer["objective_value"] == pytest.approx(base["objective_value"], rel=1e-7, abs=1e-12)
