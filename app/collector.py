"""Python's cyclic garbage collector in graspforce's own long-lived processes: the server's workers and the workers
of `graspforce run` (never in a process that imports graspforce as a library: its collector is its owner's).

A request allocates thousands of short-lived objects (its request model, lists, small arrays), nearly all freed by
their reference counts. At CPython's default young threshold (700 allocations) the collector ran several times per
request over them, and every tenth of those runs walked the tens of thousands of objects that numpy, scipy,
pydantic and FastAPI keep for the life of the process. Measured on 1,280 Fig. 2-like lines answered in one process:
9-11% of the time went to the collector, about as much as leaving it off.

Even every 10,000 allocations, a young collection in the middle of a run's slice of lines walked the slice's live
requests, arrays and answers (about 10,000 objects, 1.6-2.5 ms, none of them garbage): 48-64 µs a Fig. 2-like line.
So a run's worker holds the collector off while it answers a slice and collects once after it, when the slice's
objects are gone (held_collection).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager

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


@contextmanager
def held_collection() -> Iterator[None]:
    """No automatic collection inside the block, and afterwards the generations collected that an automatic
    collection would have taken (the oldest whose count is over its threshold, the young one at least), so a
    block's cyclic garbage lives no longer than the block. Only in a process whose collector is settled (a worker of
    graspforce's own); elsewhere the block runs under its owner's collector, untouched."""
    if not _settled or not gc.isenabled():
        yield
        return
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        counts, thresholds = gc.get_count(), gc.get_threshold()
        generation = 0
        for older in (1, 2):
            if counts[older] + 1 > thresholds[older]:  # the young collection below adds one to the next count
                generation = older
        gc.collect(generation)
