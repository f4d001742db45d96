"""A client of a running graspforce service, with the library API's calls and errors.

    with graspforce.Client("http://127.0.0.1:8000", timeout=30) as client:
        answer = client.optimize(request)              # the /v1/optimize document, or RequestError
        items = client.batch("quality", candidates)    # any number of requests, in order

One connection pool (httpx) serves every call. ``batch`` splits the requests into the server's own batch size and
body limit (read once from /healthz), so a caller never meets GRASPFORCE_MAX_BATCH; each item comes back as
``{"index", "ok", "result", "error"}`` with ``index`` counting the caller's list and ``error`` a
:class:`RequestError` (its ``problem`` document as the server sent it), so one bad request spoils no other.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from typing import Any

import httpx
import orjson

from .encoding import encode
from .problems import RequestError, problem

OPERATIONS = ("analyze", "optimize", "quality")
#: Bytes a batch body adds around its items: '{"requests":[' + ']}', with room to spare.
_BATCH_ENVELOPE = 64


class Client:
    """Sync client of one graspforce service. ``timeout`` [s] bounds each HTTP call (connect, read, write)."""

    def __init__(self, base_url: str = "http://127.0.0.1:8000", timeout: float = 30.0, *,
                 transport: httpx.BaseTransport | None = None) -> None:
        self._http = httpx.Client(base_url=base_url, timeout=timeout, transport=transport,
                                  headers={"content-type": "application/json"})
        self._limits: dict[str, Any] | None = None

    def __enter__(self) -> Client:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def close(self) -> None:
        self._http.close()

    def health(self) -> dict[str, Any]:
        """The /healthz document: status, version, pid and the service's limits."""
        return self._answer(self._http.get("/healthz"))

    def analyze(self, request: dict[str, Any] | str | bytes) -> dict[str, Any]:
        return self._post("/v1/analyze", _body(request))

    def optimize(self, request: dict[str, Any] | str | bytes) -> dict[str, Any]:
        return self._post("/v1/optimize", _body(request))

    def quality(self, request: dict[str, Any] | str | bytes) -> dict[str, Any]:
        return self._post("/v1/quality", _body(request))

    def batch(self, kind: str, requests: Iterable[dict[str, Any] | str | bytes]) -> list[dict[str, Any]]:
        """Every request answered by /v1/batch/{kind}, in order: ``{"index", "ok", "result", "error"}`` per request,
        ``error`` a :class:`RequestError` for a refused one (a request too large for one body included)."""
        if kind not in OPERATIONS:
            raise ValueError(f"kind must be one of {', '.join(OPERATIONS)}, got {kind!r}")
        limits = self._server_limits()
        out: list[dict[str, Any]] = []
        for first, chunk in _chunks([_body(r) for r in requests], limits["max_batch"], limits["max_body_bytes"]):
            out.extend(self._batch_chunk(kind, first, chunk, limits["max_body_bytes"]))
        return out

    # --- internals -----------------------------------------------------------------------------------------------

    def _server_limits(self) -> dict[str, Any]:
        if self._limits is None:
            self._limits = self.health()["limits"]
        return self._limits

    def _batch_chunk(self, kind: str, first: int, chunk: list[bytes], max_body: int) -> list[dict[str, Any]]:
        if len(chunk) == 1 and len(chunk[0]) + _BATCH_ENVELOPE > max_body:
            detail = f"the request is {len(chunk[0])} bytes; the service takes bodies of at most {max_body} bytes"
            return [_item(first, None, RequestError(problem(413, detail)))]
        response = self._http.post(f"/v1/batch/{kind}", content=b'{"requests":[' + b",".join(chunk) + b"]}")
        results = self._answer(response)["results"]
        return [_item(first + r["index"], r["result"], RequestError(r["error"]) if r["error"] else None)
                for r in results]

    def _post(self, path: str, body: bytes) -> dict[str, Any]:
        return self._answer(self._http.post(path, content=body))

    @staticmethod
    def _answer(response: httpx.Response) -> dict[str, Any]:
        if response.headers.get("content-type", "").startswith("application/problem+json"):
            raise RequestError(orjson.loads(response.content))
        response.raise_for_status()
        return orjson.loads(response.content)


def _body(request: dict[str, Any] | str | bytes) -> bytes:
    if isinstance(request, bytes):
        return request
    if isinstance(request, str):
        return request.encode()
    if isinstance(request, dict):
        return encode(request)
    raise TypeError(f"a request is a dict or JSON text (str or bytes), not {type(request).__name__}")


def _chunks(bodies: list[bytes], max_items: int, max_bytes: int) -> Iterator[tuple[int, list[bytes]]]:
    """Consecutive runs of at most ``max_items`` bodies whose batch body fits ``max_bytes``: (first index, bodies)."""
    start, chunk, size = 0, [], _BATCH_ENVELOPE
    for i, body in enumerate(bodies):
        if chunk and (len(chunk) == max_items or size + len(body) + 1 > max_bytes):
            yield start, chunk
            start, chunk, size = i, [], _BATCH_ENVELOPE
        chunk.append(body)
        size += len(body) + 1
    if chunk:
        yield start, chunk


def _item(index: int, result: dict[str, Any] | None, error: RequestError | None) -> dict[str, Any]:
    return {"index": index, "ok": error is None, "result": result, "error": error}
