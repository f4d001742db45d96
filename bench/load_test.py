"""Bounded load test on loopback: mixed valid and invalid requests, 16 concurrent clients, every answer checked.

Starts the service with 2 workers, replays a mix of requests whose correct answers were computed in-process
(paper grasps, random fingertip grasps, infeasible and unbalanceable grasps, malformed bodies), counts wrong
answers and 5xx, and reports the workers' RSS at the start and the end. Stops by itself.

Run: python -m bench.load_test [--seconds 120] [--clients 16]
"""

from __future__ import annotations

import argparse
import copy
import http.client
import json
import threading
import time

import numpy as np

from bench.bench_http import start_server, stop_server
from graspforce.schemas.to_solver import to_grasp, to_options
from graspforce.schemas.examples import PAPER_GRASPS, fingertip_grasp
from graspforce.schemas.requests import GraspRequest
from graspforce.solver import analyze
from graspforce.solver.optimize import optimize


def workload() -> list[tuple[str, bytes, dict]]:
    """(path, body, expectation) triples; expectation: {'code': int, 'status'?: str, 'objective'?: float}."""
    items = []
    docs = [make() for make in PAPER_GRASPS.values()]
    rng = np.random.default_rng(7)
    for k in (3, 4, 5, 6, 8):
        docs.append(fingertip_grasp(k, mu=float(rng.uniform(0.3, 1.0)), wrench=list(rng.normal(0, 2, 6) * [1, 1, 1, 0.01, 0.01, 0.01])))
    tight = PAPER_GRASPS["fig2_dexterous"]()
    tight["options"] = {"torque_limits": [1e-5] * 9}
    docs.append(tight)
    docs.append({"contacts": [{"model": "point_frictionless", "position": [0.03, 0, 0], "normal": [-1, 0, 0]},
                              {"model": "point_frictionless", "position": [-0.03, 0, 0], "normal": [1, 0, 0]}],
                 "wrench": [0, 1, 0, 0, 0, 0]})
    for doc in docs:
        request = GraspRequest.model_validate(doc)
        solution = optimize(analyze(to_grasp(request)), np.array(request.wrench), to_options(request, 1.0))
        items.append(("/v1/optimize", json.dumps(doc).encode(),
                      {"code": 200, "status": solution.status.value, "objective": solution.objective_value}))
        items.append(("/v1/analyze", json.dumps(doc).encode(), {"code": 200}))
    bad = copy.deepcopy(PAPER_GRASPS["fig2_dexterous"]())
    bad["contacts"][0]["normal"] = [0, 0, 0]
    items.append(("/v1/optimize", json.dumps(bad).encode(), {"code": 422}))
    items.append(("/v1/optimize", b'{"contacts": [{"model": "point_friction", "position": [0, 0, NaN]}]}', {"code": 422}))
    items.append(("/v1/optimize", b"{not json", {"code": 422}))
    items.append(("/v1/analyze", b'{"contacts": ' + b"[" * 5000 + b"]" * 5000 + b"}", {"code": 422}))
    items.append(("/v1/batch/optimize", json.dumps({"requests": [docs[0], {"contacts": []}, docs[1]]}).encode(), {"code": 200}))
    return items


def check(expect: dict, code: int, body: bytes) -> bool:
    if code != expect["code"]:
        return False
    if code != 200:
        return json.loads(body).get("status") == code
    data = json.loads(body)
    if "status" in expect:
        if data["status"] != expect["status"]:
            return False
        if expect["objective"] is not None:
            return abs(data["objective_value"] - expect["objective"]) <= 1e-6 * abs(expect["objective"]) + 1e-9
    return True


def rss_kb(master_pid: int) -> int:
    """Total RSS [kB] of the server's worker processes (children of the uvicorn master)."""
    total = 0
    try:
        with open(f"/proc/{master_pid}/task/{master_pid}/children") as f:
            children = [int(p) for p in f.read().split()]
    except OSError:
        children = []
    for pid in children or [master_pid]:
        try:
            with open(f"/proc/{pid}/status") as f:
                for line in f:
                    if line.startswith("VmRSS:"):
                        total += int(line.split()[1])
        except OSError:
            pass
    return total


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=120.0)
    parser.add_argument("--clients", type=int, default=16)
    args = parser.parse_args()
    items = workload()
    proc, port = start_server(2)
    counters = {"requests": 0, "wrong": 0, "5xx": 0, "errors": 0}
    lock = threading.Lock()
    deadline = time.monotonic() + args.seconds
    wrong_examples: list[str] = []

    def client(seed: int) -> None:
        rng = np.random.default_rng(seed)
        conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        while time.monotonic() < deadline:
            path, body, expect = items[int(rng.integers(len(items)))]
            try:
                conn.request("POST", path, body, {"content-type": "application/json"})
                response = conn.getresponse()
                data = response.read()
                ok = check(expect, response.status, data)
                with lock:
                    counters["requests"] += 1
                    counters["5xx"] += response.status >= 500
                    if not ok:
                        counters["wrong"] += 1
                        if len(wrong_examples) < 3:
                            wrong_examples.append(f"{path} -> {response.status} {data[:160]!r}")
                if response.getheader("connection", "").lower() == "close":
                    conn.close()
                    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            except (OSError, http.client.HTTPException) as exc:
                with lock:
                    counters["errors"] += 1
                    if len(wrong_examples) < 3:
                        wrong_examples.append(f"{path} -> {exc!r}")
                conn.close()
                conn = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
        conn.close()

    try:
        rss_start = rss_kb(proc.pid)
        t0 = time.monotonic()
        threads = [threading.Thread(target=client, args=(i,)) for i in range(args.clients)]
        for t in threads:
            t.start()
        samples = []
        while any(t.is_alive() for t in threads):
            time.sleep(min(15.0, max(0.1, deadline - time.monotonic())))
            samples.append((time.monotonic() - t0, rss_kb(proc.pid)))
        for t in threads:
            t.join()
        elapsed = time.monotonic() - t0
        rss_end = rss_kb(proc.pid)
    finally:
        stop_server(proc)
    print(f"load test: {args.clients} clients, {elapsed:.0f} s, {counters['requests']} requests "
          f"({counters['requests'] / elapsed:.0f}/s), {len(items)} distinct requests")
    print(f"wrong answers {counters['wrong']}, 5xx {counters['5xx']}, connection errors {counters['errors']}")
    print(f"worker RSS: start {rss_start / 1024:.1f} MiB, end {rss_end / 1024:.1f} MiB; during: "
          + ", ".join(f"{t:.0f}s {kb / 1024:.1f}" for t, kb in samples))
    for example in wrong_examples:
        print("  e.g.", example)


if __name__ == "__main__":
    main()
