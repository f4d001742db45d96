"""Random grasp documents for property tests, including exactly singular configurations."""

from __future__ import annotations

from typing import Any

import numpy as np

MODELS = ("point_frictionless", "point_friction", "soft_finger", "line", "plane")


def _unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def random_document(rng: np.random.Generator, *, max_fingers: int = 4, max_contacts: int = 6,
                    models: tuple[str, ...] = MODELS, singular: bool | None = None) -> dict[str, Any]:
    """A random hand (revolute and prismatic joints) with random contacts on finger links or the palm.

    With ``singular`` (default: a coin flip) the scene is made exactly degenerate in one of several ways:
    a repeated joint (redundancy), contacts sharing one point, all contacts on one line, or every finger
    parallel-axis (planar) so that out-of-plane motions vanish.
    """
    if singular is None:
        singular = bool(rng.integers(2))
    kind = int(rng.integers(4)) if singular else -1
    fingers = []
    planar_axis = _unit(rng)
    for i in range(int(rng.integers(0, max_fingers + 1))):
        joints = []
        for k in range(int(rng.integers(0, 5))):
            prismatic = rng.random() < 0.2
            axis = planar_axis if kind == 3 else _unit(rng)
            joint = {"name": f"f{i}j{k}", "type": "prismatic" if prismatic else "revolute", "axis": list(axis)}
            if not prismatic:
                joint["point"] = list(0.1 * rng.standard_normal(3))
            joints.append(joint)
        if kind == 0 and joints:
            dup = dict(joints[-1])
            dup["name"] = f"f{i}dup"
            joints.append(dup)
        fingers.append({"name": f"f{i}", "joints": joints})
    line_point, line_dir = 0.05 * rng.standard_normal(3), _unit(rng)
    shared_point = 0.05 * rng.standard_normal(3)
    contacts = []
    for c in range(int(rng.integers(1, max_contacts + 1))):
        model = str(rng.choice(models))
        if kind == 1:
            position = shared_point
        elif kind == 2:
            position = line_point + 0.05 * rng.standard_normal() * line_dir
        else:
            position = 0.05 * rng.standard_normal(3)
        contact = {"name": f"c{c}", "model": model, "position": list(position), "normal": list(_unit(rng)),
                   "direction": list(_unit(rng))}
        if model != "point_frictionless":
            contact["mu"] = float(rng.uniform(0.2, 1.2))
        if model == "soft_finger":
            contact["torsion"] = float(rng.uniform(0.001, 0.02))
        if model == "line":
            contact["length"] = float(rng.uniform(0.005, 0.05))
        if model == "plane":
            contact["half_extents"] = [float(rng.uniform(0.005, 0.03)), float(rng.uniform(0.005, 0.03))]
        with_joints = [f for f in fingers if f["joints"]]
        if with_joints and rng.random() < 0.8:
            finger = with_joints[int(rng.integers(len(with_joints)))]
            contact["finger"] = finger["name"]
            contact["link"] = int(rng.integers(1, len(finger["joints"]) + 1))
        contacts.append(contact)
    return {"object": {"origin": list(0.02 * rng.standard_normal(3))}, "hand": {"fingers": fingers},
            "contacts": contacts, "wrench": list(rng.standard_normal(6))}
