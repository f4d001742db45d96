"""schemas.request_reader against the request models: whatever the reader accepts, the request model accepts too, and
the service reads the same values from both (the grasp spec, the options, include_bases, the wrench, contact_forces,
the sizes it checks against its limits). What the reader does not accept goes to the request model, so every error
is the request model's own; the reader only has to be right about what it accepts.

The bodies: the examples and dataset-like grasps of every contact model (which the reader must accept, or batches
gain nothing), the error catalogue, and thousands of mutated requests (edge numbers and tokens, wrong types, names
with control characters, unknown, missing and repeated keys).
"""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from pydantic import ValidationError

from graspforce.app.services import bases_wanted, inline_work, requested_joints
from graspforce.schemas.examples import PAPER_GRASPS, REQUEST_EXAMPLES, fingertip_grasp
from graspforce.schemas.request_reader import read_request
from graspforce.schemas.requests import REQUEST_MODELS
from graspforce.schemas.to_solver import grasp_spec, to_options, to_quality_options
from tests.api.test_errors import CATALOGUE
from tests.helpers import random_rotation, transform_document

OPERATIONS = ("analyze", "optimize", "quality")


def _by_model(operation: str, body: bytes | str | dict):
    model = REQUEST_MODELS[operation]
    try:
        return model.model_validate_json(body) if isinstance(body, (bytes, str)) else model.model_validate(body)
    except ValidationError as exc:
        return exc


def _readings(operation: str, request) -> str:
    """Everything the service reads from a request, as text: repr keeps every bit of a float and the sign of zero."""
    return repr((
        grasp_spec(request), to_options(request, 1.0),
        to_quality_options(request, 1.0) if operation == "quality" else None,
        [bases_wanted(request, default) for default in (None, True, False)],
        list(request.wrench), "wrench" in request.model_fields_set, getattr(request, "contact_forces", None),
        request.options.rank_tolerance, len(request.contacts), requested_joints(request), inline_work(request),
    ))


def _check(operation: str, body: bytes | str) -> bool:
    """The reader's answer on ``body`` is the request model's, on the JSON text and on the batch item it parses to
    (json.loads: NaN and infinities included); True when the reader accepted the text."""
    try:
        item = json.loads(body)
    except ValueError:
        item = None
    if item is not None:
        read = read_request(operation, item)
        if read is not None:
            model = _by_model(operation, item)
            assert not isinstance(model, ValidationError), (item, model)
            assert _readings(operation, read) == _readings(operation, model), item
    read = read_request(operation, body)
    if read is None:
        return False
    model = _by_model(operation, body)
    assert not isinstance(model, ValidationError), (body, model)
    assert _readings(operation, read) == _readings(operation, model), body
    return True


def _dataset_documents() -> list[dict]:
    rng = np.random.default_rng(7)
    docs = [make() for make in REQUEST_EXAMPLES.values()]
    docs += [fingertip_grasp(k, models=None if model is None else [model] * k) for k in (2, 5, 20)
             for model in (None, "soft_finger", "line", "plane", "soft_rolling", "point_frictionless")]
    for make in list(PAPER_GRASPS.values()) + [lambda: fingertip_grasp(4)]:
        for _ in range(5):
            doc = transform_document(make(), random_rotation(rng), rng.normal(0, 0.1, 3))
            doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.01, 3))))
            doc["options"] = {"objective": str(rng.choice(["min_torque", "min_force", "max_margin"])),
                              "max_normal_force": 50.0, "include_bases": bool(rng.random() < 0.5)}
            docs.append(doc)
    return docs


@pytest.mark.parametrize("operation", OPERATIONS)
def test_the_reader_accepts_dataset_requests_with_the_request_models_values(operation):
    for doc in _dataset_documents():
        if operation == "analyze":
            n = sum({"point_frictionless": 1, "point_friction": 3, "soft_finger": 4, "line": 5, "plane": 6,
                     "soft_rolling": 6}[c["model"]] for c in doc["contacts"])
            doc = {**doc, "contact_forces": [float(i) - 0.5 for i in range(n)]}
        body = json.dumps(doc)
        assert _check(operation, body), body[:300]
        assert read_request(operation, json.loads(body)) is not None  # a batch item
        assert _check(operation, body.encode())


