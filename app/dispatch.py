"""Where a grasp request is computed: on the event loop when it is small, in the thread pool otherwise.

A fingertip grasp costs well under a millisecond of CPU; handing it to a thread and back costs about as much again
(two context switches and the GIL hand-over), and buys nothing, since the worker is one process and the work is
CPU-bound either way. So a request whose body is small (``inline_max_body_bytes``) is validated on the loop and,
when its size n x m bounds its work (``inline_max_work``, a few milliseconds at most), answered there too. Model
hands, quality measures, large grasps and batches go to the thread pool, so that the loop stays free to answer
/healthz and to accept connections while they run.
"""

from __future__ import annotations

from typing import Any

from starlette.concurrency import run_in_threadpool

from .config import Settings
from .services import answer_request, inline_work, parse_request, run_json

#: Operations that may run on the event loop (quality runs Qhull and several cone programs: always the pool).
INLINE_OPERATIONS = frozenset({"analyze", "optimize"})


async def answer_body(operation: str, body: bytes, settings: Settings) -> dict[str, Any]:
    """The response document of a raw JSON body, computed inline or in the thread pool (same code path)."""
    if len(body) > settings.inline_max_body_bytes:
        return await run_in_threadpool(run_json, operation, body, settings)
    request = parse_request(operation, body)
    if operation in INLINE_OPERATIONS and inline_work(request) <= settings.inline_max_work:
        return answer_request(operation, request, settings)
    return await run_in_threadpool(answer_request, operation, request, settings)
