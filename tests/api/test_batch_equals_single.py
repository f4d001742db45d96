"""A batch answer is the single-request answer, byte for byte, whatever the chunk it travels in.

The batch paths (the /v1/batch endpoints and `graspforce run`'s chunks) must give each item exactly what the single
request gives (graspforce.analyze/optimize/quality, the HTTP routes' code path): identical requests give identical
answers in any order, position and chunk. The items mix every contact model, couplings, stiffness, model hands, a
MuJoCo scene, option variants and refused requests in the middle; chunks of 1, 7 and 256 lines (the command line)
and of 1, 7 and 64 items (the HTTP batch's limit) are compared with the single answers. Wall-clock fields and a
refusal's ``instance`` (the item's place) are the only fields left out.
"""

from __future__ import annotations

import copy

import orjson
import pytest

import graspforce
from graspforce.app.datasets import run_chunk, strip_timings
from graspforce.schemas.examples import (MODEL_HAND_EXAMPLES, fig2_compliant, fig2_dexterous, fig3_intermediate,
                                         fig4_power, fingertip_grasp)
from graspforce.schemas.scene_examples import jaw_box

OPERATIONS = {"analyze": graspforce.analyze, "optimize": graspforce.optimize, "quality": graspforce.quality}
ALL_MODELS = ["point_frictionless", "point_friction", "soft_finger", "soft_rolling", "line", "plane"]


def _coupled() -> dict:
    doc = fig2_dexterous()
    # the index finger's two flexion joints driven together, every other joint on its own
    names = [j["name"] for f in doc["hand"]["fingers"] for j in f["joints"]]
    actuators = ["index_abd", "index_flex"] + [n for n in names if not n.startswith("index")]
    S = []
    for name in names:
        row = [0.0] * len(actuators)
        row[actuators.index("index_flex" if name in ("index_mcp", "index_pip") else name)] = 1.0
        S.append(row)
    doc["hand"]["couplings"] = {"actuators": actuators, "S": S}
    return doc


def _with_options(make, **options) -> dict:
    doc = make()
    doc["options"] = {**doc.get("options", {}), **options}
    return doc


def _refused_mu() -> dict:
    doc = fig2_dexterous()
    doc["contacts"][0]["mu"] = -1.0
    return doc


def _refused_finger() -> dict:
    doc = fig2_dexterous()
    doc["contacts"][1]["finger"] = "no_such_finger"
    return doc


def _items(operation: str) -> list[bytes]:
    """One line per request: answered ones, and refused ones among them (as JSON text, as a dataset holds them)."""
    docs = [fig2_dexterous(), fig3_intermediate(), fig4_power(), fig2_compliant(), _coupled(),
            fingertip_grasp(6, models=ALL_MODELS), fingertip_grasp(6, models=ALL_MODELS[::-1]),
            *(make() for make in MODEL_HAND_EXAMPLES.values()), jaw_box(), _refused_mu(), _refused_finger()]
    if operation == "optimize":
        docs += [_with_options(fig2_dexterous, objective="max_margin", max_normal_force=20.0),
                 _with_options(fig3_intermediate, friction_cone="pyramid"),
                 _with_options(fig2_dexterous, min_normal_force=0.5, objective="min_force"),
                 _with_options(fig4_power, objective="max_margin", max_normal_force=50.0, friction_cone="pyramid")]
    lines = []
    for doc in docs:
        doc = copy.deepcopy(doc)
        if operation != "optimize":
            doc.pop("options", None)
        if operation == "quality":
            doc["options"] = {"quality": {"task_wrenches": [[0, 0, -1, 0, 0, 0]]}}
        lines.append(orjson.dumps(doc))
    return lines + [b'{"contacts": [', b"[1, 2, 3]"]  # a line that is no JSON, one that is no object


def _single(operation: str, line: bytes) -> bytes:
    try:
        answer = {"ok": True, "result": strip_timings(OPERATIONS[operation](line)), "error": None}
    except graspforce.RequestError as exc:
        answer = {"ok": False, "result": None, "error": exc.problem}
    return _comparable(answer)


def _comparable(item: dict) -> bytes:
    """The item without its place: index and a refusal's instance."""
    item = {key: value for key, value in item.items() if key != "index"}
    if item["error"] is not None:
        item["error"] = {key: value for key, value in item["error"].items() if key != "instance"}
    return orjson.dumps(item, option=orjson.OPT_SERIALIZE_NUMPY)


@pytest.fixture(scope="module", params=sorted(OPERATIONS))
def case(request):
    operation = request.param
    items = _items(operation)
    # enough lines for chunks of 256 to hold several kinds, the items repeated in another order each round
    lines = [items[(i * 5 + r) % len(items)] for r in range(3) for i in range(len(items))]
    lines = (lines * (1 + 300 // len(lines)))[:300] if operation == "optimize" else lines
    singles = {line: _single(operation, line) for line in set(lines)}
    assert sum(s.startswith(b'{"ok":false') for s in singles.values()) == 4, "the refusals are in the mix"
    return operation, lines, singles


@pytest.mark.parametrize("chunk", [1, 7, 256])
def test_run_chunks_give_the_single_answers(case, chunk):
    operation, lines, singles = case
    out = []
    for start in range(0, len(lines), chunk):
        out += run_chunk(operation, start, lines[start:start + chunk])
    assert len(out) == len(lines)
    for index, (line, encoded) in enumerate(zip(lines, out)):
        item = orjson.loads(encoded)
        assert item["index"] == index
        assert _comparable(item) == singles[line], f"line {index + 1}"


@pytest.mark.parametrize("chunk", [1, 7, 64])
def test_http_batches_give_the_single_answers(client, case, chunk):
    operation, lines, singles = case
    objects = [line for line in lines[:150] if line.startswith(b"{") and line.endswith(b"}")]  # a batch holds objects
    for start in range(0, len(objects), chunk):
        part = objects[start:start + chunk]
        body = b'{"requests": [' + b",".join(part) + b"]}"
        response = client.post(f"/v1/batch/{operation}", content=body, headers={"content-type": "application/json"})
        assert response.status_code == 200, response.text
        results = response.json()["results"]
        assert [item["index"] for item in results] == list(range(len(part)))
        for offset, (line, item) in enumerate(zip(part, results)):
            if item["result"] is not None:
                strip_timings(item["result"])
            assert _comparable(item) == singles[line], f"item {start + offset}"
