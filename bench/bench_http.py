"""The request path a planner pays for: /v1/optimize over HTTP, batches, throughput, beside baselines of the same run.

1. the naive in-process cvxpy build-and-solve of Fig. 2 (the baseline of the HTTP ratio);
2. in-process, raw JSON body to response bytes (services.optimize_json + orjson): the per-grasp reference;
3. p50/p99 over one keep-alive connection to a 1-worker server, with two clients: httpx (what a Python planner
   uses) and a lean client (a raw socket writing prebuilt requests, so that the client costs next to nothing);
4. one /v1/batch/optimize call of 64 grasps, per grasp, against the in-process per-grasp cost;
5. throughput with the default 2 workers: wrk on loopback, 16 connections (skipped when wrk is missing).

Every body differs from the last (the load's fz steps by 1 mN over 16 variants), so nothing can answer from a cache
of bodies; the structure cache and the solver reuse are what a planner's stream of candidate grasps gets too.

Run: make bench-http  (or: python -m bench.bench_http [--seconds 10] [--count 2000])
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass

import httpx
import numpy as np
import orjson

from graspforce.app.config import Settings
from graspforce.app.services import optimize_json
from bench.bench_optimize import naive
from bench.timing import median_seconds
from graspforce.schemas.to_solver import to_grasp
from graspforce.schemas.examples import fig2_dexterous
from graspforce.schemas.requests import GraspRequest
from tests.server.conftest import start_server as start_test_server

VARIANTS = 16
BATCH_SIZE = 64


def load_variants(doc: dict, count: int = VARIANTS, include_bases: bool = False) -> list[bytes]:
    """``count`` bodies of ``doc`` that differ in their load (fz lowered by i mN), so no answer can come from a cache
    of bodies."""
    bodies = []
    for i in range(count):
        variant = copy.deepcopy(doc)
        variant["wrench"] = list(variant["wrench"])
        variant["wrench"][2] -= 1e-3 * i
        variant.setdefault("options", {})["include_bases"] = include_bases
        bodies.append(json.dumps(variant).encode())
    return bodies


def fig2_bodies(count: int = VARIANTS, include_bases: bool = False) -> list[bytes]:
    """Fig. 2 requests (min_torque) that differ in their load."""
    return load_variants(fig2_dexterous(), count, include_bases)


def start_server(workers: int) -> tuple[subprocess.Popen, int]:
    """`graspforce serve` (the tests' server), once every worker has had time to start."""
    process, port = start_test_server(workers)
    time.sleep(1.0 if workers > 1 else 0.3)
    return process, port


def stop_server(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()


@dataclass
class Latency:
    p50: float
    p99: float
    size: int


def _latency(samples: list[float], size: int) -> Latency:
    a = np.array(samples)
    return Latency(float(np.percentile(a, 50)), float(np.percentile(a, 99)), size)


def _timed(exchange, check, count: int, warmup: int) -> tuple[list[float], bytes]:
    """``exchange(i)`` -> (status, body), run warmup + count times, each answer checked by ``check`` outside the
    timed part: the last count durations [s] and the last body."""
    samples, data = [], b""
    for i in range(count + warmup):
        t0 = time.perf_counter()
        status, data = exchange(i)
        elapsed = time.perf_counter() - t0
        check(status, data)
        if i >= warmup:
            samples.append(elapsed)
    return samples, data


def _optimal(status: int, data: bytes) -> None:
    assert status == 200 and b'"optimal"' in data, data[:200]


def httpx_latency(port: int, bodies: list[bytes], count: int, path: str = "/v1/optimize") -> Latency:
    with httpx.Client(base_url=f"http://127.0.0.1:{port}", headers={"content-type": "application/json"}) as client:
        def exchange(i):
            response = client.post(path, content=bodies[i % len(bodies)])
            return response.status_code, response.content

        samples, data = _timed(exchange, _optimal, count, warmup=100)
    return _latency(samples, len(data))


class LeanClient:
    """HTTP/1.1 keep-alive over a raw socket: prebuilt request bytes out, Content-Length framed bytes in."""

    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port))
        self.sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.buffer = b""

    @staticmethod
    def request(path: str, body: bytes) -> bytes:
        return (f"POST {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(body)}\r\n\r\n").encode() + body

    def exchange(self, raw: bytes) -> tuple[int, bytes]:
        self.sock.sendall(raw)
        while b"\r\n\r\n" not in self.buffer:
            self.buffer += self.sock.recv(65536)
        head, self.buffer = self.buffer.split(b"\r\n\r\n", 1)
        status = int(head.split(b" ", 2)[1])
        length = next(int(line.split(b":", 1)[1]) for line in head.split(b"\r\n")
                      if line.lower().startswith(b"content-length:"))
        while len(self.buffer) < length:
            self.buffer += self.sock.recv(65536)
        body, self.buffer = self.buffer[:length], self.buffer[length:]
        return status, body

    def close(self) -> None:
        self.sock.close()


