"""POST /v1/batch/{analyze, optimize, quality}: many requests in one call, each answered on its own."""

from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request
from starlette.concurrency import run_in_threadpool

from graspforce.app.config import Settings, settings_dependency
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


async def _run(operation: str, batch: BatchRequest, request: Request, settings: Settings) -> ORJSONResponse:
    if len(batch.requests) > settings.max_batch:
        raise InvalidGraspError(f"a batch holds at most {settings.max_batch} requests (GRASPFORCE_MAX_BATCH); "
                                f"got {len(batch.requests)}", field="requests")
    results = await run_in_threadpool(batch_documents, batch.requests, settings, request.url.path, operation)
    return ORJSONResponse({"results": results})


@router.post("/optimize", response_model=BatchResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Many optimize requests in one call")
async def optimize_batch(batch: Annotated[BatchRequest, Body(openapi_examples=_example("optimize"))], request: Request,
                         settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Results in request order; a bad or infeasible item never spoils its neighbours."""
    return await _run("optimize", batch, request, settings)


@router.post("/analyze", response_model=AnalyzeBatchResponse, response_class=ORJSONResponse,
             responses=ERROR_RESPONSES, summary="Many analyze requests in one call")
async def analyze_batch(batch: Annotated[BatchRequest, Body(openapi_examples=_example("analyze"))], request: Request,
                        settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Results in request order; a bad item never spoils its neighbours."""
    return await _run("analyze", batch, request, settings)


@router.post("/quality", response_model=QualityBatchResponse, response_class=ORJSONResponse,
             responses=ERROR_RESPONSES, summary="Many quality requests in one call")
async def quality_batch(batch: Annotated[BatchRequest, Body(openapi_examples=_example("quality"))], request: Request,
                        settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Rank many candidate grasps in one call; results in request order."""
    return await _run("quality", batch, request, settings)
