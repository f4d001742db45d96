"""Exception handlers: every error leaves as application/problem+json (RFC 9457) naming the bad fields."""

from __future__ import annotations

import logging
from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from pydantic import ValidationError
from starlette.exceptions import HTTPException as StarletteHTTPException

from graspforce.solver.errors import GraspError

from .responses import ProblemResponse
from .problems import grasp_error_problem, problem, validation_errors, validation_problem

log = logging.getLogger("graspforce")


class MissingBody(Exception):
    """A grasp route was called without a body."""


async def json_body(request: Request) -> bytes:
    """The raw body of a grasp route (see :func:`check_json_body`)."""
    return check_json_body(await request.body(), request.headers.get("content-type", ""))


def check_json_body(body: bytes, content_type: str) -> bytes:
    """``body`` when it is there and declared JSON: 422 when it is missing, 415 for another content type."""
    if not body:
        raise MissingBody()
    media = content_type.split(";", 1)[0].strip().lower()
    if media != "application/json" and not media.endswith("+json"):
        raise StarletteHTTPException(415, f"expected an application/json body, got {media or 'no content type'!r}")
    return body


def install(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError) -> ProblemResponse:
        return ProblemResponse(validation_problem(validation_errors(list(exc.errors())), request.url.path),
                               status_code=422)

    @app.exception_handler(ValidationError)
    async def _body_validation(request: Request, exc: ValidationError) -> ProblemResponse:
        return ProblemResponse(validation_problem(validation_errors(exc.errors(include_url=False)), request.url.path),
                               status_code=422)

    @app.exception_handler(MissingBody)
    async def _missing_body(request: Request, exc: MissingBody) -> ProblemResponse:
        errors = [{"field": "$", "message": "a JSON request body is required", "type": "missing"}]
        return ProblemResponse(validation_problem(errors, request.url.path), status_code=422)

    @app.exception_handler(GraspError)
    async def _grasp(request: Request, exc: GraspError) -> ProblemResponse:
        status, body = grasp_error_problem(exc, request.url.path)
        return ProblemResponse(body, status_code=status)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException) -> ProblemResponse:
        detail = str(exc.detail)
        if exc.status_code == 404:
            detail = f"no resource {request.method} {request.url.path}; the endpoints are listed at /docs"
        elif exc.status_code == 405:
            detail = f"{request.method} is not allowed on {request.url.path}; see /docs"
        return ProblemResponse(problem(exc.status_code, detail, instance=request.url.path),
                               status_code=exc.status_code, headers=getattr(exc, "headers", None))

    @app.exception_handler(RecursionError)
    async def _too_deep(request: Request, exc: RecursionError) -> ProblemResponse:
        return ProblemResponse(problem(400, "JSON body nested too deeply", instance=request.url.path), status_code=400)

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> ProblemResponse:  # pragma: no cover - a bug
        log.exception("unhandled error on %s", request.url.path)
        return ProblemResponse(problem(500, "internal error", instance=request.url.path), status_code=500)
