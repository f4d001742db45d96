"""Request -> result, owning no transport: the HTTP routes, the batch endpoints and the command line (local
process pool or Ray tasks) all call these, so one code path computes every answer.

    analyze_json / optimize_json / quality_json   raw JSON body -> response document (raises domain errors)
    parse_request, answer_request, inline_work    the same in two steps, for the routes' inline path (see
                                                  app/dispatch.py): validate, size the work, then answer
    run_item(operation, item), run_items(...)    one batch item or JSON line, or a chunk of them -> {"index", "ok",
                                                  "result"|"error"} each (the grasps of a chunk analyzed together)
                                                  (never raises for a bad item: the error is data)
"""

from __future__ import annotations

import logging
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from graspforce.schemas.documents import analysis_document, contact_worlds_many, quality_document, solution_document
from graspforce.schemas.request_reader import GraspRead, read_request
from graspforce.schemas.to_solver import grasp_spec, to_options, to_quality_options
from graspforce.solver.grasp import Grasp
from graspforce.solver.subspaces import Analysis, analyze_many
from graspforce.solver.checks import analysis_warnings, analysis_warnings_many, solution_warnings, solution_warnings_many
from graspforce.solver.compliance import ComplianceSolution, solve_compliance
from graspforce.solver.contacts import ContactModel
from graspforce.solver.errors import GraspError, InvalidGraspError
from graspforce.solver.grasp_spec import GraspSpec, build_grasps, joint_compliance, metric_of
from graspforce.solver.scene_limits import SceneLimits
from graspforce.solver.optimize import optimize
from graspforce.solver.optimize.batch import optimize_many
from graspforce.solver.quality import evaluate_quality

from .limits import RequestLimits
from .problems import grasp_error_problem, problem, validation_errors, validation_problem

if TYPE_CHECKING:  # pydantic and the request models load on first use: a request the reader does not accept
    from graspforce.schemas.requests import GraspRequest

log = logging.getLogger("graspforce")


def requested_joints(request: GraspRequest) -> int:
    """The joints a joint-chain or raw-matrix request names (model hands: 0 until their model is parsed)."""
    if request.matrices is not None:
        return len(request.matrices.J[0]) if request.matrices.J else 0
    return sum(len(f.joints) for f in request.hand.fingers)


def check_limits(request: GraspRequest, limits: RequestLimits) -> None:
    """Bound the work of one request by the configured sizes (422 naming the field)."""
    if len(request.contacts) > limits.max_contacts:
        raise InvalidGraspError(f"at most {limits.max_contacts} contacts per request (GRASPFORCE_MAX_CONTACTS)",
                                field="contacts")
    joints = requested_joints(request)
    if request.matrices is not None and len(request.matrices.W[0]) > limits.max_components:
        raise InvalidGraspError(f"at most {limits.max_components} columns (GRASPFORCE_MAX_COMPONENTS)",
                                field="matrices.W")
    if joints > limits.max_joints:
        raise InvalidGraspError(f"at most {limits.max_joints} joints per request (GRASPFORCE_MAX_JOINTS)",
                                field="matrices.J" if request.matrices is not None else "hand.fingers")


@dataclass
class Prepared:
    """A validated request on its way to its answer: its spec, its grasp (within the limits) and the time spent."""

    request: GraspRequest
    spec: GraspSpec
    grasp: Grasp
    seconds: float
    include_bases: bool  # options.include_bases, or the run's default where the request does not say


def prepare(request: GraspRequest, limits: RequestLimits, include_bases: bool | None = None) -> Prepared:
    """The request's grasp, within the limits (a model hand's joints are counted once it is parsed);
    ``include_bases``: the default of options.include_bases (bases_wanted)."""
    prepared = prepare_many([request], limits, include_bases)[0]
    if isinstance(prepared, Exception):
        raise prepared
    return prepared


