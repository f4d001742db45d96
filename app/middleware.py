"""Pure-ASGI body-size limit: 413 before the body is parsed, in a way every common client sees.

A body declared (Content-Length) or streamed beyond the limit is answered 413 without being buffered. Closing the
connection while the client is still sending makes some clients (Python's urllib and http.client) fail with a broken
pipe instead of reading the answer, so the rest of the body is read and discarded first, up to DRAIN_LIMIT bytes;
a client that asked `Expect: 100-continue` is answered at once, before it sends the body.
"""

from __future__ import annotations

import orjson

from .problems import problem

#: At most this many bytes of an oversized body are read (and discarded) so that the client reads the 413.
DRAIN_LIMIT = 64 * 1024 * 1024


class BodySizeLimit:
    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        expects_continue = False
        for name, value in scope.get("headers", ()):
            if name == b"expect" and value.lower() == b"100-continue":
                expects_continue = True
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    return await self._reject(scope, send, 400, "invalid Content-Length")
                if declared > self.max_bytes:
                    if not expects_continue and declared <= DRAIN_LIMIT:
                        await _drain(receive, DRAIN_LIMIT)
                    return await self._reject(scope, send, 413, f"body of {declared} bytes exceeds {self.max_bytes}")
        received = 0
        too_large = False

        async def limited_receive():
            nonlocal received, too_large
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_bytes:
                    too_large = True
                    if message.get("more_body", False):
                        await _drain(receive, DRAIN_LIMIT - received)
                    raise _TooLarge()
            return message

        try:
            await self.app(scope, limited_receive, send)
        except _TooLarge:
            await self._reject(scope, send, 413, f"body exceeds {self.max_bytes} bytes")

    async def _reject(self, scope, send, status: int, detail: str) -> None:
        body = orjson.dumps(problem(status, detail, instance=scope.get("path")))
        await send({"type": "http.response.start", "status": status,
                    "headers": [(b"content-type", b"application/problem+json"),
                                (b"content-length", str(len(body)).encode()), (b"connection", b"close")]})
        await send({"type": "http.response.body", "body": body})


async def _drain(receive, limit: int) -> None:
    """Read and discard the rest of the request body, at most ``limit`` bytes (nothing is kept)."""
    read = 0
    while read < limit:
        message = await receive()
        if message["type"] != "http.request":
            return
        read += len(message.get("body", b""))
        if not message.get("more_body", False):
            return


class _TooLarge(Exception):
    pass
