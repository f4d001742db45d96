"""JSON encoding of answers: orjson with numpy arrays serialized natively (bases are n x n numbers). One encoder for
the HTTP responses, the command line's lines and the library API's documents, so all three carry the same bytes."""

from __future__ import annotations

from typing import Any

import orjson

_OPTIONS = orjson.OPT_SERIALIZE_NUMPY


def encode(content: Any) -> bytes:
    """A response document as JSON bytes (numpy arrays included)."""
    return orjson.dumps(content, option=_OPTIONS)


def plain(content: Any) -> Any:
    """A response document as plain Python values (lists, floats, ...): exactly what :func:`encode` writes, read
    back, so that ``orjson.dumps(plain(doc)) == encode(doc)`` byte for byte."""
    return orjson.loads(encode(content))
