"""J against finite differences: move each joint by a small step and watch the contact point and link."""

import numpy as np
import pytest

from tests.helpers import grasp_of
from tests.random_grasps import random_document


def _rotate(v, axis, angle):
    """Rodrigues: rotate vector v about unit axis by angle [rad]."""
    axis = axis / np.linalg.norm(axis)
    return v * np.cos(angle) + np.cross(axis, v) * np.sin(angle) + axis * (axis @ v) * (1 - np.cos(angle))


@pytest.mark.parametrize("seed", range(25))
def test_jacobian_matches_finite_differences(seed):
    rng = np.random.default_rng(seed)
    doc = random_document(rng, singular=False)
    grasp = grasp_of(doc)
    finger_names = [f["name"] for f in doc["hand"]["fingers"]]
    offsets = np.cumsum([0] + [len(f["joints"]) for f in doc["hand"]["fingers"]])
    h = 1e-6
    J_fd = np.zeros_like(grasp.J)
    for spec, contact, s in zip(doc["contacts"], grasp.contacts, grasp.contact_slices):
        if spec.get("finger") is None:
            continue
        fi = finger_names.index(spec["finger"])
        joints = doc["hand"]["fingers"][fi]["joints"]
        forces, moments = contact.component_axes()
        for k in range(spec["link"]):
            joint = joints[k]
            axis = np.asarray(joint["axis"], float)
            axis = axis / np.linalg.norm(axis)
            p = contact.position
            if joint["type"] == "revolute":
                o = np.asarray(joint["point"], float)
                plus, minus = o + _rotate(p - o, axis, h), o + _rotate(p - o, axis, -h)
                rotation = axis  # link rotation per unit joint rate
            else:
                plus, minus = p + h * axis, p - h * axis
                rotation = np.zeros(3)
            velocity = (plus - minus) / (2 * h)
            col = offsets[fi] + k
            J_fd[s.start:s.start + forces.shape[0], col] = forces @ velocity
            J_fd[s.start + forces.shape[0]:s.stop, col] = moments @ rotation
    np.testing.assert_allclose(grasp.J, J_fd, atol=1e-8, rtol=1e-6)