def prepare_many(requests: list[GraspRequest], limits: RequestLimits,
                 include_bases: bool | None = None) -> list[Prepared | Exception]:
    """:func:`prepare` of each request, or the exception it raises: joint-chain grasps of one structure are
    assembled together (solver.grasp_stack), each exactly as alone; each item's time is its share."""
    start = time.perf_counter()
    out: list[Prepared | Exception | None] = [None] * len(requests)
    specs = []
    for index, request in enumerate(requests):
        try:
            check_limits(request, limits)
            specs.append((index, grasp_spec(request)))
        except Exception as exc:  # noqa: BLE001 - the item's error entry
            out[index] = exc
    scene_limits = SceneLimits(max_bodies=limits.max_scene_bodies, max_geoms=limits.max_scene_geoms,
                               max_contacts=limits.max_contacts, max_asset_bytes=limits.max_asset_bytes)
    grasps = build_grasps([spec for _, spec in specs], scene_limits)
    share = (time.perf_counter() - start) / max(len(requests), 1)
    for (index, spec), grasp in zip(specs, grasps):
        if isinstance(grasp, Exception):
            out[index] = grasp
        elif grasp.m > limits.max_joints:
            out[index] = InvalidGraspError(f"the hand has {grasp.m} joints; at most {limits.max_joints} per request "
                                           "(GRASPFORCE_MAX_JOINTS)", field="hand")
        else:
            out[index] = Prepared(requests[index], spec, grasp, share, bases_wanted(requests[index], include_bases))
    return out


def analyses_of(prepared: list[Prepared]) -> list[Analysis]:
    """The analysis of each prepared request: requests of one rank tolerance are analyzed together (stacks of one
    shape share their SVD calls, solver.subspaces.analyze_many), each exactly as alone."""
    by_tolerance: dict[float, list[int]] = {}
    for index, item in enumerate(prepared):
        by_tolerance.setdefault(item.request.options.rank_tolerance, []).append(index)
    out: list = [None] * len(prepared)
    for tolerance, members in by_tolerance.items():
        analyses = analyze_many([prepared[i].grasp for i in members], tolerance,
                                [metric_of(prepared[i].spec) for i in members])
        for index, analysis in zip(members, analyses):
            out[index] = analysis
    return out


def request_analysis(request: GraspRequest, limits: RequestLimits):
    """The request's grasp, within the limits, analyzed (one request: what the benchmarks and tests call)."""
    return analyses_of([prepare(request, limits)])[0]


def wrench_of(request: GraspRequest, analysis) -> np.ndarray:
    """The request's wrench [N, N·m] about object.origin; a scene's object, when none is given, bears its weight."""
    scene = analysis.grasp.scene
    if scene is not None and "wrench" not in request.model_fields_set:
        return scene.weight
    return np.asarray(request.wrench, dtype=float)


def grasp_warnings(analysis, parts: dict | None = None) -> list[dict]:
    """The warnings every answer carries: the grasp's own (model hands, palm contacts) and the analysis's (``parts``:
    as _answer_parts formed them with the batch's)."""
    if parts is not None:
        return parts["grasp_warnings"]
    return list(analysis.grasp.warnings) + analysis_warnings(analysis)


def compliance_of(request: GraspRequest, spec: GraspSpec, analysis) -> ComplianceSolution | None:
    """The compliance model for the request's wrench, when the request carries stiffness."""
    if analysis.metric.is_euclidean:
        return None
    return solve_compliance(analysis, wrench_of(request, analysis), joint_compliance(spec, analysis.grasp))


def _analysis_answer(item: Prepared, analysis, limits: RequestLimits, parts: dict | None = None) -> dict[str, Any]:
    request, spec = item.request, item.spec
    components = None
    if request.contact_forces is not None:
        components = analysis.split(np.asarray(request.contact_forces, dtype=float))
    return analysis_document(analysis, include_bases=item.include_bases, warnings=grasp_warnings(analysis, parts),
                             components=components, compliance=compliance_of(request, spec, analysis))


def optimization_of(item: Prepared, analysis, limits: RequestLimits) -> tuple:
    """What optimize takes for a prepared request: (analysis, wrench, options)."""
    return analysis, wrench_of(item.request, analysis), to_options(item.request, limits.solver_time_limit)


