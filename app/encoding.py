"""Response encoding: orjson with numpy arrays serialized natively (bases are n x n numbers)."""

from __future__ import annotations

from typing import Any

import orjson
from fastapi.responses import JSONResponse

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def encode(content: Any) -> bytes:
    """A response document as JSON bytes (numpy arrays included)."""
    return orjson.dumps(content, option=_OPTIONS)


class ORJSONResponse(JSONResponse):
    """JSONResponse (so FastAPI documents the response model) rendered by orjson."""

    media_type = "application/json"

    def render(self, content: Any) -> bytes:
        return encode(content)


class ProblemResponse(ORJSONResponse):
    media_type = "application/problem+json"
