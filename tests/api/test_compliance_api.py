"""contacts[].stiffness and joint_stiffness over HTTP: the compliance fields, raw matrices, bad input."""

import copy

import numpy as np
import pytest

from graspforce.schemas.examples import fig2_dexterous, fig2_compliant, fig3_intermediate
from graspforce.schemas.responses import AnalyzeResponse, OptimizeResponse


def test_default_answers_say_euclidean(client):
    body = client.post("/v1/optimize", json=fig2_dexterous()).json()
    assert body["metric"] == "euclidean" and body["compliance"] is None
    OptimizeResponse.model_validate(body)


@pytest.mark.parametrize("path", ["/v1/analyze", "/v1/optimize"])
def test_compliant_example_answers_with_the_compliance_model(client, path):
    doc = fig2_compliant()
    if path == "/v1/analyze":
        doc.pop("options", None)
    r = client.post(path, json=doc)
    assert r.status_code == 200, r.text
    body = r.json()
    (AnalyzeResponse if path == "/v1/analyze" else OptimizeResponse).model_validate(body)
    assert body["metric"] == "compliance"
    c = body["compliance"]
    Kg = np.array(c["grasp_stiffness"])
    W = np.array(body["matrices"]["W"])
    w = np.array(doc["wrench"])
    df = np.array(c["load_response"])
    np.testing.assert_allclose(W @ df + w, 0.0, atol=1e-9)
    np.testing.assert_allclose(Kg @ np.array(c["object_displacement"]), w, atol=1e-8)
    assert set(c["load_response_components"]) == {"active", "passive", "controllable_internal", "uncontrollable_internal"}


def test_batch_carries_compliance(client):
    r = client.post("/v1/batch/optimize", json={"requests": [fig2_compliant(), fig2_dexterous()]})
    items = r.json()["results"]
    assert [i["result"]["metric"] for i in items] == ["compliance", "euclidean"]


def test_raw_matrices_with_stiffness_name_joints_j0(client):
    analyzed = client.post("/v1/analyze", json=fig2_compliant()).json()
    doc = {"matrices": {"W": analyzed["matrices"]["W"], "J": analyzed["matrices"]["J"]},
           "contacts": [{"model": c["model"], "mu": c["mu"], "stiffness": c["stiffness"]} for c in fig2_compliant()["contacts"]],
           "joint_stiffness": {"j0": 5.0, "j4": 2.0}, "wrench": fig2_compliant()["wrench"]}
    body = client.post("/v1/analyze", json=doc).json()
    assert body["joint_names"][:2] == ["j0", "j1"]
    assert body["metric"] == "compliance"
    # the same joints stiffened in the geometric request give the same grasp stiffness
    geometric = fig2_compliant()
    names = analyzed["joint_names"]
    geometric["joint_stiffness"] = {names[0]: 5.0, names[4]: 2.0}
    expected = client.post("/v1/analyze", json=geometric).json()["compliance"]["grasp_stiffness"]
    np.testing.assert_allclose(body["compliance"]["grasp_stiffness"], expected, rtol=1e-10, atol=1e-9)


def _with(mutate):
    doc = copy.deepcopy(fig2_compliant())
    mutate(doc)
    return doc


BAD = [
    ("stiffness on some contacts only", lambda d: d["contacts"][1].pop("stiffness"), "contacts[1].stiffness",
     "every contact"),
    ("wrong number of values", lambda d: d["contacts"][0].__setitem__("stiffness", [1e3, 1e3]), "contacts[0].stiffness",
     "3 components"),
    ("zero stiffness", lambda d: d["contacts"][2].__setitem__("stiffness", [1e3, 0.0, 1e3]), "contacts[2].stiffness", ""),
    ("negative stiffness", lambda d: d["contacts"][2].__setitem__("stiffness", [1e3, -1.0, 1e3]), "contacts[2].stiffness", ""),
    ("unknown joint", lambda d: d.__setitem__("joint_stiffness", {"index_wrist": 3.0}), "joint_stiffness.index_wrist",
     "names no joint"),
    ("zero joint stiffness", lambda d: d.__setitem__("joint_stiffness", {"index_abd": 0.0}), "joint_stiffness", ""),
    ("joint stiffness without contact stiffness",
     lambda d: [c.pop("stiffness") for c in d["contacts"]], "joint_stiffness", "contacts[].stiffness"),
]


@pytest.mark.parametrize("label,mutate,field,text", BAD, ids=[b[0] for b in BAD])
def test_bad_stiffness_names_the_field(client, label, mutate, field, text):
    r = client.post("/v1/analyze", json=_with(mutate))
    assert r.status_code == 422, r.text
    errors = r.json()["errors"]
    assert any(e["field"].startswith(field) for e in errors), errors
    assert text in r.text


def test_stiffness_changes_the_optimum_only_through_the_metric(client):
    """Fig. 3 with a uniform stiffness: the same subspaces and optimum as without it."""
    plain = fig3_intermediate()
    uniform = copy.deepcopy(plain)
    for c in uniform["contacts"]:
        c["stiffness"] = [2e3] * (5 if c["model"] == "line" else 3)
    a = client.post("/v1/optimize", json=plain).json()
    b = client.post("/v1/optimize", json=uniform).json()
    assert b["metric"] == "compliance" and a["status"] == b["status"] == "optimal"
    assert abs(a["objective_value"] - b["objective_value"]) <= 1e-6 * a["objective_value"]