def lean_latency(port: int, bodies: list[bytes], count: int, path: str = "/v1/optimize") -> Latency:
    client = LeanClient(port)
    raws = [LeanClient.request(path, b) for b in bodies]

    try:
        samples, data = _timed(lambda i: client.exchange(raws[i % len(raws)]), _optimal, count, warmup=100)
    finally:
        client.close()
    return _latency(samples, len(data))


def batch_per_grasp(port: int, rounds: int = 30) -> float:
    """Median time of one /v1/batch/optimize call of BATCH_SIZE Fig. 2 grasps (lean client), per grasp."""
    items = [json.loads(b) for b in fig2_bodies(BATCH_SIZE)]
    client = LeanClient(port)
    raw = LeanClient.request("/v1/batch/optimize", orjson.dumps({"requests": items}))

    def all_optimal(status: int, data: bytes) -> None:
        assert status == 200 and data.count(b'"optimal"') == BATCH_SIZE, data[:300]

    try:
        samples, _ = _timed(lambda _: client.exchange(raw), all_optimal, rounds, warmup=3)
    finally:
        client.close()
    return float(np.median(samples)) / BATCH_SIZE


def in_process_per_grasp(bodies: list[bytes]) -> float:
    """Raw body -> response bytes in this process, median over the variants."""
    settings = Settings()
    state = {"i": 0}

    def once():
        state["i"] += 1
        return orjson.dumps(optimize_json(bodies[state["i"] % len(bodies)], settings), option=orjson.OPT_SERIALIZE_NUMPY)

    return median_seconds(once, min_time=1.0)


def naive_baseline() -> float:
    doc = fig2_dexterous()
    grasp = to_grasp(GraspRequest.model_validate(doc))
    wrench = np.array(doc["wrench"])
    return median_seconds(lambda: naive(grasp, wrench), min_time=1.0, min_runs=20)


WRK_SCRIPT = """
local bodies = {}
for i = 0, %(count)d - 1 do
  local f = io.open("%(dir)s/body" .. i .. ".json", "rb"); bodies[i] = f:read("*a"); f:close()
end
local n = 0
request = function()
  n = n + 1
  return wrk.format("POST", "/v1/optimize", {["Content-Type"] = "application/json"}, bodies[n %% %(count)d])
end
"""


@dataclass
class Throughput:
    requests_per_second: float | None
    summary: str
    healthz_p50: float | None = None  # [s] /healthz latency measured while wrk runs
    healthz_p99: float | None = None


def probe_healthz(port: int, stop: threading.Event, samples: list[float]) -> None:
    """/healthz every 20 ms on its own connection, until ``stop``."""
    client = LeanClient(port)
    raw = b"GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n"
    try:
        while not stop.is_set():
            t0 = time.perf_counter()
            client.exchange(raw)
            samples.append(time.perf_counter() - t0)
            stop.wait(0.02)
    finally:
        client.close()


