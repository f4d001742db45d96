"""Request -> solver -> response documents. No HTTP types here beyond the settings the limits come from."""

from __future__ import annotations

import time
from typing import Any

import numpy as np
from pydantic import ValidationError

from schemas.convert import analysis_document, compliance_of, solution_document, to_grasp, to_metric, to_options
from schemas.requests import GraspRequest
from solver import analyze
from solver.errors import GraspError, InvalidGraspError
from solver.optimize import optimize

from .config import Settings
from .errors import grasp_error_problem, validation_errors, validation_problem


def check_limits(request: GraspRequest, settings: Settings) -> None:
    """Bound the work of one request by the configured sizes (422 naming the field)."""
    if len(request.contacts) > settings.max_contacts:
        raise InvalidGraspError(f"at most {settings.max_contacts} contacts per request (GRASPFORCE_MAX_CONTACTS)",
                                field="contacts")
    joints = sum(len(f.joints) for f in request.hand.fingers)
    if request.matrices is not None:
        joints = len(request.matrices.J[0]) if request.matrices.J else 0
        if len(request.matrices.W[0]) > settings.max_components:
            raise InvalidGraspError(f"at most {settings.max_components} columns (GRASPFORCE_MAX_COMPONENTS)",
                                    field="matrices.W")
    if joints > settings.max_joints:
        raise InvalidGraspError(f"at most {settings.max_joints} joints per request (GRASPFORCE_MAX_JOINTS)",
                                field="matrices.J" if request.matrices is not None else "hand.fingers")


def _analysis(request: GraspRequest, settings: Settings):
    """The request's grasp, within the limits (a model hand's joints are counted once it is parsed), analyzed."""
    check_limits(request, settings)
    grasp = to_grasp(request)
    if grasp.m > settings.max_joints:
        raise InvalidGraspError(f"the hand has {grasp.m} joints; at most {settings.max_joints} per request "
                                "(GRASPFORCE_MAX_JOINTS)", field="hand")
    return analyze(grasp, rank_tolerance=request.options.rank_tolerance, metric=to_metric(request))


def analyze_document(request: GraspRequest, settings: Settings) -> dict[str, Any]:
    start = time.perf_counter()
    analysis = _analysis(request, settings)
    components = None
    if request.contact_forces is not None:
        components = analysis.split(np.asarray(request.contact_forces, dtype=float))
    doc = analysis_document(analysis, include_bases=request.options.include_bases, components=components,
                            compliance=compliance_of(request, analysis))
    doc["timing"]["total_ms"] = (time.perf_counter() - start) * 1e3
    return doc


def optimize_document(request: GraspRequest, settings: Settings) -> dict[str, Any]:
    start = time.perf_counter()
    if request.contact_forces is not None:
        raise InvalidGraspError("is an /v1/analyze field; /v1/optimize computes the forces", field="contact_forces")
    analysis = _analysis(request, settings)
    t_opt = time.perf_counter()
    solution = optimize(analysis, np.asarray(request.wrench, dtype=float), to_options(request, settings.solver_time_limit))
    doc = solution_document(analysis, solution, include_bases=request.options.include_bases,
                            compliance=compliance_of(request, analysis))
    now = time.perf_counter()
    doc["timing"].update(optimization_ms=(now - t_opt) * 1e3, total_ms=(now - start) * 1e3)
    return doc


#: Numerical exceptions that only extreme (valid but absurd) input can cause: answered as 422, not 500.
NUMERICAL_FAILURES = (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, FloatingPointError)


def analyze_json(body: bytes, settings: Settings) -> dict[str, Any]:
    """Validate a raw JSON body (pydantic's parser: NaN, infinities and bad JSON are 422s) and analyze it."""
    return _guarded(analyze_document, GraspRequest.model_validate_json(body), settings)


def optimize_json(body: bytes, settings: Settings) -> dict[str, Any]:
    return _guarded(optimize_document, GraspRequest.model_validate_json(body), settings)


def _guarded(handler, request: GraspRequest, settings: Settings) -> dict[str, Any]:
    try:
        return handler(request, settings)
    except NUMERICAL_FAILURES as exc:
        raise InvalidGraspError(f"numerically degenerate input ({type(exc).__name__}: {exc}); check the magnitudes "
                                "of positions, forces and bounds", field="$") from exc


def batch_documents(items: list[dict[str, Any]], settings: Settings, instance: str) -> list[dict[str, Any]]:
    """Each item validated and solved on its own; a bad item gets an error entry, order is kept."""
    results = []
    for index, item in enumerate(items):
        try:
            request = GraspRequest.model_validate(item)
            results.append({"index": index, "ok": True, "result": _guarded(optimize_document, request, settings),
                            "error": None})
        except ValidationError as exc:
            error = validation_problem(validation_errors(exc.errors(include_url=False)), f"{instance}#{index}")
            results.append({"index": index, "ok": False, "result": None, "error": error})
        except GraspError as exc:
            _, body = grasp_error_problem(exc, f"{instance}#{index}")
            results.append({"index": index, "ok": False, "result": None, "error": body})
    return results
