"""The spec a request hands to the solver: every field of every contact, finger and joint under its own name."""

from __future__ import annotations

import json

from graspforce.schemas.examples import fig2_dexterous
from graspforce.schemas.requests import OptimizeRequest
from graspforce.schemas.to_solver import grasp_spec


def test_every_contact_and_joint_field_reaches_the_spec_under_its_name():
    doc = fig2_dexterous()
    doc["contacts"][0].update(name="tip", direction=[0.0, 0.0, 1.0], stiffness=[1e3, 2e3, 3e3])
    doc["contacts"][1].update(model="soft_rolling", torsion=0.002, rolling=0.003)
    doc["contacts"][2].update(model="plane", direction=[1.0, 0.0, 0.0], half_extents=[0.01, 0.02], length=0.05)
    request = OptimizeRequest.model_validate_json(json.dumps(doc))
    spec = grasp_spec(request)
    for given, handed in zip(request.contacts, spec.contacts, strict=True):
        for name in handed._fields:
            assert getattr(handed, name) == getattr(given, name), name
    for given, handed in zip(request.hand.fingers, spec.hand.fingers, strict=True):
        assert handed.name == given.name
        for joint, handed_joint in zip(given.joints, handed.joints, strict=True):
            for name in handed_joint._fields:
                assert getattr(handed_joint, name) == getattr(joint, name), name
