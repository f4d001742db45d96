"""The grasp routes answered straight from ASGI (app/direct.py) answer exactly as the FastAPI routes do."""

from __future__ import annotations

import asyncio
import json

import pytest
from fastapi.testclient import TestClient

import graspforce.app.direct as direct
from graspforce.app.config import Settings, settings_dependency
from graspforce.app.main import app, create_app
from graspforce.schemas.examples import PAPER_GRASPS
from tests.helpers import without_timings


@pytest.fixture(scope="module")
def routed():
    """The same application with the grasp routes left to FastAPI."""
    with TestClient(create_app(direct_routes=False), raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="module")
def fast():
    with TestClient(app, raise_server_exceptions=False) as c:
        yield c


@pytest.fixture
def direct_calls(monkeypatch):
    """Counts the requests the direct layer answers (and still answers them)."""
    calls = []
    real = direct.answer_body

    async def recording(operation, body, settings):
        calls.append(operation)
        return await real(operation, body, settings)

    monkeypatch.setattr(direct, "answer_body", recording)
    return calls


def _same(fast_response, routed_response, compare_timings=False):
    assert fast_response.status_code == routed_response.status_code
    assert fast_response.headers["content-type"] == routed_response.headers["content-type"]
    assert [name for name, _ in fast_response.headers.raw] == [name for name, _ in routed_response.headers.raw]
    assert int(fast_response.headers["content-length"]) == len(fast_response.content)
    a, b = fast_response.json(), routed_response.json()
    assert (a == b) if compare_timings else (without_timings(a) == without_timings(b))


@pytest.mark.parametrize("operation", ["analyze", "optimize", "quality"])
@pytest.mark.parametrize("name", sorted(PAPER_GRASPS))
def test_answers_are_the_routes_answers(fast, routed, direct_calls, operation, name):
    doc = PAPER_GRASPS[name]()
    response = fast.post(f"/v1/{operation}", json=doc)
    assert response.status_code == 200
    assert direct_calls == [operation]
    _same(response, routed.post(f"/v1/{operation}", json=doc))


def _bad_requests():
    fig2 = PAPER_GRASPS["fig2_dexterous"]
    zero_normal = fig2()
    zero_normal["contacts"][0]["normal"] = [0.0, 0.0, 0.0]
    unknown_finger = fig2()
    unknown_finger["contacts"][1]["finger"] = "sixth"
    wrong_type = fig2()
    wrong_type["contacts"][0]["mu"] = "high"
    extra = fig2()
    extra["surprise"] = 1
    analyze_only = fig2()
    analyze_only["contact_forces"] = [0.0] * 9
    return {
        "zero normal": (json.dumps(zero_normal), "application/json"),
        "unknown finger": (json.dumps(unknown_finger), "application/json"),
        "wrong type": (json.dumps(wrong_type), "application/json"),
        "unknown field": (json.dumps(extra), "application/json"),
        "field of another route": (json.dumps(analyze_only), "application/json"),
        "not JSON": ("{\"contacts\": [", "application/json"),
        "NaN": (json.dumps(fig2()).replace("0.5", "NaN", 1), "application/json"),
        "too deep": ("[" * 5000 + "]" * 5000, "application/json"),
        "empty body": ("", "application/json"),
        "text body": (json.dumps(fig2()), "text/plain"),
        "no content type": (json.dumps(fig2()), ""),
    }


@pytest.mark.parametrize("case", sorted(_bad_requests()))
def test_errors_are_the_routes_problems(fast, routed, case):
    body, content_type = _bad_requests()[case]
    headers = {"content-type": content_type} if content_type else {}
    response = fast.post("/v1/optimize", content=body.encode(), headers=headers)
    assert 400 <= response.status_code < 500
    assert response.headers["content-type"] == "application/problem+json"
    _same(response, routed.post("/v1/optimize", content=body.encode(), headers=headers), compare_timings=True)