def _optimization_answer(item: Prepared, analysis, limits: RequestLimits, solved=None,
                         parts: dict | None = None) -> dict[str, Any]:
    """``solved``: (the solution, the seconds it took) when the batch optimized it already; ``parts``: what
    _answer_parts formed for it with the batch's other answers."""
    request, spec = item.request, item.spec
    t_opt = time.perf_counter()
    if solved is None:
        solution, seconds = optimize(*optimization_of(item, analysis, limits)), 0.0
    else:
        solution, seconds = solved
    if parts is not None and "solution_warnings" in parts:
        warnings = grasp_warnings(analysis, parts) + parts["solution_warnings"]
    else:
        warnings = grasp_warnings(analysis) + solution_warnings(solution)
    doc = solution_document(analysis, solution, include_bases=item.include_bases, warnings=warnings,
                            compliance=compliance_of(request, spec, analysis),
                            world=None if parts is None else parts.get("world"))
    doc["timing"]["optimization_ms"] = (seconds + time.perf_counter() - t_opt) * 1e3
    return doc


def _quality_answer(item: Prepared, analysis, limits: RequestLimits, parts: dict | None = None) -> dict[str, Any]:
    report = evaluate_quality(analysis, to_quality_options(item.request, limits.solver_time_limit))
    return quality_document(analysis, report, warnings=grasp_warnings(analysis, parts))


#: operation -> the answer of a prepared and analyzed request
ANSWERS = {"analyze": _analysis_answer, "optimize": _optimization_answer, "quality": _quality_answer}


def finish(operation: str, item: Prepared, analysis, limits: RequestLimits, solved=None,
           parts: dict | None = None) -> dict[str, Any]:
    """The operation's document for a prepared request and its analysis (``solved``: its optimization, done with
    the batch's; ``parts``: what _answer_parts formed for it); total_ms is the request's own time (its preparation,
    its analysis, its answer: in a batch, not the others', its share of what was done together)."""
    start = time.perf_counter()
    answer = ANSWERS[operation]
    if solved is not None:
        doc = answer(item, analysis, limits, solved, parts)
    elif parts is not None:
        doc = answer(item, analysis, limits, parts=parts)
    else:
        doc = answer(item, analysis, limits)
    doc["timing"]["total_ms"] = (item.seconds + analysis.analysis_time + (0.0 if solved is None else solved[1]) +
                                 time.perf_counter() - start) * 1e3
    return doc


def _answer_parts(operation: str, analyses: list, solved: list) -> list[dict | None]:
    """What a batch's answers form together, per analyzed item (None for the others): the grasps' warnings
    (checks.analysis_warnings_many) and, for optimize, the solutions' warnings (checks.solution_warnings_many) and
    the contacts' world forces and moments (documents.contact_worlds_many), each stacked for grasps of one
    structure and the single answer's to the last bit. When a stacked pass fails (an extreme item), every answer
    forms its own."""
    good = [i for i, analysis in enumerate(analyses) if not isinstance(analysis, Exception)]
    out: list[dict | None] = [None] * len(analyses)
    try:
        for i, warnings in zip(good, analysis_warnings_many([analyses[i] for i in good])):
            out[i] = {"grasp_warnings": list(analyses[i].grasp.warnings) + warnings}
        if operation != "optimize":
            return out
        answered = [i for i in good if solved[i] is not None and not isinstance(solved[i], Exception)]
        solutions = [solved[i][0] for i in answered]
        for i, warnings in zip(answered, solution_warnings_many(solutions)):
            out[i]["solution_warnings"] = warnings
        groups: dict[tuple, list[int]] = {}
        for i, solution in zip(answered, solutions):
            if solution.f is not None:
                grasp = analyses[i].grasp
                groups.setdefault((id(grasp.structure), grasp.frames is None), []).append(i)
        for members in groups.values():
            worlds = contact_worlds_many([analyses[i].grasp for i in members],
                                         np.array([solved[i][0].f for i in members]))
            for i, world in zip(members, worlds):
                out[i]["world"] = world
    except Exception:  # noqa: BLE001 - each answer forms its own parts
        return [None] * len(analyses)
    return out


#: Numerical exceptions that only extreme (valid but absurd) input can cause: answered as 422, not 500.
NUMERICAL_FAILURES = (np.linalg.LinAlgError, ZeroDivisionError, OverflowError, FloatingPointError)


