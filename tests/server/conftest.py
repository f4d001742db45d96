"""A real server for the tests that need one: `graspforce serve` on a free loopback port."""

import os
import socket
import subprocess
import sys
import time
import urllib.request

import pytest


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(workers: int = 1, env: dict | None = None):
    port = free_port()
    process = subprocess.Popen([sys.executable, "-m", "graspforce.app.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
                                "--workers", str(workers)], env={**os.environ, "OPENBLAS_NUM_THREADS": "1", **(env or {})},
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while time.time() < deadline:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/healthz", timeout=1):
                return process, port
        except OSError:
            time.sleep(0.1)
    process.kill()
    raise RuntimeError("the server did not start")


@pytest.fixture(scope="module")
def server():
    process, port = start_server()
    yield port
    process.terminate()
    process.wait(timeout=30)