@pytest.mark.parametrize("operation", OPERATIONS)
@pytest.mark.parametrize("label,mutate,field", CATALOGUE, ids=[c[0] for c in CATALOGUE])
def test_the_error_catalogue(operation, label, mutate, field):
    """Where the request model refuses a request the reader refuses it too (and where the refusal is the solver's,
    both read the same values)."""
    _check(operation, json.dumps(mutate(copy.deepcopy(PAPER_GRASPS["fig2_dexterous"]()))))


#: Values a mutation puts in place of any value of a request: edge numbers of every bound, integers for floats and
#: floats for integers, booleans, strings with control characters and at the length limits, empty and wrong-length
#: lists, objects.
EDGE_VALUES = [
    0, 0.0, -0.0, 1, -1, 1.0, 2, 3, 8, 64, 65, 0.5, 1e-6, 9.99e-7, 1e-9, 1e3, 1000.0000000000001, 1e6, 1000000.0000000001,
    1e7, 10000000.000000002, -1e7, 1e10, 10000000000.000002, 1e12, 1e300, -1e300, 10**30, 2**63, True, False, None, "",
    "a", "a\n", "\n", "x\x00y", "\x1f", "\x7f", "é" * 64, "é" * 65, "index", "thumb", "c0", "model", "none", "exact",
    "pyramid", "max_margin", "line", "prismatic", "auto", "clarabel", "a b", [], [0, 0, 0], [0.0, -0.0, 0.0],
    [0, 0, 1], [1, 2], [1, 2, 3, 4], [1e-6, 1e-6], [1e3, 1e3], [1, 1, 1, 1, 1, 1, 1], ["a"], {}, {"a": 1},
]
#: Raw JSON tokens that json.dumps cannot write: spliced into the text for a placeholder string.
RAW_TOKENS = ["-0", "1e999", "-1e999", "1E2", "1.0e+2", "2e-400", "1e-7", "0.10000000000000000555", "1" * 40,
              "NaN", "Infinity", "\"\\ud800\"", "\"a\\u0000\"", "\"\\u00e9\"", "01", "1.", ".5", "+1"]
PLACEHOLDER = "@@raw@@"


def _paths(value, path=()):
    yield path
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, path + (key,))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from _paths(item, path + (index,))


def _mutated(doc: dict, rng: np.random.Generator) -> str:
    """One to three random mutations of doc, as JSON text."""
    doc = copy.deepcopy(doc)
    raw = None
    for _ in range(int(rng.integers(1, 4))):
        paths = [p for p in _paths(doc) if p]
        path = paths[int(rng.integers(len(paths)))]
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        kind = rng.random()
        if kind < 0.55:
            parent[path[-1]] = copy.deepcopy(EDGE_VALUES[int(rng.integers(len(EDGE_VALUES)))])
        elif kind < 0.75:
            raw = RAW_TOKENS[int(rng.integers(len(RAW_TOKENS)))]
            parent[path[-1]] = PLACEHOLDER
        elif kind < 0.85:
            del parent[path[-1]]
        elif isinstance(parent, dict):  # an unknown key, or one of another endpoint or form
            parent[str(rng.choice(["frobnicate", "scene", "matrices", "quality", "couplings", "urdf", "contact_forces",
                                   "joint_stiffness", "stiffness", "include_bases", "object", "wrench"]))] = \
                copy.deepcopy(EDGE_VALUES[int(rng.integers(len(EDGE_VALUES)))])
    if rng.random() < 0.15:  # a name repeated, among contacts, fingers or all the joints (the request models refuse)
        def members(value, key):
            found = value.get(key, []) if isinstance(value, dict) else []
            return [item for item in found if isinstance(item, dict)] if isinstance(found, list) else []

        fingers = members(doc.get("hand"), "fingers")
        groups = [members(doc, "contacts"), fingers, [j for f in fingers for j in members(f, "joints")]]
        group = groups[int(rng.integers(3))]
        if len(group) > 1:
            first, second = rng.choice(len(group), 2, replace=False)
            group[first]["name"] = group[second].get("name", "c0")
            group[second]["name"] = group[first]["name"]
    if rng.random() < 0.1 and isinstance(doc.get("options"), dict):  # normal-force bounds, in either order
        low, high = rng.choice([0, 0.0, 1, 5.0, 50.0, 1e7], 2)
        doc["options"].update(min_normal_force=low.item(), max_normal_force=high.item())
    text = json.dumps(doc)
    if raw is not None:
        text = text.replace(json.dumps(PLACEHOLDER), raw)
    if rng.random() < 0.1:  # a repeated key: the last one counts, for both
        text = text.replace('"mu": ', '"mu": 0.25, "mu": ', 1)
    return text


