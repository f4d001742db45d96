"""Small requests are answered on the event loop, the rest in the thread pool: same answers either way."""

from __future__ import annotations

import json

import pytest

import graspforce.app.dispatch as dispatch
from graspforce.app.config import Settings, get_settings, settings_dependency
from graspforce.app.main import app
from graspforce.app.services import inline_work, parse_request
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from tests.helpers import without_timings


@pytest.fixture
def pool_calls(monkeypatch):
    """Records each hand-off to the thread pool (and still makes it)."""
    calls = []
    real = dispatch.run_in_threadpool

    async def recording(fn, *args):
        calls.append(fn.__name__)
        return await real(fn, *args)

    monkeypatch.setattr(dispatch, "run_in_threadpool", recording)
    return calls


def test_small_grasps_stay_on_the_loop_and_large_ones_go_to_the_pool(client, pool_calls):
    assert client.post("/v1/optimize", json=PAPER_GRASPS["fig2_dexterous"]()).status_code == 200
    assert client.post("/v1/analyze", json=PAPER_GRASPS["fig3_intermediate"]()).status_code == 200
    assert pool_calls == []
    large = fingertip_grasp(20)  # n x m = 60 x 60 > inline_max_work
    assert inline_work(parse_request("optimize", json.dumps(large))) > get_settings().inline_max_work
    assert client.post("/v1/optimize", json=large).status_code == 200
    assert client.post("/v1/quality", json=PAPER_GRASPS["fig2_dexterous"]()).status_code == 200
    assert pool_calls == ["answer_request", "answer_request"]


def test_model_hands_always_go_to_the_pool():
    body = '{"hand": {"urdf": "<robot name=\\"x\\"/>"}, "contacts": [{"model": "point_friction", "mu": 0.5, ' \
           '"position": [0, 0, 0], "normal": [0, 0, 1], "link": "tip"}]}'
    assert inline_work(parse_request("optimize", body)) == float("inf")


@pytest.mark.parametrize("operation", ["analyze", "optimize"])
@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_inline_and_pool_answers_are_the_same(client, operation, name):
    doc = PAPER_GRASPS[name]()
    inline = client.post(f"/v1/{operation}", json=doc)
    app.dependency_overrides[settings_dependency] = lambda: Settings(inline_max_work=0, inline_max_body_bytes=0)
    try:
        pooled = client.post(f"/v1/{operation}", json=doc)
    finally:
        app.dependency_overrides.pop(settings_dependency)
    assert inline.status_code == pooled.status_code == 200
    assert without_timings(inline.json()) == without_timings(pooled.json())


def test_inline_errors_are_the_same_problems(client):
    doc = PAPER_GRASPS["fig2_dexterous"]()
    doc["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    inline = client.post("/v1/optimize", json=doc)
    app.dependency_overrides[settings_dependency] = lambda: Settings(inline_max_work=0, inline_max_body_bytes=0)
    try:
        pooled = client.post("/v1/optimize", json=doc)
    finally:
        app.dependency_overrides.pop(settings_dependency)
    assert inline.status_code == pooled.status_code == 422
    assert inline.json() == pooled.json()
    assert inline.json()["errors"][0]["field"] == "contacts[0].normal"
