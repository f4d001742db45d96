"""Median timing helpers shared by the benchmarks."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def median_seconds(fn: Callable[[], object], *, min_time: float = 0.3, min_runs: int = 20, max_runs: int = 20000,
                   warmup: float = 0.2) -> float:
    """Median wall time of ``fn()`` over repeated runs (at least ``min_runs``, about ``min_time`` seconds), after
    ``warmup`` seconds of calls (caches, imports, and this VM's CPU, which takes a moment to leave its idle state)."""
    fn()
    end = time.perf_counter() + warmup
    while time.perf_counter() < end:
        fn()
    samples: list[float] = []
    deadline = time.perf_counter() + min_time
    while len(samples) < min_runs or (time.perf_counter() < deadline and len(samples) < max_runs):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)


def fmt_us(seconds: float) -> str:
    return f"{seconds * 1e6:9.1f} us"
