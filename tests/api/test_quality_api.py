"""POST /v1/quality and the batch endpoints of every operation."""

import pytest

from graspforce.schemas.examples import PAPER_GRASPS, fig2_dexterous
from graspforce.schemas.responses import AnalyzeBatchResponse, QualityBatchResponse, QualityResponse

GRAVITY = [0, 0, -1.0, 0, 0, 0]


def _quality_doc(name="fig2_dexterous", **quality):
    doc = PAPER_GRASPS[name]()
    doc.pop("options", None)
    doc["options"] = {"quality": {"task_wrenches": [GRAVITY], **quality}}
    return doc


@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_paper_grasps(client, name):
    r = client.post("/v1/quality", json=_quality_doc(name))
    assert r.status_code == 200, r.text
    body = r.json()
    QualityResponse.model_validate(body)
    q = body["quality"]
    assert q["force_closure"] is True and q["epsilon"] > 0 and q["volume"] > 0
    assert q["task_resistance"][0]["status"] == "optimal" and q["task_resistance"][0]["max_scale"] > 0


def test_flat_hull_is_an_answer(client):
    doc = {"contacts": [{"model": "point_friction", "position": [0.03, 0, 0], "normal": [-1, 0, 0], "mu": 0.5},
                        {"model": "point_friction", "position": [-0.03, 0, 0], "normal": [1, 0, 0], "mu": 0.5}]}
    body = client.post("/v1/quality", json=doc).json()
    q = body["quality"]
    assert q["epsilon"] == 0.0 and q["volume"] == 0.0 and "flat" in q["message"] and q["force_closure"] is False


def test_raw_matrices_need_a_torque_scale(client):
    analyzed = client.post("/v1/analyze", json=fig2_dexterous()).json()
    doc = {"matrices": {"W": analyzed["matrices"]["W"], "J": analyzed["matrices"]["J"]},
           "contacts": [{"model": "point_friction", "mu": 0.6}] * 3}
    r = client.post("/v1/quality", json=doc)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "options.quality.torque_scale"
    doc["options"] = {"quality": {"torque_scale": 0.03}}
    raw = client.post("/v1/quality", json=doc).json()["quality"]
    geometric = client.post("/v1/quality", json=_quality_doc(torque_scale=0.03)).json()["quality"]
    assert raw["epsilon"] == pytest.approx(geometric["epsilon"], rel=1e-9)
    assert raw["closure_margin"] == pytest.approx(geometric["closure_margin"], rel=1e-7)


@pytest.mark.parametrize("quality,field", [
    ({"cone_edges": 2}, "options.quality.cone_edges"),
    ({"cone_edges": 65}, "options.quality.cone_edges"),
    ({"torque_scale": 0}, "options.quality.torque_scale"),
    ({"torque_scale": -1}, "options.quality.torque_scale"),
    ({"task_wrenches": [[0, 0, 1]]}, "options.quality.task_wrenches[0]"),
    ({"task_wrenches": [GRAVITY] * 33}, "options.quality.task_wrenches"),
    ({"max_normal_force": 0}, "options.quality.max_normal_force"),
    ({"edges": 8}, "options.quality.edges"),
])
def test_quality_options_are_validated_strictly(client, quality, field):
    doc = fig2_dexterous()
    doc["options"] = {"quality": quality}
    r = client.post("/v1/quality", json=doc)
    assert r.status_code == 422
    assert any(e["field"].startswith(field) for e in r.json()["errors"]), r.json()["errors"]


def test_quality_options_belong_to_quality(client):
    r = client.post("/v1/optimize", json=_quality_doc())
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "options.quality"


def test_batch_quality_and_analyze(client):
    bad = fig2_dexterous()
    bad["contacts"][0]["normal"] = [0, 0, 0]
    r = client.post("/v1/batch/quality", json={"requests": [_quality_doc(), bad, _quality_doc("fig4_power")]})
    body = QualityBatchResponse.model_validate(r.json())
    assert [item.ok for item in body.results] == [True, False, True]
    single = client.post("/v1/quality", json=_quality_doc()).json()["quality"]
    assert body.results[0].result.quality.epsilon == single["epsilon"]
    r = client.post("/v1/batch/analyze", json={"requests": [PAPER_GRASPS[n]() for n in sorted(PAPER_GRASPS)]})
    analyzed = AnalyzeBatchResponse.model_validate(r.json())
    assert [item.result.grasp_type for item in analyzed.results] == ["dexterous", "intermediate", "power"]
