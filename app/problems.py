"""Problem documents (RFC 9457) in the request's terms, without any web framework: the HTTP handlers, the batch
endpoints and the command line all describe failures with these."""

from __future__ import annotations

from typing import Any

from graspforce.solver.errors import GraspError, SolverFailureError, SolverNotFoundError


PROBLEM_TYPES = {
    400: "urn:graspforce:problem:bad-request",
    404: "urn:graspforce:problem:not-found",
    405: "urn:graspforce:problem:method-not-allowed",
    413: "urn:graspforce:problem:payload-too-large",
    415: "urn:graspforce:problem:unsupported-media-type",
    422: "urn:graspforce:problem:invalid-request",
    500: "urn:graspforce:problem:internal-error",
}
TITLES = {400: "Bad request", 404: "Not found", 405: "Method not allowed", 413: "Payload too large",
          415: "Unsupported media type", 422: "Invalid request", 500: "Internal error"}


class RequestError(Exception):
    """A request that was refused (4xx), in the library and the Client alike: ``status``, ``errors`` (each
    ``{"field": JSON path, "message", "type"}``, the list an HTTP 422 carries) and the whole ``problem`` document."""

    def __init__(self, problem_document: dict) -> None:
        self.problem = problem_document
        self.status: int = problem_document.get("status", 422)
        self.errors: list[dict] = list(problem_document.get("errors") or [])
        super().__init__(problem_document.get("detail") or problem_document.get("title") or "invalid request")


#: Error types of domain errors, in the request's terms.
ERROR_KINDS = {"InvalidGraspError": "invalid_grasp", "InvalidOptionsError": "invalid_option"}


def json_path(loc: tuple[Any, ...] | list[Any]) -> str:
    """('body', 'contacts', 2, 'normal') -> 'contacts[2].normal'."""
    path = ""
    for part in loc:
        if part == "body" and not path:
            continue
        if isinstance(part, int):
            path += f"[{part}]"
        else:
            path += f".{part}" if path else str(part)
    return path or "$"


def problem(status: int, detail: str, *, instance: str | None = None, errors: list[dict] | None = None,
            field: str = "$") -> dict:
    """A problem document; every one carries an ``errors`` list (one entry naming ``field`` when none is given)."""
    if errors is None:
        errors = [{"field": field, "message": detail, "type": PROBLEM_TYPES.get(status, "error").rsplit(":", 1)[-1]}]
    return {"type": PROBLEM_TYPES.get(status, "about:blank"), "title": TITLES.get(status, "Error"), "status": status,
            "detail": detail, "instance": instance, "errors": errors}


#: Parts of pydantic's error locations that name a union branch or a validator, not a field of the request.
_TYPE_TAGS = {"int", "str", "float", "bool", "list", "dict", "none"}
#: pydantic's message prefixes for errors raised inside validators.
_MESSAGE_PREFIXES = ("Value error, ", "Assertion failed, ")
#: Union fields whose branch errors read better as one message.
_UNION_MESSAGES = {
    "link": "must be a link number k >= 1 (joint chains: the link after the finger's joint k) or the name of a link "
            "(model hands)",
}


def _is_field(part: object) -> bool:
    return isinstance(part, int) or not ("[" in part or "-" in part or part in _TYPE_TAGS)


#: Fields that belong to one endpoint: what a refusal elsewhere says of them.
_ENDPOINT_FIELDS = {
    "contact_forces": "is a /v1/analyze field (a force to split into the four components); this endpoint does not "
                      "take it",
    "options.quality": "is a /v1/quality field; this endpoint does not take it",
}


#: What a fixed-length vector holds, by the last name of its field: said when it has the wrong length.
_VECTOR_SHAPES = {
    "wrench": "6 numbers [fx, fy, fz, mx, my, mz] [N, N·m]",
    "task_wrenches": "6 numbers [fx, fy, fz, mx, my, mz] [N, N·m]",
    **dict.fromkeys(("position", "normal", "direction", "origin", "axis", "point"), "3 numbers [x, y, z]"),
    "quaternion": "4 numbers [x, y, z, w] (scalar last)",
}


def _vector_name(field: str) -> str:
    """'options.quality.task_wrenches[2]' -> 'task_wrenches'; 'contacts[0].normal' -> 'normal'."""
    return field.rsplit(".", 1)[-1].split("[", 1)[0]


def _message(e: dict, field: str = "") -> str:
    if e.get("type") == "extra_forbidden" and field in _ENDPOINT_FIELDS:
        return _ENDPOINT_FIELDS[field]
    if e.get("type") in ("too_short", "too_long") and _vector_name(field) in _VECTOR_SHAPES:
        got = e.get("ctx", {}).get("actual_length")
        return f"must be {_VECTOR_SHAPES[_vector_name(field)]}" + (f", not {got}" if got is not None else "")
    text = str(e.get("msg", "invalid"))
    for prefix in _MESSAGE_PREFIXES:
        if text.startswith(prefix):
            text = text[len(prefix):]
    return text


def validation_errors(exc_errors: list[dict], prefix: tuple = ()) -> list[dict]:
    """pydantic errors as {field, message, type} in the request's terms: exact JSON paths, no type tags, one entry
    per field (the branches of a union merged)."""
    out: list[dict] = []
    seen: dict[str, dict] = {}
    for e in exc_errors:
        raw = tuple(prefix) + tuple(e.get("loc", ()))
        loc = tuple(p for p in raw if _is_field(p))
        field = json_path(loc)
        branch = len(loc) < len(raw)  # an error of one branch of a union (or a tagged validator)
        message = _message(e, field)
        kind = str(e.get("type", "value_error"))
        if branch and loc and isinstance(loc[-1], str) and loc[-1] in _UNION_MESSAGES:
            message, kind = _UNION_MESSAGES[loc[-1]], "invalid_value"
        if field in seen:
            entry = seen[field]
            if branch and message not in entry["message"]:
                entry["message"] += f"; or {message}"
            continue
        entry = {"field": field, "message": message, "type": kind}
        seen[field] = entry
        out.append(entry)
    return out


def validation_problem(errors: list[dict], instance: str | None) -> dict:
    """The 422 problem for a list of field errors (from :func:`validation_errors`)."""
    detail = "; ".join(f"{e['field']}: {e['message']}" for e in errors[:5])
    return problem(422, detail or "invalid request", instance=instance, errors=errors)


def grasp_error_problem(exc: GraspError, instance: str | None, prefix: str = "") -> tuple[int, dict]:
    """Status and problem document for a domain error (solver failures are the server's fault: 500)."""
    if isinstance(exc, SolverFailureError):
        return 500, problem(500, exc.message, instance=instance)
    field = exc.field or "$"
    if prefix:
        field = f"{prefix}.{field}" if field != "$" else prefix
    kind = "solver_not_found" if isinstance(exc, SolverNotFoundError) else ERROR_KINDS.get(type(exc).__name__, "invalid")
    return 422, problem(422, f"{field}: {exc.message}", instance=instance,
                        errors=[{"field": field, "message": exc.message, "type": kind}])
