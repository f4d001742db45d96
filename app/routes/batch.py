"""POST /v1/batch/{analyze, optimize, quality}: many requests in one call, each answered on its own.

The body is read once: parsed by pydantic's own JSON parser (the one BatchRequest reads with, so the items are the
objects it would give: integers beyond 64 bits stay integers, which orjson would make floats) where it is
``{"requests": [objects]}``, and only otherwise validated by BatchRequest (for the 422). FastAPI's own body handling
(json.loads, then BatchRequest copying every item's dict) cost more per item than the request reader takes to read
it. BatchRequest stays the documented body.
"""

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from pydantic_core import from_json
from starlette.concurrency import run_in_threadpool

from graspforce.app.config import Settings, settings_dependency
from graspforce.app.errors import json_body
from graspforce.app.responses import ORJSONResponse
from graspforce.app.routes.common import ERROR_RESPONSES, GRAVITY_TASK
from graspforce.app.services import batch_documents
from graspforce.schemas.examples import PAPER_GRASPS
from graspforce.schemas.responses import AnalyzeBatchResponse, BatchRequest, BatchResponse, QualityBatchResponse
from graspforce.solver.errors import InvalidGraspError

router = APIRouter(prefix="/v1/batch", tags=["batch"])


def _example(operation: str) -> dict:
    requests = []
    for make in PAPER_GRASPS.values():
        doc = make()
        if operation != "optimize":
            doc.pop("options", None)
        if operation == "quality":
            doc["options"] = {"quality": {"task_wrenches": [GRAVITY_TASK]}}
        requests.append(doc)
    return {"paper_grasps": {"summary": "The paper's three grasps in one batch", "value": {"requests": requests}}}


def batch_items(body: bytes) -> list[dict[str, Any]]:
    """The items of a batch body; a body that is not ``{"requests": [objects]}`` is BatchRequest's to refuse."""
    try:
        document = from_json(body)
    except ValueError:
        document = None
    if type(document) is dict and len(document) == 1 and type(document.get("requests")) is list and \
            all(type(item) is dict for item in document["requests"]):
        return document["requests"]
    return BatchRequest.model_validate_json(body).requests  # raises its ValidationError (a 422) for what it refuses


def batch_body(operation: str) -> dict[str, Any]:
    """The documented body: BatchRequest, the paper's grasps as the example."""
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": "#/components/schemas/BatchRequest"}, "examples": _example(operation)}}}}


async def _run(operation: str, request: Request, settings: Settings) -> ORJSONResponse:
    items = batch_items(await json_body(request))
    if len(items) > settings.max_batch:
        raise InvalidGraspError(f"a batch holds at most {settings.max_batch} requests (GRASPFORCE_MAX_BATCH); "
                                f"got {len(items)}", field="requests")
    results = await run_in_threadpool(batch_documents, items, settings, request.url.path, operation)
    return ORJSONResponse({"results": results})


@router.post("/optimize", response_model=BatchResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Many optimize requests in one call", openapi_extra=batch_body("optimize"))
async def optimize_batch(request: Request,
                         settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Results in request order; a bad or infeasible item never spoils its neighbours."""
    return await _run("optimize", request, settings)


@router.post("/analyze", response_model=AnalyzeBatchResponse, response_class=ORJSONResponse,
             responses=ERROR_RESPONSES, summary="Many analyze requests in one call",
             openapi_extra=batch_body("analyze"))
async def analyze_batch(request: Request,
                        settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Results in request order; a bad item never spoils its neighbours."""
    return await _run("analyze", request, settings)


@router.post("/quality", response_model=QualityBatchResponse, response_class=ORJSONResponse,
             responses=ERROR_RESPONSES, summary="Many quality requests in one call",
             openapi_extra=batch_body("quality"))
async def quality_batch(request: Request,
                        settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Rank many candidate grasps in one call; results in request order."""
    return await _run("quality", request, settings)
