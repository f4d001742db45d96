"""Untrusted models compile under bounds: replicate bombs are refused by count before anything compiles, and while
they and a large model are sent, /healthz and an ordinary request are answered (one worker)."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request

import pytest

from graspforce.schemas.examples import fig2_dexterous
from tests.server.conftest import start_server

BOMBS = {
    "one replicate of 200000": "<mujoco><worldbody><replicate count='200000' offset='0.01 0 0'><body><joint/>"
                               "<geom size='0.01'/></body></replicate></worldbody></mujoco>",
    "three nested replicates of 100": "<mujoco><worldbody><replicate count='100'><replicate count='100'>"
                                      "<replicate count='100'><body><joint/></body></replicate></replicate>"
                                      "</replicate></worldbody></mujoco>",
}


@pytest.fixture(scope="module")
def one_worker():
    process, port = start_server(workers=1)
    yield port
    process.terminate()
    process.wait(timeout=30)


def post(port: int, path: str, body: dict, timeout: float = 30.0) -> tuple[int, dict]:
    request = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=json.dumps(body).encode(),
                                     headers={"content-type": "application/json"})
    try:
        with urllib.request.urlopen(request, timeout=timeout) as response:
            return response.status, json.loads(response.read())
    except urllib.error.HTTPError as error:
        return error.code, json.loads(error.read())


def model_request(mjcf: str) -> dict:
    return {"hand": {"mjcf": mjcf}, "contacts": [{"model": "point_friction", "mu": 0.5, "link": "world",
                                                  "position": [0, 0, 0], "normal": [0, 0, 1]}]}


@pytest.mark.parametrize("name", sorted(BOMBS))
def test_a_replicate_bomb_is_refused_naming_the_element(one_worker, name):
    status, body = post(one_worker, "/v1/analyze", model_request(BOMBS[name]))
    assert status == 422
    assert body["errors"][0]["field"] == "hand.mjcf" and "<replicate count=" in body["errors"][0]["message"]


def test_the_service_answers_while_models_are_sent(one_worker):
    # a model the counts allow but that takes MuJoCo a while to compile (1900 bodies with joints), and the bombs
    large = ("<mujoco><worldbody><replicate count='1900' offset='0.01 0 0'><body><joint/><geom size='0.01'/>"
             "</body></replicate></worldbody></mujoco>")
    results = []
    senders = [threading.Thread(target=lambda m=m: results.append(post(one_worker, "/v1/analyze", model_request(m))))
               for m in [large, *BOMBS.values(), *BOMBS.values()]]
    for sender in senders:
        sender.start()
    # meanwhile: the health check and an ordinary grasp, each within a few seconds
    with urllib.request.urlopen(f"http://127.0.0.1:{one_worker}/healthz", timeout=5) as response:
        assert response.status == 200
    status, answer = post(one_worker, "/v1/optimize", fig2_dexterous(), timeout=10)
    assert status == 200 and answer["status"] == "optimal"
    for sender in senders:
        sender.join(timeout=60)
    assert len(results) == 5 and all(status in (200, 422) for status, _ in results)
