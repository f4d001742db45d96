"""The slowest request the default limits allow, and /healthz while a flood of them runs (make worst-case).

The request: 66 three-joint fingers (198 joints) with 200 contacts (66 fingertips, plus palm contacts of every
model), a load, torque limits on every joint, once with exact cones and once with 64-edge pyramids. Printed: its
time and peak memory in-process, then, against `graspforce serve` with 2 workers and 4 clients flooding it, the
latency of /healthz (p50, p99, max) and of the flooding requests.
"""

from __future__ import annotations

import http.client
import json
import resource
import statistics
import threading
import time
import tracemalloc

import numpy as np

from graspforce.app.config import Settings
from graspforce.app.services import optimize_json
from graspforce.schemas.examples import fingertip_grasp
from tests.server.conftest import start_server

FLOOD_SECONDS = 10.0


def worst_request(pyramid: bool) -> bytes:
    doc = fingertip_grasp(66, models=None, wrench=[1.0, -2.0, -9.81, 0.01, 0.02, 0.0])
    rng = np.random.default_rng(0)
    models = ["point_friction", "soft_finger", "line", "plane", "point_frictionless"]
    for i in range(200 - 66):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        model = models[i % 5]
        c = {"name": f"palm{i}", "model": model, "position": list(0.04 * u), "normal": list(-u),
             "direction": list(rng.normal(size=3))}
        if model != "point_frictionless":
            c["mu"] = 0.6
        c.update({"soft_finger": {"torsion": 0.004}, "line": {"length": 0.01}, "plane": {"half_extents": [0.005, 0.004]}}
                 .get(model, {}))
        doc["contacts"].append(c)
    doc["options"] = {"objective": "min_force", "torque_limits": [5.0] * 198, "include_bases": False,
                      "friction_cone": "pyramid" if pyramid else "exact", "pyramid_edges": 64}
    return json.dumps(doc).encode()


def main() -> None:
    settings = Settings()
    for pyramid in (False, True):
        body = worst_request(pyramid)
        optimize_json(body, settings)
        start = time.perf_counter()
        doc = optimize_json(body, settings)
        elapsed = time.perf_counter() - start
        tracemalloc.start()  # a second run for the memory: tracing slows Python code down
        optimize_json(body, settings)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        timing = doc["timing"]
        build = timing["analysis_ms"] + doc["solver"]["build_time_ms"]
        print(f"worst request ({'64-edge pyramids' if pyramid else 'exact cones'}, n = {doc['n']}, m = {doc['m']}, "
              f"{len(body) / 1e3:.0f} kB): {elapsed * 1e3:.0f} ms (analysis and build {build:.0f} ms), status "
              f"{doc['status']}, peak Python memory {peak / 2**20:.1f} MiB (solver time limit "
              f"{settings.solver_time_limit} s)")
    print(f"process max RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    process, port = start_server(workers=2)
    body = worst_request(False)
    stop = time.time() + FLOOD_SECONDS
    flood_times: list[float] = []

    def flood() -> None:
        connection = http.client.HTTPConnection("127.0.0.1", port, timeout=60)
        while time.time() < stop:
            t0 = time.perf_counter()
            connection.request("POST", "/v1/optimize", body=body, headers={"Content-Type": "application/json"})
            connection.getresponse().read()
            flood_times.append(time.perf_counter() - t0)

    threads = [threading.Thread(target=flood) for _ in range(4)]
    for t in threads:
        t.start()
    health: list[float] = []
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    while time.time() < stop:
        t0 = time.perf_counter()
        connection.request("GET", "/healthz")
        connection.getresponse().read()
        health.append(time.perf_counter() - t0)
        time.sleep(0.01)
    for t in threads:
        t.join()
    process.terminate()
    process.wait(timeout=30)
    health.sort()
    p99 = health[int(0.99 * (len(health) - 1))]
    print(f"/healthz under the flood: {len(health)} requests, p50 {statistics.median(health) * 1e3:.1f} ms, "
          f"p99 {p99 * 1e3:.1f} ms, max {health[-1] * 1e3:.1f} ms (target p99 < 100 ms: "
          f"{'PASS' if p99 < 0.1 else 'MISS'}); the flood: {len(flood_times)} worst requests, median "
          f"{statistics.median(flood_times) * 1e3:.0f} ms each")


if __name__ == "__main__":
    main()
