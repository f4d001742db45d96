"""Test helpers: array comparison that fails on NaN, subspace comparison, grasp builders."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from graspforce.schemas.to_solver import to_grasp
from graspforce.schemas.requests import REQUEST_MODELS
from graspforce.solver import Grasp, analyze


def without_timings(value):
    """A response document without its timings (they differ between two answers of one request)."""
    if isinstance(value, dict):
        return {k: without_timings(v) for k, v in value.items() if k != "timing" and not k.endswith("time_ms")}
    if isinstance(value, list):
        return [without_timings(v) for v in value]
    return value


def assert_close(actual, expected, *, rtol: float = 1e-9, atol: float = 1e-9, what: str = "") -> None:
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert not np.any(np.isnan(a)), f"{what}: NaN in result"
    np.testing.assert_allclose(a, e, rtol=rtol, atol=atol, err_msg=what)


def same_span(A: np.ndarray, B: np.ndarray, tol: float = 1e-7) -> bool:
    """True when the columns of A and B span the same subspace (both may be empty)."""
    if A.shape[1] != B.shape[1]:
        return False
    if A.shape[1] == 0:
        return True
    qa, _ = np.linalg.qr(A)
    qb, _ = np.linalg.qr(B)
    return bool(np.linalg.norm(qa @ qa.T - qb @ qb.T) < tol)


def request_of(document: dict[str, Any]):
    """A document validated by the request model of the endpoint it is written for (analyze when it splits a force,
    quality when it says how to measure, optimize otherwise)."""
    if "contact_forces" in document:
        operation = "analyze"
    elif "quality" in (document.get("options") or {}):
        operation = "quality"
    else:
        operation = "optimize"
    return REQUEST_MODELS[operation].model_validate(document)


def grasp_of(document: dict[str, Any]) -> Grasp:
    return to_grasp(request_of(document))


def analysis_of(document: dict[str, Any], **kwargs):
    return analyze(grasp_of(document), **kwargs)


def transform_document(document: dict[str, Any], rotation: np.ndarray, translation: np.ndarray, scale: float = 1.0) -> dict[str, Any]:
    """The same scene moved rigidly (x -> R x + t) and measured in a unit ``scale`` times smaller."""
    doc = copy.deepcopy(document)

    def point(p):
        return list(scale * (rotation @ np.asarray(p, dtype=float) + translation))

    def vector(v):
        return list(rotation @ np.asarray(v, dtype=float))

    doc.setdefault("object", {})
    doc["object"]["origin"] = point(doc["object"].get("origin", [0, 0, 0]))
    for finger in doc.get("hand", {}).get("fingers", []):
        for joint in finger["joints"]:
            joint["axis"] = vector(joint["axis"])
            if joint.get("point") is not None:
                joint["point"] = point(joint["point"])
    for c in doc["contacts"]:
        c["position"] = point(c["position"])
        c["normal"] = vector(c["normal"])
        if c.get("direction") is not None:
            c["direction"] = vector(c["direction"])
        if c.get("length") is not None:
            c["length"] = scale * c["length"]
        if c.get("torsion") is not None:
            c["torsion"] = scale * c["torsion"]
        if c.get("half_extents") is not None:
            c["half_extents"] = [scale * x for x in c["half_extents"]]
    if "wrench" in doc:
        w = np.asarray(doc["wrench"], dtype=float)
        doc["wrench"] = list(np.concatenate((rotation @ w[:3], scale * (rotation @ w[3:]))))
    return doc


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def rotation_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) [rad] of a rotation matrix R (3, 3): the inverse of Rodrigues' formula."""
    angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    if angle < 1e-12:
        return np.zeros(3)
    return angle / (2 * np.sin(angle)) * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