@pytest.mark.parametrize("operation", OPERATIONS)
def test_mutated_requests(operation):
    rng = np.random.default_rng({"analyze": 1, "optimize": 2, "quality": 3}[operation])
    docs = _dataset_documents()
    accepted = 0
    for trial in range(1500):
        accepted += _check(operation, _mutated(docs[trial % len(docs)], rng))
    assert 100 < accepted < 1400  # both sides of the line are exercised


def test_fields_set_as_the_request_model_sets_them():
    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc.pop("object", None)
    doc["options"] = {"objective": "min_force"}
    read = read_request("optimize", json.dumps(doc))
    assert read.model_fields_set == {"wrench"} and read.options.model_fields_set == frozenset()
    assert read.object.origin == [0.0, 0.0, 0.0] and grasp_spec(read).origin is None
    doc["object"] = {"origin": [0.0, 0.0, 0.0]}
    doc["options"]["include_bases"] = True
    read = read_request("optimize", json.dumps(doc))
    assert "object" in read.model_fields_set and read.options.model_fields_set == {"include_bases"}
    assert grasp_spec(read).origin == [0.0, 0.0, 0.0] and bases_wanted(read, False) is True


def test_what_the_reader_leaves_to_the_request_model():
    """Model hands, scenes, raw matrices, couplings and the quality options are the request model's to read."""
    from graspforce.schemas.examples import MODEL_HAND_EXAMPLES

    for make in MODEL_HAND_EXAMPLES.values():
        assert read_request("optimize", json.dumps(make())) is None
    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc["options"]["quality"] = {"cone_edges": 8}
    assert read_request("quality", json.dumps(doc)) is None
    assert read_request("optimize", b"{not json") is None
    assert read_request("optimize", b"[]") is None


def _name_positions(doc: dict):
    """Setters of every name the request models pattern-check, in a Fig. 2-like document with joint stiffness."""
    def setter(target, key):
        def put(value):
            target[key] = value
        return put

    yield setter(doc["hand"]["fingers"][0], "name")
    yield setter(doc["hand"]["fingers"][1]["joints"][2], "name")
    yield setter(doc["contacts"][0], "name")
    yield setter(doc["contacts"][1], "finger")
    yield setter(doc["contacts"][2], "link")

    def stiffness_key(value):
        doc["joint_stiffness"] = {value: 5.0}
    yield stiffness_key


@pytest.mark.parametrize("name", ["a\n", "\n", "x\x00y", "\x1f", "tab\there", "\x7f", "é", "a b", "\u2028", "\ud800"])
def test_names_with_control_characters(name):
    for position in range(6):
        doc = PAPER_GRASPS["fig2_dexterous"]()
        doc["contacts"][0]["name"] = "c0"
        doc["contacts"][1]["stiffness"] = doc["contacts"][0]["stiffness"] = None
        setters = list(_name_positions(doc))
        setters[position](name)
        _check("optimize", json.dumps(doc))
        _check("optimize", json.dumps(doc, ensure_ascii=False).encode("utf-8", "surrogatepass"))


def test_pydantic_loads_only_for_a_request_the_reader_leaves():
    """A worker whose every line the reader takes never imports pydantic or builds the request models (0.1-0.2 s of
    every run's start); the first request it leaves loads them, and its error is the request model's."""
    import subprocess
    import sys

    code = (
        "import json, sys\n"
        "from graspforce.app.limits import RequestLimits\n"
        "from graspforce.app.services import run_items\n"
        "from graspforce.schemas.examples import fig2_dexterous\n"
        "good = run_items('optimize', [json.dumps(fig2_dexterous())], RequestLimits())\n"
        "print(good[0]['ok'], 'pydantic' in sys.modules)\n"
        "bad = run_items('optimize', [b'{\"frobnicate\": 1}'], RequestLimits())\n"
        "print(bad[0]['error']['errors'][0]['field'], 'pydantic' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                          env={"OPENBLAS_NUM_THREADS": "1", "PATH": ""})
    assert done.stdout.split() == ["True", "False", "frobnicate", "True"], done.stderr[-2000:]
