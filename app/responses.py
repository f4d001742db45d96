"""HTTP responses rendered by the one encoder (:func:`graspforce.app.encoding.encode`)."""

from __future__ import annotations

from typing import Any

from fastapi.responses import JSONResponse

from .encoding import encode


class ORJSONResponse(JSONResponse):
    """JSONResponse (so FastAPI documents the response model) rendered by orjson."""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        return encode(content)


class ProblemResponse(ORJSONResponse):
    media_type = "application/problem+json"
