"""A catalogue of bad requests: each a 4xx problem+json naming the field, never a 500."""

import copy

import pytest

from graspforce.schemas.examples import fig2_dexterous


def _mutate(path, value):
    def apply(doc):
        target = doc
        for key in path[:-1]:
            target = target[key]
        if value is _DELETE:
            del target[path[-1]]
        else:
            target[path[-1]] = value
        return doc
    return apply


_DELETE = object()

CATALOGUE = [
    ("zero normal", _mutate(["contacts", 0, "normal"], [0, 0, 0]), "contacts[0].normal"),
    ("short position", _mutate(["contacts", 1, "position"], [0, 0]), "contacts[1].position"),
    ("negative mu", _mutate(["contacts", 2, "mu"], -0.5), "contacts[2].mu"),
    ("missing mu", _mutate(["contacts", 2, "mu"], _DELETE), "contacts[2]"),
    ("unknown model", _mutate(["contacts", 0, "model"], "sticky"), "contacts[0].model"),
    ("link out of range", _mutate(["contacts", 0, "link"], 7), "contacts[0].link"),
    ("unknown finger", _mutate(["contacts", 0, "finger"], "pinky"), "contacts[0].finger"),
    ("zero joint axis", _mutate(["hand", "fingers", 0, "joints", 1, "axis"], [0, 0, 0]), "hand.fingers[0].joints[1].axis"),
    ("revolute without point", _mutate(["hand", "fingers", 0, "joints", 1, "point"], _DELETE), "hand.fingers[0].joints[1]"),
    ("bad joint type", _mutate(["hand", "fingers", 0, "joints", 0, "type"], "ball"), "hand.fingers[0].joints[0].type"),
    ("short wrench", _mutate(["wrench"], [0, 0, 1]), "wrench"),
    ("string in wrench", _mutate(["wrench"], [0, 0, "a", 0, 0, 0]), "wrench[2]"),
    ("unknown objective", _mutate(["options", "objective"], "min_fun"), "options.objective"),
    ("two pyramid edges", _mutate(["options", "pyramid_edges"], 2), "options.pyramid_edges"),
    ("wrong torque limit count", _mutate(["options", "torque_limits"], [1.0, 2.0]), "options.torque_limits"),
    ("max_margin unbounded", _mutate(["options", "objective"], "max_margin"), "options.objective"),
    ("unknown solver", _mutate(["options", "solver"], "cplexx"), "options.solver"),
    ("qp solver on exact cone", _mutate(["options", "solver"], "osqp"), "options.solver"),
    ("unknown field", _mutate(["frobnicate"], 1), "frobnicate"),
    ("no contacts", _mutate(["contacts"], []), "contacts"),
    ("direction parallel to normal", _mutate(["contacts", 0, "direction"], [0, -1, 0]), "contacts[0].direction"),
    ("rank tolerance 0", _mutate(["options", "rank_tolerance"], 0), "options.rank_tolerance"),
    ("contact_forces on optimize", _mutate(["contact_forces"], [0.0] * 9), "contact_forces"),
]


@pytest.mark.parametrize("label,mutate,field", CATALOGUE, ids=[c[0] for c in CATALOGUE])
def test_bad_request_names_its_field(client, label, mutate, field):
    doc = mutate(copy.deepcopy(fig2_dexterous()))
    r = client.post("/v1/optimize", json=doc)
    assert r.status_code == 422, (label, r.status_code, r.text[:300])
    assert r.headers["content-type"] == "application/problem+json"
    body = r.json()
    assert {"type", "title", "status", "detail"} <= set(body) and body["status"] == 422
    assert any(e["field"] == field or e["field"].startswith(field) for e in body["errors"]), body["errors"]


def test_duplicate_names(client):
    doc = fig2_dexterous()
    doc["contacts"][1]["name"] = doc["contacts"][0]["name"]
    r = client.post("/v1/analyze", json=doc)
    assert r.status_code == 422 and "unique" in r.json()["detail"]
    doc = fig2_dexterous()
    doc["hand"]["fingers"][1]["joints"][0]["name"] = doc["hand"]["fingers"][0]["joints"][0]["name"]
    assert client.post("/v1/analyze", json=doc).status_code == 422


def test_contact_forces_of_wrong_length(client):
    doc = fig2_dexterous()
    doc["contact_forces"] = [1.0, 2.0]
    r = client.post("/v1/analyze", json=doc)
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "contact_forces"


@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_numbers_rejected(client, literal):
    body = '{"contacts": [{"model": "point_friction", "position": [0, 0, %s], "normal": [0, 0, 1], "mu": 0.5}]}' % literal
    r = client.post("/v1/analyze", content=body, headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"].startswith("contacts[0].position")


def test_malformed_json(client):
    r = client.post("/v1/analyze", content="{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422 and r.headers["content-type"] == "application/problem+json"


def test_body_over_limit_is_413(client):
    from graspforce.app.config import get_settings

    big = b'{"contacts": [' + b" " * (get_settings().max_body_bytes + 10) + b"]}"
    r = client.post("/v1/analyze", content=big, headers={"content-type": "application/json"})
    assert r.status_code == 413 and r.headers["content-type"] == "application/problem+json"


def test_raw_matrices_inconsistent(client):
    r = client.post("/v1/analyze", json={"matrices": {"W": [[1.0, 0.0]] * 6, "J": [[1.0]] * 3},
                                         "contacts": [{"model": "point_frictionless"}, {"model": "point_frictionless"}]})
    assert r.status_code == 422 and r.json()["errors"][0]["field"].startswith("matrices")
    r = client.post("/v1/analyze", json={"matrices": {"W": [[1.0, 0.0, 0.0]] * 6, "J": [[1.0]] * 3},
                                         "contacts": [{"model": "point_frictionless"}]})
    assert r.status_code == 422 and "sum to 1" in r.json()["detail"]


def test_unknown_route_and_method(client):
    assert client.get("/v1/nothing").status_code == 404
    r = client.get("/v1/optimize")
    assert r.status_code == 405 and r.headers["content-type"] == "application/problem+json"
