"""The library API: a request document in, the answer document out, in the caller's own process.

    graspforce.analyze(request) / optimize(request) / quality(request) -> dict

``request`` is the document an HTTP body carries (a dict, or JSON text as str or bytes); the answer is the document
the HTTP endpoint returns, as plain Python values, through the same code path (:mod:`graspforce.app.services`):
``orjson.dumps(answer)`` equals the endpoint's body byte for byte but for the wall-clock ``timing`` fields. A refused
request raises :class:`RequestError` carrying the ``errors`` list of the HTTP 422 (JSON path and message per field);
a solver failure raises :class:`~graspforce.solver.errors.SolverFailureError`, as the service answers 500.
"""

from __future__ import annotations

from typing import Any

from graspforce.solver.errors import GraspError, SolverFailureError

from .encoding import encode, plain
from .limits import RequestLimits
from .problems import RequestError, grasp_error_problem, problem, validation_errors, validation_problem
from .services import is_validation_error, run_json

_DEFAULT_LIMITS = RequestLimits()

Request = dict[str, Any] | str | bytes


def _body(request: Request) -> bytes | str:
    if isinstance(request, (bytes, str)):
        return request
    if isinstance(request, dict):
        # the HTTP path's own validation (pydantic's JSON parser, strict), so the same input gets the same refusal;
        # numpy arrays in the document are written as the lists they hold
        return encode(request)
    raise TypeError(f"a request is a dict or JSON text (str or bytes), not {type(request).__name__}")


def answer(operation: str, request: Request, limits: RequestLimits | None = None) -> dict[str, Any]:
    """The answer document of ``operation`` ("analyze", "optimize" or "quality") for one request."""
    instance = f"/v1/{operation}"
    try:
        return plain(run_json(operation, _body(request), limits or _DEFAULT_LIMITS))
    except SolverFailureError:
        raise
    except GraspError as exc:
        raise RequestError(grasp_error_problem(exc, instance)[1]) from exc
    except RecursionError as exc:
        raise RequestError(problem(400, "JSON nested too deeply", instance=instance)) from exc
    except ValueError as exc:  # pydantic's ValidationError is one
        if not is_validation_error(exc):
            raise
        raise RequestError(validation_problem(validation_errors(exc.errors(include_url=False)), instance)) from exc


def analyze(request: Request, limits: RequestLimits | None = None) -> dict[str, Any]:
    """The /v1/analyze document: ranks, the four dimensions, Nc, the grasp type, bases, W and J."""
    return answer("analyze", request, limits)


def optimize(request: Request, limits: RequestLimits | None = None) -> dict[str, Any]:
    """The /v1/optimize document: status, the contact forces and their four components, the joint torques."""
    return answer("optimize", request, limits)


def quality(request: Request, limits: RequestLimits | None = None) -> dict[str, Any]:
    """The /v1/quality document: force closure, epsilon, hull volume, singular-value and task measures."""
    return answer("quality", request, limits)