def test_other_methods_and_paths_pass_through(fast, routed, direct_calls):
    for method, path in (("GET", "/v1/optimize"), ("PUT", "/v1/analyze"), ("POST", "/v1/optimize/"),
                         ("GET", "/healthz"), ("POST", "/v1/batch/optimize")):
        response = fast.request(method, path, json={"items": []}, follow_redirects=False)
        expected = routed.request(method, path, json={"items": []}, follow_redirects=False)
        assert response.status_code == expected.status_code
        assert response.content == expected.content
    assert direct_calls == []


def test_oversized_bodies_are_still_413(fast):
    limit = Settings().max_body_bytes
    response = fast.post("/v1/optimize", content=b" " * (limit + 1), headers={"content-type": "application/json"})
    assert response.status_code == 413


def test_settings_overrides_are_honoured(fast, direct_calls):
    """Tests (and embedders) override the settings dependency: the direct layer reads the same override."""
    doc = PAPER_GRASPS["fig2_dexterous"]()
    app.dependency_overrides[settings_dependency] = lambda: Settings(max_contacts=2)
    try:
        response = fast.post("/v1/optimize", json=doc)
    finally:
        app.dependency_overrides.pop(settings_dependency)
    assert direct_calls == ["optimize"]
    assert response.status_code == 422
    assert response.json()["errors"][0]["field"] == "contacts"


def test_unexpected_errors_are_500_problems(fast, monkeypatch):
    async def broken(operation, body, settings):
        raise RuntimeError("a bug")

    monkeypatch.setattr(direct, "answer_body", broken)
    response = fast.post("/v1/optimize", json=PAPER_GRASPS["fig2_dexterous"]())
    assert response.status_code == 500
    assert response.headers["content-type"] == "application/problem+json"
    assert response.json()["detail"] == "internal error"


def _asgi_post(application, chunks: list[bytes], root_path: str = "") -> tuple[int, bytes]:
    """POST /v1/optimize straight through ASGI, the body in ``chunks`` (more_body on all but the last); with a
    ``root_path`` the path carries it, as uvicorn --root-path sends it."""
    messages = [{"type": "http.request", "body": c, "more_body": i < len(chunks) - 1} for i, c in enumerate(chunks)]
    sent = []

    async def receive():
        return messages.pop(0) if messages else {"type": "http.disconnect"}

    async def send(message):
        sent.append(message)

    scope = {"type": "http", "asgi": {"version": "3.0"}, "http_version": "1.1", "method": "POST", "scheme": "http",
             "path": root_path + "/v1/optimize", "raw_path": (root_path + "/v1/optimize").encode(), "query_string": b"",
             "root_path": root_path,
             "headers": [(b"content-type", b"application/json")], "client": ("127.0.0.1", 1),
             "server": ("127.0.0.1", 80), "state": {}}
    asyncio.run(application(scope, receive, send))
    return sent[0]["status"], b"".join(m.get("body", b"") for m in sent[1:])


def test_a_body_sent_in_chunks_is_read_whole(direct_calls):
    body = json.dumps(PAPER_GRASPS["fig2_dexterous"]()).encode()
    status, content = _asgi_post(app, [body[:100], body[100:1000], b"", body[1000:]])
    assert status == 200 and direct_calls == ["optimize"]
    assert json.loads(content)["status"] == "optimal"


def test_workers_keep_their_startup_objects_out_of_the_collector():
    import gc

    from graspforce.app.collector import GC_YOUNG_THRESHOLD

    with TestClient(app):
        assert gc.get_threshold()[0] == GC_YOUNG_THRESHOLD
        assert gc.get_freeze_count() > 10_000  # numpy, scipy, pydantic, FastAPI and the service itself


def test_routes_under_a_root_path_are_answered_directly(direct_calls):
    """Behind a proxy prefix (uvicorn --root-path /graspforce) the paths carry it; the router strips it, so do we."""
    body = json.dumps(PAPER_GRASPS["fig2_dexterous"]()).encode()
    status, content = _asgi_post(app, [body], root_path="/graspforce")
    assert status == 200 and direct_calls == ["optimize"]
    assert json.loads(content)["status"] == "optimal"
