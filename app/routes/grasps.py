from typing import Annotated

from fastapi import APIRouter, Body, Depends

from app.config import Settings, settings_dependency
from app.encoding import ORJSONResponse
from app.routes.common import ERROR_RESPONSES, paper_examples
from app.services import analyze_document, optimize_document
from schemas.requests import GraspRequest
from schemas.responses import AnalyzeResponse, OptimizeResponse

router = APIRouter(prefix="/v1", tags=["grasps"])

CONVENTIONS = (
    "Units are SI (N, m, N·m); frames are the world frame. f is the force the hand applies ON the object, each "
    "contact's components normal-first in its contact frame (n into the object, t1 from `direction`, t2 = n x t1); "
    "equilibrium W f + w = 0; joint torques tau = J^T f."
)


@router.post("/analyze", response_model=AnalyzeResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Four-subspace analysis and classification of a grasp", description=CONVENTIONS)
def analyze_grasp(request: Annotated[GraspRequest, Body(openapi_examples=paper_examples(objective=False))],
                  settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Build W and J, split R^n into the four subspaces, classify the grasp; optionally split a given force."""
    return ORJSONResponse(analyze_document(request, settings))


@router.post("/optimize", response_model=OptimizeResponse, response_class=ORJSONResponse, responses=ERROR_RESPONSES,
             summary="Optimal contact forces and joint torques", description=CONVENTIONS +
             " Statuses infeasible, unbalanceable and solver_error are answers about the grasp (HTTP 200).")
def optimize_grasp(request: Annotated[GraspRequest, Body(openapi_examples=paper_examples(objective=True))],
                   settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Everything /v1/analyze returns, plus the verified optimal force distribution and joint torques."""
    return ORJSONResponse(optimize_document(request, settings))
