"""What a planner author stumbles on: frames and world forces in answers, warnings, infeasibility explained,
precise errors, the front page. Each test reproduces one finding."""

import copy

import numpy as np
import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fig2_dexterous
from graspforce.schemas.responses import AnalyzeResponse, OptimizeResponse


def _jaw(flip_left=False, flip_right=False, mu=0.5):
    """Two prismatic jaws squeezing a box (half-width 3 cm), a 1 N load along -z."""
    left, right = [1.0, 0, 0], [-1.0, 0, 0]
    return {"hand": {"fingers": [
        {"name": "l", "joints": [{"name": "l_slide", "type": "prismatic", "axis": [1, 0, 0]}]},
        {"name": "r", "joints": [{"name": "r_slide", "type": "prismatic", "axis": [-1, 0, 0]}]}]},
        "contacts": [
            {"name": "left", "model": "soft_finger", "position": [-0.03, 0, 0], "mu": mu, "torsion": 0.005,
             "normal": [-x for x in left] if flip_left else left, "finger": "l"},
            {"name": "right", "model": "soft_finger", "position": [0.03, 0, 0], "mu": mu, "torsion": 0.005,
             "normal": [-x for x in right] if flip_right else right, "finger": "r"}],
        "wrench": [0, 0, -1.0, 0, 0, 0]}


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_frames_and_world_forces_balance_the_load(client, name):
    """Every contact says its frame; the world-frame forces and moments, summed about the origin, balance w."""
    doc = PAPER_GRASPS[name]()
    body = client.post("/v1/optimize", json=doc).json()
    OptimizeResponse.model_validate(body)
    total = np.array(doc["wrench"], dtype=float)
    for contact, spec, slice_ in zip(body["contacts"], doc["contacts"], body["contact_slices"]):
        frame = contact["frame"]
        assert frame == slice_["frame"]
        n, t1, t2 = (np.array(frame[k]) for k in ("n", "t1", "t2"))
        np.testing.assert_allclose(n, np.array(spec["normal"]) / np.linalg.norm(spec["normal"]), atol=1e-12)
        np.testing.assert_allclose(np.cross(n, t1), t2, atol=1e-12)
        force, moment = np.array(contact["force_world"]), np.array(contact["moment_world"])
        f = contact["force"]
        np.testing.assert_allclose(force, f[0] * n + f[1] * t1 + f[2] * t2, atol=1e-12)
        r = np.array(spec["position"]) - np.array(doc["object"]["origin"])
        total += np.concatenate((force, np.cross(r, force) + moment))
    np.testing.assert_allclose(total, 0.0, atol=1e-8)


def test_min_torque_at_the_friction_limit_warns_and_min_friction_margin_cures_it(client):
    body = client.post("/v1/optimize", json=fig2_dexterous()).json()
    warning = [w for w in body["warnings"] if w["code"] == "at_friction_limit"]
    assert warning and set(warning[0]["contacts"]) == {0, 1, 2}
    assert "min_friction_margin" in warning[0]["message"]
    doc = fig2_dexterous()
    doc["options"]["min_friction_margin"] = 0.05
    safe = client.post("/v1/optimize", json=doc).json()
    assert safe["status"] == "optimal"
    assert min(c["friction_margin"] for c in safe["contacts"]) >= 0.05 - 1e-7
    assert safe["objective_value"] > body["objective_value"]


@pytest.mark.parametrize("objective", ["min_torque", "min_force", "max_margin"])
def test_min_friction_margin_matches_reference(objective):
    from graspforce.solver import analyze
    from graspforce.solver.optimize import Objective, OptimizeOptions, optimize
    from tests.helpers import grasp_of
    from tests.reference_socp import reference_solve
    for name in ("fig2_dexterous", "fig3_intermediate"):
        doc = PAPER_GRASPS[name]()
        grasp, wrench = grasp_of(doc), np.array(doc["wrench"])
        options = OptimizeOptions(objective=Objective(objective), min_friction_margin=0.3,
                                  max_normal_force=20.0 if objective == "max_margin" else None)
        ours = optimize(analyze(grasp), wrench, options)
        status, value, _ = reference_solve(grasp, wrench, objective=objective, min_margin=0.3,
                                           max_normal=options.max_normal_force)
        assert ours.status.value == status == "optimal", (name, ours.message)
        assert abs(ours.objective_value - value) <= 1e-6 * abs(value) + 1e-9
        assert ours.margins.min() >= 0.3 - 1e-7


