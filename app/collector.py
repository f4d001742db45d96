"""Python's cyclic garbage collector in graspforce's own long-lived processes: the server's workers and the workers
of `graspforce run` (never in a process that imports graspforce as a library: its collector is its owner's).

A request allocates thousands of short-lived objects (its request model, lists, small arrays), nearly all freed by
their reference counts. At CPython's default young threshold (700 allocations) the collector ran several times per
request over them, and every tenth of those runs walked the tens of thousands of objects that numpy, scipy,
pydantic and FastAPI keep for the life of the process. Measured on 1,280 Fig. 2-like lines answered in one process:
9-11% of the time went to the collector, about as much as leaving it off.
"""

from __future__ import annotations

import gc

#: Allocations between two young-generation collections (CPython's default is 700).
GC_YOUNG_THRESHOLD = 10_000

_settled = False


def settle_collector() -> None:
    """Everything allocated so far (the imported modules) out of the collector's sight (gc.freeze), and the young
    generation collected every GC_YOUNG_THRESHOLD allocations; once per process (later calls do nothing)."""
    global _settled
    if _settled:
        return
    _settled = True
    gc.freeze()
    _, older, oldest = gc.get_threshold()
    gc.set_threshold(GC_YOUNG_THRESHOLD, older, oldest)
