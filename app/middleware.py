"""Pure-ASGI body-size limit: 413 before the body is parsed (declared length or streamed bytes)."""

from __future__ import annotations

import orjson

from .errors import problem


class BodySizeLimit:
    def __init__(self, app, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    return await self._reject(scope, send, 400, "invalid Content-Length")
                if declared > self.max_bytes:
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


class _TooLarge(Exception):
    pass
