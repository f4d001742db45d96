"""`graspforce run optimize` over 10,000 Fig. 2-like grasps (random rigid motions and loads): requests per second
in-process on one thread (run_chunk called directly: the baseline), the local engine with 1 and 2 workers and the
Ray engine on this machine, each as the command a user runs (process start, pool start, reading, writing).

Targets: 2 workers >= 1.7x one worker; the Ray engine within 1.5x of the local engine (same worker count).
Run: make bench-cli  (or: python -m bench.bench_cli [--count N])
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from graspforce.app.datasets import run_chunk
from graspforce.schemas.examples import fig2_dexterous
from tests.helpers import random_rotation, transform_document

ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def write_dataset(path: Path, count: int) -> list[bytes]:
    rng = np.random.default_rng(1)
    lines = []
    for _ in range(count):
        doc = transform_document(fig2_dexterous(), random_rotation(rng), rng.normal(0, 0.1, 3))
        doc["wrench"] = list(np.concatenate((rng.normal(0, 2, 3), rng.normal(0, 0.01, 3))))
        doc["options"]["include_bases"] = False
        lines.append(json.dumps(doc).encode())
    path.write_bytes(b"\n".join(lines) + b"\n")
    return lines


def timed_command(*args) -> float:
    start = time.perf_counter()
    result = subprocess.run([sys.executable, "-m", "graspforce.app.cli", *args], env=ENV, capture_output=True)
    elapsed = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(result.stderr.decode()[-2000:])
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--count", type=int, default=10_000)
    count = parser.parse_args().count
    with tempfile.TemporaryDirectory() as folder:
        source = Path(folder) / "grasps.jsonl"
        lines = write_dataset(source, count)
        start = time.perf_counter()
        for k in range(0, count, 64):
            run_chunk("optimize", k, lines[k:k + 64])
        rates = {"in-process, 1 thread": count / (time.perf_counter() - start)}
        for workers in (1, 2):
            seconds = timed_command("run", "optimize", str(source), "-o", f"{folder}/local{workers}.jsonl",
                                    "--workers", str(workers))
            rates[f"local, {workers} worker{'s' if workers > 1 else ''}"] = count / seconds
        try:
            import ray  # noqa: F401
            seconds = timed_command("run", "optimize", str(source), "-o", f"{folder}/ray.jsonl", "--engine", "ray",
                                    "--workers", "2")
            rates["ray (local cluster), 2 CPUs"] = count / seconds
            same = Path(f"{folder}/ray.jsonl").read_bytes() == Path(f"{folder}/local2.jsonl").read_bytes()
        except ImportError:
            same = None
    base = rates["in-process, 1 thread"]
    print(f"{count} grasps")
    for name, rate in rates.items():
        print(f"  {name:30s} {rate:8.0f} requests/s  ({rate / base:.2f}x in-process)")
    scaling = rates["local, 2 workers"] / rates["local, 1 worker"]
    print(f"2 workers / 1 worker: {scaling:.2f}x (target >= 1.7x): {'PASS' if scaling >= 1.7 else 'MISS'}")
    if "ray (local cluster), 2 CPUs" in rates:
        ratio = rates["local, 2 workers"] / rates["ray (local cluster), 2 CPUs"]
        print(f"local / ray (2 each): {ratio:.2f}x (target <= 1.5x): {'PASS' if ratio <= 1.5 else 'MISS'}; "
              f"identical output bytes: {same}")


if __name__ == "__main__":
    main()
