"""POST /v1/analyze and /v1/optimize.

The body is read once and validated by pydantic's JSON parser: FastAPI's own body handling (json.loads, then
validation through its model field) cost about three times as much. Small requests are answered on the event loop,
the others in the thread pool (app/dispatch.py). The request schema is still the contract: it is declared below and
injected into the OpenAPI components.
"""

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request
from graspforce.app.config import Settings, settings_dependency
from graspforce.app.responses import ORJSONResponse
from graspforce.app.errors import json_body
from graspforce.app.routes.common import ERROR_RESPONSES, paper_examples
from graspforce.app.dispatch import answer_body
from graspforce.schemas.requests import REQUEST_MODELS
from graspforce.schemas.responses import AnalyzeResponse, OptimizeResponse, QualityResponse

router = APIRouter(prefix="/v1", tags=["grasps"])

CONVENTIONS = (
    "Units are SI (N, m, N·m); frames are the world frame. f is the force the hand applies ON the object, each "
    "contact's components normal-first in its contact frame (n into the object, t1 from `direction`, t2 = n x t1); "
    "equilibrium W f + w = 0; joint torques tau = J^T f."
)


def grasp_body(operation: str) -> dict[str, Any]:
    """The request body of an operation: its own request model, the paper's grasps as examples."""
    objective, quality = operation == "optimize", operation == "quality"
    return {"requestBody": {"required": True, "content": {"application/json": {
        "schema": {"$ref": f"#/components/schemas/{REQUEST_MODELS[operation].__name__}"},
        "examples": paper_examples(objective, quality=quality)}}}}


@router.post("/analyze", response_model=AnalyzeResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Four-subspace analysis and classification of a grasp", description=CONVENTIONS,
             openapi_extra=grasp_body("analyze"))
async def analyze_grasp(request: Request, settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Build W and J, split R^n into the four subspaces, classify the grasp; optionally split a given force."""
    return ORJSONResponse(await answer_body("analyze", await json_body(request), settings))


@router.post("/optimize", response_model=OptimizeResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Optimal contact forces and joint torques", description=CONVENTIONS +
             " Statuses infeasible, unbalanceable and solver_error are answers about the grasp (HTTP 200).",
             openapi_extra=grasp_body("optimize"))
async def optimize_grasp(request: Request, settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Everything /v1/analyze returns, plus the verified optimal force distribution and joint torques."""
    return ORJSONResponse(await answer_body("optimize", await json_body(request), settings))


@router.post("/quality", response_model=QualityResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Grasp quality for ranking candidate grasps", description=CONVENTIONS +
             " Force closure on the exact friction sets and its margin, Ferrari-Canny epsilon and hull volume, "
             "singular-value measures of W, SynGrasp's manipulability indices, and the largest load along each "
             "task wrench (options.quality).", openapi_extra=grasp_body("quality"))
async def grasp_quality(request: Request, settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Every quality measure of one grasp; a flat hull (rank W < 6) is an answer (epsilon 0, volume 0)."""
    return ORJSONResponse(await answer_body("quality", await json_body(request), settings))
