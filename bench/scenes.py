"""Benchmark grasps: the paper's three figures and k-contact fingertip grasps on a sphere."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from schemas.examples import PAPER_GRASPS


def many_contact_document(k: int, seed: int = 0) -> dict[str, Any]:
    """k hard-finger contacts on a sphere (radius 0.04 m), three per 3R finger on its three links."""
    rng = np.random.default_rng(seed)
    fingers, contacts = [], []
    for i in range(math.ceil(k / 3)):
        u = rng.standard_normal(3)
        u /= np.linalg.norm(u)
        t = np.cross(u, rng.standard_normal(3))
        t /= np.linalg.norm(t)
        base = 0.12 * u + 0.02 * rng.standard_normal(3)
        fingers.append({"name": f"f{i}", "joints": [
            {"name": f"f{i}a", "type": "revolute", "axis": list(np.cross(u, t)), "point": list(base)},
            {"name": f"f{i}b", "type": "revolute", "axis": list(t), "point": list(base)},
            {"name": f"f{i}c", "type": "revolute", "axis": list(t), "point": list(0.08 * u)},
        ]})
        for link in (1, 2, 3):
            if len(contacts) == k:
                break
            v = u + 0.3 * rng.standard_normal(3)
            v /= np.linalg.norm(v)
            contacts.append({"name": f"c{len(contacts)}", "model": "point_friction", "position": list(0.04 * v),
                             "normal": list(-v), "mu": 0.8, "finger": f"f{i}", "link": link})
    return {"hand": {"fingers": fingers}, "contacts": contacts, "wrench": [0.0, 0.0, -2.0, 0.01, 0.0, 0.0],
            "options": {"objective": "min_torque"}}


def benchmark_documents() -> dict[str, dict[str, Any]]:
    docs = {name: make() for name, make in PAPER_GRASPS.items()}
    for k in (5, 20, 50):
        docs[f"{k}_contacts"] = many_contact_document(k)
    return docs