def parse_request(operation: str, body: bytes | str | dict) -> GraspRequest | GraspRead:
    """Validate a raw JSON body or a parsed batch item: read by schemas.request_reader where it accepts it (the request
    model's values, three to five times faster), else by the operation's request model, whose errors are the 422s
    (pydantic's parser: NaN, infinities and bad JSON too)."""
    read = read_request(operation, body)
    if read is not None:
        return read
    from graspforce.schemas.requests import REQUEST_MODELS  # a worker whose every line the reader takes never needs it

    model = REQUEST_MODELS[operation]
    return model.model_validate_json(body) if isinstance(body, (bytes, str)) else model.model_validate(body)


def answer_request(operation: str, request: GraspRequest, limits: RequestLimits) -> dict[str, Any]:
    """The response document of a validated request (raises domain errors): the stages of a batch, for one."""
    try:
        item = prepare(request, limits)
        return finish(operation, item, analyses_of([item])[0], limits)
    except NUMERICAL_FAILURES as exc:
        raise _degenerate(exc) from exc


def run_json(operation: str, body: bytes | str, limits: RequestLimits) -> dict[str, Any]:
    """Validate a raw JSON body and answer it."""
    return answer_request(operation, parse_request(operation, body), limits)


def bases_wanted(request: GraspRequest, default: bool | None) -> bool:
    """options.include_bases, or ``default`` (what `graspforce run --no-bases` gives every line) where the request's
    options do not say."""
    options = request.options
    if default is None or "include_bases" in options.model_fields_set:
        return options.include_bases
    return default


def inline_work(request: GraspRequest) -> float:
    """An upper estimate of n x m, the size that bounds the work of a joint-chain or raw-matrix request (n: force
    components, m: joints); infinite for model hands, whose first parse costs milliseconds."""
    if request.hand.urdf is not None or request.hand.mjcf is not None or request.scene is not None:
        return float("inf")
    n = sum(ContactModel(c.model).size for c in request.contacts)
    return float(n * max(requested_joints(request), 1))


def analyze_json(body: bytes, limits: RequestLimits) -> dict[str, Any]:
    return run_json("analyze", body, limits)


def optimize_json(body: bytes, limits: RequestLimits) -> dict[str, Any]:
    return run_json("optimize", body, limits)


def quality_json(body: bytes, limits: RequestLimits) -> dict[str, Any]:
    return run_json("quality", body, limits)


def _degenerate(exc: Exception) -> InvalidGraspError:
    return InvalidGraspError(f"numerically degenerate input ({type(exc).__name__}: {exc}); check the magnitudes of "
                             "positions, forces and bounds", field="$")


def run_item(operation: str, item: dict[str, Any] | bytes | str, limits: RequestLimits, *, index: int = 0,
             instance: str | None = None, where: str | None = None,
             include_bases: bool | None = None) -> dict[str, Any]:
    """One request (a parsed object, or raw JSON text) -> {"index", "ok", "result", "error"}; errors are problem
    documents, exactly as the batch endpoints return them, their ``instance`` ``where`` (default
    ``<instance>#<index>``: a batch item's 0-based index). ``include_bases``: the default of options.include_bases
    for a request whose options do not say (None: the request model's own default)."""
    return run_items(operation, [item], limits, start=index, instance=instance,
                     where=None if where is None else (lambda _: where), include_bases=include_bases)[0]


def run_items(operation: str, items: list, limits: RequestLimits, *, start: int = 0, instance: str | None = None,
              where=None, include_bases: bool | None = None) -> list[dict[str, Any]]:
    """Batch items (parsed objects or raw JSON texts) -> one {"index", "ok", "result", "error"} each, in order,
    numbered from ``start``; ``where(index)`` names an item in its error (default ``<instance>#<index>``).

    Stage by stage: every item is validated and prepared, the grasps are analyzed together (stacks of one shape share
    their SVD calls), then each is answered; an item that fails at any stage becomes an error entry and the others go
    on. Each answer is the one the item gets alone, bit for bit (tests/api/test_batch_equals_single.py)."""
    def name(index: int) -> str:
        if where is not None:
            return where(index)
        return f"{instance}#{index}" if instance else f"#{index}"

    out: list[dict[str, Any] | None] = [None] * len(items)
    parsed: list[tuple[int, GraspRequest]] = []
    for offset, item in enumerate(items):
        try:
            request = parse_request(operation, item)
            parsed.append((offset, request))
        except Exception as exc:
            out[offset] = _error_item(start + offset, exc, name(start + offset))
    ready: list[tuple[int, Prepared]] = []
    for (offset, _), prepared in zip(parsed, _prepared_or_errors([request for _, request in parsed], limits,
                                                                 include_bases)):
        if isinstance(prepared, Exception):
            out[offset] = _error_item(start + offset, prepared, name(start + offset))
        else:
            ready.append((offset, prepared))
    analyses = _analyses_or_errors([prepared for _, prepared in ready])
    solved = _optimized(ready, analyses, limits) if operation == "optimize" else [None] * len(ready)
    parts = _answer_parts(operation, analyses, solved) if len(ready) > 1 else [None] * len(ready)
    for (offset, prepared), analysis, solution, part in zip(ready, analyses, solved, parts):
        try:
            if isinstance(analysis, Exception):
                raise analysis
            if isinstance(solution, Exception):
                raise solution
            result = finish(operation, prepared, analysis, limits, solution, part)
            out[offset] = {"index": start + offset, "ok": True, "result": result, "error": None}
        except Exception as exc:
            out[offset] = _error_item(start + offset, exc, name(start + offset))
    return out


