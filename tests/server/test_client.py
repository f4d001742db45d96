"""graspforce.Client against a served instance: single calls, batches split to the server's size, errors as data."""

from __future__ import annotations

import copy
import random

import pytest

import graspforce
from graspforce.schemas.examples import fig2_dexterous, fig3_intermediate
from tests.helpers import without_timings
from tests.server.conftest import start_server


@pytest.fixture(scope="module")
def small_batches():
    """A server whose batches hold 64 requests and whose bodies are small, so 200 requests take several calls."""
    process, port = start_server(env={"GRASPFORCE_MAX_BATCH": "64"})
    yield port
    process.terminate()
    process.wait(timeout=30)


def requests_200() -> list[dict]:
    rng = random.Random(7)
    out = []
    for i in range(200):
        doc = fig2_dexterous() if i % 3 else fig3_intermediate()
        doc["wrench"] = [rng.uniform(-1, 1), rng.uniform(-1, 1), -rng.uniform(0.5, 3), 0.0, 0.0, 0.0]
        out.append(doc)
    return out


def test_client_single_calls_are_the_library_answers(small_batches):
    with graspforce.Client(f"http://127.0.0.1:{small_batches}", timeout=30) as client:
        assert client.health()["limits"]["max_batch"] == 64
        for operation in ("analyze", "optimize"):
            body = fig2_dexterous()
            got = getattr(client, operation)(body)
            assert without_timings(got) == without_timings(getattr(graspforce, operation)(body))


def test_batch_of_200_keeps_order_and_equals_single_answers(small_batches):
    requests = requests_200()
    bad = copy.deepcopy(requests[77])
    bad["contacts"][0]["mu"] = -1.0
    requests[77] = bad
    with graspforce.Client(f"http://127.0.0.1:{small_batches}", timeout=60) as client:
        items = client.batch("optimize", requests)
        assert [item["index"] for item in items] == list(range(200))
        for i, item in enumerate(items):
            if i == 77:
                assert not item["ok"] and item["result"] is None
                assert isinstance(item["error"], graspforce.RequestError)
                assert item["error"].status == 422
                assert item["error"].errors[0]["field"] == "contacts[0].mu"
                with pytest.raises(graspforce.RequestError) as single:
                    client.optimize(requests[i])
                assert single.value.errors == item["error"].errors
                continue
            assert item["ok"] and item["error"] is None
            if i % 20 == 0:  # the single-request path, item by item
                assert without_timings(item["result"]) == without_timings(client.optimize(requests[i]))
            assert item["result"]["status"] == "optimal"
        # the answers are the service's: the same grasp through the library gives the same numbers
        assert without_timings(items[5]["result"]) == without_timings(graspforce.optimize(requests[5]))


def test_a_refused_single_request_is_a_request_error(small_batches):
    body = fig2_dexterous()
    body["wrench"] = [0, 0, -1]
    with graspforce.Client(f"http://127.0.0.1:{small_batches}") as client:
        with pytest.raises(graspforce.RequestError) as caught:
            client.optimize(body)
    assert caught.value.status == 422 and caught.value.errors[0]["field"] == "wrench"


def test_a_request_larger_than_the_body_limit_fails_alone():
    process, port = start_server(env={"GRASPFORCE_MAX_BODY_BYTES": "20000"})
    try:
        big = fig2_dexterous()
        big["contacts"][0]["name"] = "x" * 30000
        requests = [fig2_dexterous(), big, fig2_dexterous()]
        with graspforce.Client(f"http://127.0.0.1:{port}") as client:
            items = client.batch("analyze", requests)
        assert [item["ok"] for item in items] == [True, False, True]
        assert items[1]["error"].status == 413
    finally:
        process.terminate()
        process.wait(timeout=30)


def test_batch_rejects_an_unknown_kind():
    with pytest.raises(ValueError, match="analyze, optimize, quality"):
        graspforce.Client().batch("solve", [])
