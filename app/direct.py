"""The grasp routes answered straight from ASGI: POST /v1/analyze, /v1/optimize and /v1/quality.

FastAPI's per-request machinery (the exception middleware, the async exit stack, routing, dependency resolution)
costs about 0.25 ms on a 2-core machine: a fifth of a fingertip grasp's whole answer. These three routes take
nothing from it: they read the raw body themselves and validate it with pydantic's JSON parser. So this ASGI layer,
installed inside the body-size limit, answers them directly with the same pieces the FastAPI routes use:

    the body's checks        app.errors.check_json_body (422 without a body, 415 unless it declares JSON)
    the answer               app.dispatch.answer_body (inline or in the thread pool, as for the routes)
    the settings             settings_dependency, or the application's override of it (tests override it)
    errors                   the handler the application registered for the exception's class
    the response             app.encoding.encode, with ORJSONResponse's status line and headers

Everything else (other paths and methods, unexpected exceptions, which go to the server-error handler) passes
through to FastAPI. The routes stay declared there, so the OpenAPI contract is unchanged, and they answer exactly
as this layer does (tests/api/test_direct.py compares the two on valid and invalid requests).
"""

from __future__ import annotations

import inspect

from starlette.requests import ClientDisconnect, Request

from .config import settings_dependency
from .dispatch import answer_body
from .encoding import encode
from .errors import check_json_body

#: path -> operation of the routes answered here.
DIRECT_ROUTES = {"/v1/analyze": "analyze", "/v1/optimize": "optimize", "/v1/quality": "quality"}


class DirectGraspRoutes:
    def __init__(self, app, application) -> None:
        self.app = app  # the rest of the middleware stack and FastAPI's router
        self.application = application  # the FastAPI application: its exception handlers and dependency overrides

    async def __call__(self, scope, receive, send):
        operation = DIRECT_ROUTES.get(_route_path(scope)) if scope["type"] == "http" else None
        if operation is None or scope["method"] != "POST":
            return await self.app(scope, receive, send)
        try:
            body = check_json_body(await _read_body(receive), _content_type(scope))
            settings = await self._settings()
            content = encode(await answer_body(operation, body, settings))
        except Exception as exc:
            handler = self._handler(exc)
            if handler is None:  # a bug: the server-error handler answers 500, as for any route
                raise
            response = await handler(Request(scope), exc)
            return await response(scope, receive, send)
        # what ORJSONResponse sends, without building one (tests compare status, headers and body with the routes)
        await send({"type": "http.response.start", "status": 200,
                    "headers": [(b"content-length", str(len(content)).encode("latin-1")),
                                (b"content-type", b"application/json")]})
        await send({"type": "http.response.body", "body": content})

    async def _settings(self):
        dependency = self.application.dependency_overrides.get(settings_dependency, settings_dependency)
        settings = dependency()
        return await settings if inspect.isawaitable(settings) else settings

    def _handler(self, exc: Exception):
        """The application's handler for ``exc`` (most specific class first), None for the catch-all one."""
        handlers = self.application.exception_handlers
        for cls in type(exc).__mro__:
            if cls is Exception:
                return None
            if cls in handlers:
                return handlers[cls]
        return None


async def _read_body(receive) -> bytes:
    """The whole request body (as Request.body() reads it: a disconnect mid-body is ClientDisconnect)."""
    chunks = []
    while True:
        message = await receive()
        if message["type"] == "http.disconnect":
            raise ClientDisconnect()
        chunks.append(message.get("body", b""))
        if not message.get("more_body", False):
            return b"".join(chunks)


def _content_type(scope) -> str:
    for name, value in scope["headers"]:
        if name == b"content-type":
            return value.decode("latin-1")
    return ""


def _route_path(scope) -> str:
    """The path the router matches: scope["path"] without the application's root_path (as Starlette strips it)."""
    path, root = scope.get("path", ""), scope.get("root_path", "")
    if root and path.startswith(root) and path[len(root):len(root) + 1] == "/":
        return path[len(root):]
    return path
