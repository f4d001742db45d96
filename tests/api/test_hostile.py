"""Hostile and degenerate input: each a fast, clear 4xx or a correct answer — never a 500, never a hang."""

import json

import numpy as np
import pytest

from graspforce.schemas.examples import fig2_dexterous


def _problem(r, status):
    assert r.status_code == status, (r.status_code, r.text[:300])
    assert r.headers["content-type"] == "application/problem+json"
    return r.json()


def test_deeply_nested_json(client):
    body = "[" * 100_000 + "]" * 100_000
    r = client.post("/v1/analyze", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and "recursion" in r.json()["detail"]


def test_ten_thousand_contacts(client):
    contact = {"model": "point_frictionless", "position": [0, 0, 0], "normal": [0, 0, 1]}
    r = client.post("/v1/analyze", json={"contacts": [contact] * 10_000})
    assert r.status_code in (413, 422)
    if r.status_code == 422:
        assert r.json()["errors"][0]["field"] == "contacts"


def test_ten_thousand_column_matrices(client):
    n = 10_000
    body = {"matrices": {"W": [[0.0] * n] * 6, "J": [[0.0]] * n}, "contacts": [{"model": "point_frictionless"}] * n}
    r = client.post("/v1/analyze", content=json.dumps(body), headers={"content-type": "application/json"})
    assert r.status_code in (413, 422)


def test_settings_limits_name_the_field(client):
    from graspforce.app.config import Settings, settings_dependency
    from graspforce.app.main import app

    async def small() -> Settings:
        return Settings(max_contacts=2)

    app.dependency_overrides[settings_dependency] = small
    try:
        body = _problem(client.post("/v1/optimize", json=fig2_dexterous()), 422)
        assert body["errors"][0]["field"] == "contacts" and "GRASPFORCE_MAX_CONTACTS" in body["detail"]
    finally:
        app.dependency_overrides.clear()


def test_huge_but_finite_numbers_do_not_crash(client):
    doc = fig2_dexterous()
    doc["wrench"] = [1e300, 0, 0, 0, 0, 1e300]
    r = client.post("/v1/optimize", json=doc)
    assert r.status_code in (200, 422)
    if r.status_code == 200:
        assert r.json()["status"] in ("optimal", "infeasible", "solver_error", "unbalanceable")
    doc = fig2_dexterous()
    doc["contacts"][0]["position"] = [1e200, 0, 0]
    assert client.post("/v1/analyze", json=doc).status_code in (200, 422)


def test_wrong_content_type(client):
    r = client.post("/v1/analyze", content=json.dumps(fig2_dexterous()), headers={"content-type": "text/plain"})
    assert 400 <= r.status_code < 500


# --- degenerate but valid: correct answers, not errors -----------------------------------------------------

def test_zero_wrench(client):
    doc = fig2_dexterous()
    doc["wrench"] = [0.0] * 6
    body = client.post("/v1/optimize", json=doc).json()
    assert body["status"] == "optimal" and body["objective_value"] < 1e-10
    # the optimum f = 0 sits on every cone's apex; an interior-point answer approaches it to ~sqrt(tolerance)
    assert np.allclose(body["contact_forces"], 0.0, atol=1e-5)


def test_palm_only_grasp_m_zero(client):
    contacts = [{"model": "point_friction", "position": p, "normal": [0, 0, 1], "mu": 0.5}
                for p in ([0.03, 0.0, 0], [-0.03, 0.02, 0], [0.0, -0.03, 0])]
    body = client.post("/v1/optimize", json={"contacts": contacts, "wrench": [0, 0, -3, 0, 0, 0]}).json()
    assert body["m"] == 0 and body["joint_torques"] == [] and body["grasp_type"] in ("power", "intermediate")
    assert body["status"] == "optimal"
    f = np.array(body["contact_forces"])
    assert np.isclose(f[[0, 3, 6]].sum(), 3.0)  # the normals carry the weight


def test_finger_without_contact_and_singular_finger(client):
    doc = fig2_dexterous()
    doc["hand"]["fingers"].append({"name": "idle", "joints": [{"name": "idle1", "type": "revolute", "axis": [0, 0, 1],
                                                               "point": [0, 0, -0.2]}]})
    # the index finger's last two joints made coincident: a singular (rank-deficient) finger Jacobian
    joints = doc["hand"]["fingers"][0]["joints"]
    joints[2]["point"] = joints[1]["point"]
    body = client.post("/v1/optimize", json=doc).json()
    assert body["m"] == 10 and body["redundancy"] >= 1 and body["classes"]["redundant"]
    assert body["status"] in ("optimal", "infeasible")
    d = {k: v["dim"] for k, v in body["subspaces"].items()}
    assert sum(d.values()) == body["n"] and d["active"] + d["controllable_internal"] == body["ranks"]["J"]


def test_rank_deficient_raw_matrices(client):
    W = np.zeros((6, 3))
    W[2] = 1.0  # three frictionless pushes along z: rank W = 1
    J = np.zeros((3, 2))
    body = client.post("/v1/optimize", json={"matrices": {"W": W.tolist(), "J": J.tolist()},
                                             "contacts": [{"model": "point_frictionless"}] * 3,
                                             "wrench": [0, 0, -1, 0, 0, 0]}).json()
    assert body["ranks"] == {"W": 1, "J": 0, "A": 1} and body["indeterminacy"] == 5 and body["redundancy"] == 2
    assert body["status"] == "optimal"
    assert np.isclose(sum(body["contact_forces"]), 1.0)


def test_model_hand_errors_are_422(client):
    pytest.importorskip("pinocchio")
    from pathlib import Path

    urdf = (Path(__file__).parent.parent / "data" / "three_finger.urdf").read_text()
    base = {"hand": {"urdf": urdf}, "contacts": [{"model": "point_friction", "position": [0, 0.03, 0],
                                                   "normal": [0, -1, 0], "mu": 0.5, "link": "index_link3"}]}
    assert client.post("/v1/analyze", json=base).status_code == 200
    cases = [({"hand": {"urdf": "<robot name='x'><link"}}, "hand.urdf"),
             ({"hand": {"mjcf": "<mujoco><include file='other.xml'/></mujoco>"}}, "hand.mjcf"),
             ({"joint_positions": {"no_such_joint": 0.2}}, "joint_positions.no_such_joint"),
             ({"contacts": [dict(base["contacts"][0], link="no_link")]}, "contacts[0].link"),
             ({"hand": {"urdf": urdf, "fingers": [{"name": "f"}]}}, "hand")]
    for change, field in cases:
        r = client.post("/v1/analyze", json=dict(base, **change))
        body = _problem(r, 422)
        assert any(e["field"].startswith(field) for e in body["errors"]), (field, body["errors"])


def test_model_hand_joint_limit(client):
    pytest.importorskip("pinocchio")
    from pathlib import Path

    from graspforce.app.config import Settings, settings_dependency
    from graspforce.app.main import app

    urdf = (Path(__file__).parent.parent / "data" / "three_finger.urdf").read_text()

    async def few_joints() -> Settings:
        return Settings(max_joints=4)

    app.dependency_overrides[settings_dependency] = few_joints
    try:
        r = client.post("/v1/analyze", json={"hand": {"urdf": urdf}, "contacts": [
            {"model": "point_friction", "position": [0, 0.03, 0], "normal": [0, -1, 0], "mu": 0.5, "link": "index_link3"}]})
        body = _problem(r, 422)
        assert body["errors"][0]["field"] == "hand" and "9 joints" in body["detail"]
    finally:
        app.dependency_overrides.clear()
