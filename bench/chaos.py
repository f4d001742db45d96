"""Chaos check (make chaos): load on `graspforce serve` with 2 workers, one worker SIGKILLed mid-load, then SIGTERM.

Several clients (keep-alive connections, the paper's grasps) compare every answer with the in-process answer to
the last bit of the forces. Printed: answered, right, wrong, connection errors, 5xx, the time until both workers
answer again. Asserted: 0 wrong, 0 5xx, full strength again within 10 s, and a clean exit (status 0) on SIGTERM with
requests in flight. Bounded: about a minute.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

from graspforce.app.config import Settings
from graspforce.app.services import optimize_json
from graspforce.schemas.examples import PAPER_GRASPS
from tests.server.conftest import start_server

CLIENTS = 6
LOAD_SECONDS = 12.0
RECOVERY_LIMIT = 10.0


def children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                fields = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(entry))
    return out


def workers_answering(port: int, tries: int = 40) -> set[int]:
    pids = set()
    for _ in range(tries):
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1) as r:
                pids.add(json.load(r)["pid"])
        except OSError:
            pass
    return pids


def main() -> int:
    settings = Settings()
    bodies = [json.dumps(make()).encode() for make in PAPER_GRASPS.values()]
    expected = [np.array(optimize_json(body, settings)["contact_forces"]) for body in bodies]
    process, port = start_server(workers=2)
    counts = {"answered": 0, "right": 0, "wrong": 0, "connection_errors": 0, "5xx": 0}
    lock = threading.Lock()
    stop = time.time() + LOAD_SECONDS

    def client(seed: int) -> None:
        connection = None
        k = seed
        while time.time() < stop:
            k += 1
            body = bodies[k % len(bodies)]
            try:
                if connection is None:
                    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
                connection.request("POST", "/v1/optimize", body=body, headers={"Content-Type": "application/json"})
                response = connection.getresponse()
                payload = response.read()
            except (OSError, http.client.HTTPException):
                with lock:
                    counts["connection_errors"] += 1
                connection = None
                continue
            with lock:
                counts["answered"] += 1
                if response.status >= 500:
                    counts["5xx"] += 1
                elif np.array_equal(np.array(json.loads(payload)["contact_forces"]), expected[k % len(bodies)]):
                    counts["right"] += 1
                else:
                    counts["wrong"] += 1

    threads = [threading.Thread(target=client, args=(i,)) for i in range(CLIENTS)]
    for t in threads:
        t.start()
    time.sleep(3.0)
    before = children(process.pid)
    # the supervisor's children: the worker processes (uvicorn may also keep a resource tracker: skip it)
    workers = [p for p in before if b"resource_tracker" not in Path(f"/proc/{p}/cmdline").read_bytes()]
    victim = workers[0]
    os.kill(victim, signal.SIGKILL)
    killed_at = time.time()
    recovered = spawned = None  # [s] after the kill: both workers answer / the replacement process exists
    while time.time() - killed_at < RECOVERY_LIMIT + 5:
        alive = [p for p in children(process.pid) if p != victim and
                 b"resource_tracker" not in Path(f"/proc/{p}/cmdline").read_bytes()]
        if len(alive) >= 2 and spawned is None:
            spawned = time.time() - killed_at
        if len(alive) >= 2 and len(workers_answering(port, 20)) >= 2:
            recovered = time.time() - killed_at
            break
        time.sleep(0.2)
    for t in threads:
        t.join()
    # SIGTERM with requests in flight: they finish, the server exits 0
    inflight = [threading.Thread(target=lambda: urllib.request.urlopen(urllib.request.Request(
        f"http://127.0.0.1:{port}/v1/optimize", data=bodies[1], headers={"Content-Type": "application/json"}),
        timeout=10).read()) for _ in range(4)]
    for t in inflight:
        t.start()
    time.sleep(0.05)
    process.send_signal(signal.SIGTERM)
    for t in inflight:
        t.join()
    code = process.wait(timeout=30)
    print(f"chaos: {counts['answered']} answered, {counts['right']} right, {counts['wrong']} wrong, "
          f"{counts['connection_errors']} connection errors, {counts['5xx']} 5xx; killed worker {victim}; "
          f"both workers answering again after {recovered if recovered is None else round(recovered, 2)} s "
          f"(replacement started after {spawned if spawned is None else round(spawned, 2)} s); "
          f"exit status on SIGTERM {code}")
    failures = []
    if counts["wrong"] or counts["5xx"]:
        failures.append("wrong answers or 5xx")
    if recovered is None or recovered > RECOVERY_LIMIT:
        failures.append(f"not back to 2 workers within {RECOVERY_LIMIT} s")
    if code != 0:
        failures.append(f"exit status {code} on SIGTERM")
    if counts["right"] < 100:
        failures.append("too little load to mean anything")
    if failures:
        print("chaos: FAILED: " + "; ".join(failures))
        return 1
    print("chaos: PASSED")
    return 0


if __name__ == "__main__":
    sys.exit(main())