def _optimized(ready: list[tuple[int, Prepared]], analyses: list, limits: RequestLimits) -> list:
    """(solution, its share of the time) or the exception, per analyzed item (None where the analysis failed): the
    batch's optimizations answered together (solver.optimize.batch), each exactly as alone."""
    members = [i for i, analysis in enumerate(analyses) if not isinstance(analysis, Exception)]
    out: list = [None] * len(ready)
    if not members:
        return out
    start = time.perf_counter()
    requests = []
    for i in members:
        try:
            requests.append(optimization_of(ready[i][1], analyses[i], limits))
        except Exception as exc:  # noqa: BLE001 - the item's error entry
            out[i] = exc
    asked = [i for i in members if out[i] is None]
    solutions = optimize_many(requests)
    share = (time.perf_counter() - start) / len(members)
    for i, solution in zip(asked, solutions):
        out[i] = solution if isinstance(solution, Exception) else (solution, share)
    return out


def _prepared_or_errors(requests: list[GraspRequest], limits: RequestLimits, include_bases: bool | None) -> list:
    """prepare_many, or, when that fails (an extreme item), each item's own preparation or exception."""
    try:
        return prepare_many(requests, limits, include_bases)
    except Exception:
        out = []
        for request in requests:
            try:
                out.append(prepare(request, limits, include_bases))
            except Exception as exc:
                out.append(exc)
        return out


def _analyses_or_errors(prepared: list[Prepared]) -> list:
    """analyses_of, or, when that fails (an extreme item), each item's own analysis or exception."""
    try:
        return analyses_of(prepared)
    except Exception:
        out = []
        for item in prepared:
            try:
                out.append(analyses_of([item])[0])
            except Exception as exc:
                out.append(exc)
        return out


def is_validation_error(exc: BaseException) -> bool:
    """A request model's refusal (a pydantic ValidationError; pydantic is loaded only once a request model is used)."""
    pydantic = sys.modules.get("pydantic")
    return pydantic is not None and isinstance(exc, pydantic.ValidationError)


def _error_item(index: int, exc: Exception, where: str) -> dict[str, Any]:
    """The error entry of an item: the problem document its exception maps to, as the routes map it."""
    if isinstance(exc, NUMERICAL_FAILURES):
        exc = _degenerate(exc)
    if is_validation_error(exc):
        error = validation_problem(validation_errors(exc.errors(include_url=False)), where)
    elif isinstance(exc, GraspError):
        _, error = grasp_error_problem(exc, where)
    elif isinstance(exc, RecursionError):
        error = problem(400, "JSON nested too deeply", instance=where)
    else:  # a bug must not lose the other items of a batch or a dataset
        log.error("unhandled error on item %s", where, exc_info=exc)
        error = problem(500, "internal error", instance=where)
    return {"index": index, "ok": False, "result": None, "error": error}


def batch_documents(items: list[dict[str, Any]], limits: RequestLimits, instance: str,
                    operation: str = "optimize") -> list[dict[str, Any]]:
    """Each item validated and solved on its own (the grasps analyzed together); a bad item gets an error entry,
    order is kept."""
    return run_items(operation, items, limits, instance=instance)