def test_impossible_min_friction_margin_is_infeasible_and_says_so(client):
    doc = fig2_dexterous()
    doc["options"].update({"min_friction_margin": 5.0, "max_normal_force": 2.0})
    body = client.post("/v1/optimize", json=doc).json()
    assert body["status"] == "infeasible" and body["blocking"]


def test_single_frictionless_push_warns_that_the_object_is_not_restrained(client):
    doc = {"hand": {"fingers": [{"name": "f", "joints": [{"name": "slide", "type": "prismatic", "axis": [0, 0, 1]}]}]},
           "contacts": [{"model": "point_frictionless", "position": [0, 0, -0.02], "normal": [0, 0, 1], "finger": "f"}],
           "wrench": [0, 0, -1, 0, 0, 0]}
    body = client.post("/v1/analyze", json=doc).json()
    assert body["grasp_type"] == "dexterous" and body["indeterminacy"] == 5
    assert any(w["code"] == "indeterminate_grasp" and "not restrained" in w["message"] for w in body["warnings"])


def test_both_normals_flipped_warn(client):
    body = client.post("/v1/optimize", json=_jaw(flip_left=True, flip_right=True)).json()
    assert body["status"] == "optimal"  # pulling on both sides balances too: answer it, but say so
    flipped = [w for w in body["warnings"] if w["code"] == "normal_points_away"]
    assert flipped and flipped[0]["contacts"] == [0, 1]
    assert not [w for w in client.post("/v1/optimize", json=_jaw()).json()["warnings"] if w["code"] == "normal_points_away"]


def test_one_flipped_normal_is_infeasible_and_names_the_contact(client):
    body = client.post("/v1/optimize", json=_jaw(flip_right=True)).json()
    assert body["status"] == "infeasible"
    named = {b["contact"] for b in body["blocking"] if b["constraint"] == "friction"}
    assert "right" in named or "left" in named
    assert "friction set of contacts[" in body["message"]
    assert any(w["code"] == "normal_points_away" and w["contacts"] == [1] for w in body["warnings"])


def test_torque_limits_that_block_are_named(client):
    doc = _jaw()
    doc["options"] = {"torque_limits": [0.5, 5.0]}
    body = client.post("/v1/optimize", json=doc).json()
    assert body["status"] == "infeasible"
    assert body["blocking"][0]["field"] == "options.torque_limits[0]" and body["blocking"][0]["joint"] == "l_slide"


def test_palm_contact_in_a_fingered_hand_warns(client):
    doc = PAPER_GRASPS["fig4_power"]()
    body = client.post("/v1/analyze", json=doc).json()
    palm = [w for w in body["warnings"] if w["code"] == "palm_contact"]
    assert palm and palm[0]["contacts"] == [3]
    AnalyzeResponse.model_validate(body)


@pytest.mark.parametrize("mutate,field,text", [
    (lambda d: d["contacts"][0].__setitem__("link", 40), "contacts[0].link", "between 1 and 3 (the joints of finger"),
    (lambda d: d["contacts"][0].__setitem__("link", [1]), "contacts[0].link", "link number"),
    (lambda d: d["contacts"][0].pop("mu"), "contacts[0].mu", "is required for a point_friction contact"),
    (lambda d: d["hand"]["fingers"][0]["joints"][1].pop("point"), "hand.fingers[0].joints[1].point", "revolute"),
])
def test_errors_name_the_exact_field_in_the_grasps_terms(client, mutate, field, text):
    doc = copy.deepcopy(fig2_dexterous())
    mutate(doc)
    r = client.post("/v1/optimize", json=doc)
    assert r.status_code == 422
    errors = r.json()["errors"]
    assert [e["field"] for e in errors] == [field]
    assert text in errors[0]["message"]
    for leak in ("constrained-", "Value error", "function-", "InvalidGraspError"):
        assert leak not in r.text


@pytest.mark.parametrize("call,status", [
    (lambda c: c.get("/v1/nothing"), 404),
    (lambda c: c.post("/v1/optimize", content=b"{}", headers={"content-type": "text/plain"}), 415),
    (lambda c: c.post("/v1/optimize", content=b"x" * (3 * 1024 * 1024), headers={"content-type": "application/json"}), 413),
    (lambda c: c.get("/v1/optimize"), 405),
])
def test_every_4xx_has_an_errors_list(client, call, status):
    r = call(client)
    assert r.status_code == status
    body = r.json()
    assert isinstance(body["errors"], list) and body["errors"] and body["errors"][0]["message"]


def test_front_page_redirects_to_the_docs(client):
    r = client.get("/", follow_redirects=False)
    assert r.status_code in (302, 307) and r.headers["location"] == "/docs"