def throughput(port: int, bodies: list[bytes], seconds: int, connections: int = 16) -> Throughput:
    if shutil.which("wrk") is None:
        return Throughput(None, "wrk not installed (apt-get install wrk): throughput skipped")
    with tempfile.TemporaryDirectory() as tmp:
        for i, body in enumerate(bodies):
            with open(os.path.join(tmp, f"body{i}.json"), "wb") as f:
                f.write(body)
        script = os.path.join(tmp, "post.lua")
        with open(script, "w") as f:
            f.write(WRK_SCRIPT % {"count": len(bodies), "dir": tmp})
        stop, health = threading.Event(), []
        prober = threading.Thread(target=probe_healthz, args=(port, stop, health), daemon=True)
        prober.start()
        try:
            out = subprocess.run(["wrk", "-t2", f"-c{connections}", f"-d{seconds}s", "--latency", "-s", script,
                                  f"http://127.0.0.1:{port}/v1/optimize"], capture_output=True, text=True,
                                 timeout=seconds + 30)
        finally:
            stop.set()
            prober.join(timeout=5)
    lines = [l.strip() for l in out.stdout.splitlines()
             if "Requests/sec" in l or "50%" in l or "99%" in l or "Non-2xx" in l or "errors" in l]
    rate = next((float(l.split()[-1]) for l in lines if l.startswith("Requests/sec")), None)
    h = np.array(health) if health else None
    return Throughput(rate, " | ".join(lines), None if h is None else float(np.percentile(h, 50)),
                      None if h is None else float(np.percentile(h, 99)))


@dataclass
class HttpResults:
    naive: float
    in_process: float
    httpx: Latency
    lean: Latency
    lean_with_bases: Latency
    batch: float
    wrk: Throughput


def measure(seconds: int = 10, count: int = 2000) -> HttpResults:
    bodies = fig2_bodies()
    baseline = naive_baseline()
    local = in_process_per_grasp(bodies)
    proc, port = start_server(1)
    try:
        client = httpx_latency(port, bodies, count)
        lean = lean_latency(port, bodies, count)
        lean_bases = lean_latency(port, fig2_bodies(include_bases=True), count // 2)
        batch = batch_per_grasp(port)
    finally:
        stop_server(proc)
    proc, port = start_server(2)
    try:
        rate = throughput(port, bodies, seconds)
    finally:
        stop_server(proc)
    return HttpResults(baseline, local, client, lean, lean_bases, batch, rate)


def report(r: HttpResults) -> None:
    print(f"naive in-process cvxpy build-and-solve (Fig. 2): median {r.naive * 1e6:.0f} us")
    print(f"in-process, raw body -> response bytes (Fig. 2, no bases): median {r.in_process * 1e6:.0f} us")
    print(f"\n{'HTTP /v1/optimize, 1 worker, keep-alive':44s} {'p50':>9s} {'p99':>9s} {'p99/p50':>8s} {'naive/p50':>10s}")
    for label, lat in (("httpx client, no bases", r.httpx), ("lean client, no bases", r.lean),
                       ("lean client, with bases", r.lean_with_bases)):
        print(f"{label + f' ({lat.size} B)':44s} {lat.p50 * 1e6:7.0f}us {lat.p99 * 1e6:7.0f}us {lat.p99 / lat.p50:8.2f} "
              f"{r.naive / lat.p50:9.1f}x")
    print(f"{'batch of 64 in one call, per grasp':44s} {r.batch * 1e6:7.0f}us  "
          f"({r.batch / r.in_process:.2f}x the in-process per-grasp cost)")
    print(f"\n2 workers, wrk 16 connections: {r.wrk.summary}")
    if r.wrk.healthz_p99 is not None:
        print(f"/healthz meanwhile: p50 {r.wrk.healthz_p50 * 1e3:.1f} ms, p99 {r.wrk.healthz_p99 * 1e3:.1f} ms")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=int, default=10)
    parser.add_argument("--count", type=int, default=2000)
    args = parser.parse_args()
    report(measure(args.seconds, args.count))


if __name__ == "__main__":
    main()
