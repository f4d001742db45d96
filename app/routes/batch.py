from typing import Annotated

from fastapi import APIRouter, Body, Depends, Request

from app.config import Settings, settings_dependency
from app.encoding import ORJSONResponse
from app.routes.common import ERROR_RESPONSES
from app.services import batch_documents
from schemas.examples import PAPER_GRASPS
from schemas.responses import BatchRequest, BatchResponse
from solver.errors import InvalidGraspError

router = APIRouter(prefix="/v1/batch", tags=["batch"])

EXAMPLE = {"paper_grasps": {"summary": "The paper's three grasps in one batch",
                            "value": {"requests": [make() for make in PAPER_GRASPS.values()]}}}


@router.post("/optimize", response_model=BatchResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Many optimize requests in one call")
def optimize_batch(batch: Annotated[BatchRequest, Body(openapi_examples=EXAMPLE)], request: Request,
                   settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Results in request order; a bad or infeasible item never spoils its neighbours."""
    if len(batch.requests) > settings.max_batch:
        raise InvalidGraspError(f"a batch holds at most {settings.max_batch} requests (GRASPFORCE_MAX_BATCH); "
                                f"got {len(batch.requests)}", field="requests")
    return ORJSONResponse({"results": batch_documents(batch.requests, settings, request.url.path)})
