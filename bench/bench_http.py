"""HTTP round trip of /v1/optimize (Fig. 2) beside a naive in-process cvxpy solve, and throughput under load.

1. p50/p99 over one keep-alive connection to a 1-worker server, with and without bases in the response;
2. the naive in-process cvxpy build-and-solve of the same grasp (the baseline), same run;
3. throughput with 2 workers: wrk on loopback, 16 connections, bounded in time (skipped when wrk is missing).

Run: make bench-http  (or: python -m bench.bench_http [--seconds 10])
"""

from __future__ import annotations

import argparse
import http.client
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np

from bench.bench_optimize import naive
from bench.timing import median_seconds
from schemas.convert import to_grasp
from schemas.examples import fig2_dexterous
from schemas.requests import GraspRequest


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(workers: int) -> tuple[subprocess.Popen, int]:
    port = free_port()
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "uvicorn", "app.main:app", "--host", "127.0.0.1", "--port", str(port),
                             "--workers", str(workers), "--no-access-log", "--log-level", "warning"], env=env)
    for _ in range(200):
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                break
        except OSError:
            time.sleep(0.1)
    time.sleep(1.0 if workers > 1 else 0.3)
    return proc, port


def stop_server(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()


def latencies(port: int, body: bytes, count: int) -> tuple[np.ndarray, int]:
    conn = http.client.HTTPConnection("127.0.0.1", port)
    samples, size = [], 0
    for i in range(count + 100):
        t0 = time.perf_counter()
        conn.request("POST", "/v1/optimize", body, {"content-type": "application/json"})
        response = conn.getresponse()
        data = response.read()
        elapsed = time.perf_counter() - t0
        assert response.status == 200 and b'"optimal"' in data, data[:200]
        if i >= 100:
            samples.append(elapsed)
        size = len(data)
    conn.close()
    return np.array(samples), size


WRK_SCRIPT = """
wrk.method = "POST"
wrk.headers["Content-Type"] = "application/json"
wrk.body = io.open("{body}"):read("*a")
"""


def throughput(port: int, body: bytes, seconds: int) -> str:
    if shutil.which("wrk") is None:
        return "wrk not installed (apt-get install wrk): throughput skipped"
    with tempfile.TemporaryDirectory() as tmp:
        body_path = os.path.join(tmp, "body.json")
        with open(body_path, "wb") as f:
            f.write(body)
        script = os.path.join(tmp, "post.lua")
        with open(script, "w") as f:
            f.write(WRK_SCRIPT.replace("{body}", body_path))
        out = subprocess.run(["wrk", "-t2", "-c16", f"-d{seconds}s", "--latency", "-s", script,
                              f"http://127.0.0.1:{port}/v1/optimize"], capture_output=True, text=True, timeout=seconds + 30)
    lines = [l for l in out.stdout.splitlines() if "Requests/sec" in l or "50%" in l or "99%" in l or "Non-2xx" in l]
    return " | ".join(l.strip() for l in lines)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=int, default=10)
    parser.add_argument("--count", type=int, default=2000)
    args = parser.parse_args()
    doc = fig2_dexterous()
    grasp = to_grasp(GraspRequest.model_validate(doc))
    wrench = np.array(doc["wrench"])
    baseline = median_seconds(lambda: naive(grasp, wrench), min_time=1.0, min_runs=20)
    bodies = {"with bases": json.dumps(doc).encode()}
    lean = dict(doc, options={"objective": "min_torque", "include_bases": False})
    bodies["without bases"] = json.dumps(lean).encode()
    proc, port = start_server(1)
    try:
        print(f"naive in-process cvxpy build-and-solve (Fig. 2): median {baseline * 1e6:.0f} us")
        for label, body in bodies.items():
            lat, size = latencies(port, body, args.count)
            p50, p99 = np.percentile(lat, 50), np.percentile(lat, 99)
            print(f"HTTP /v1/optimize, 1 worker, keep-alive, {label:13s} ({size} B): p50 {p50 * 1e6:.0f} us, "
                  f"p99 {p99 * 1e6:.0f} us, p99/p50 {p99 / p50:.2f}, naive/p50 {baseline / p50:.1f}x")
    finally:
        stop_server(proc)
    proc, port = start_server(2)
    try:
        print(f"2 workers, wrk 16 connections, {args.seconds} s: {throughput(port, bodies['with bases'], args.seconds)}")
    finally:
        stop_server(proc)


if __name__ == "__main__":
    main()
