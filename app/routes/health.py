import os
from typing import Annotated

from fastapi import APIRouter, Depends
from fastapi.responses import RedirectResponse

from graspforce import __version__
from graspforce.app.config import Settings, settings_dependency
from graspforce.app.responses import ORJSONResponse
from graspforce.schemas.responses import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health, response_class=ORJSONResponse)
async def healthz(settings: Annotated[Settings, Depends(settings_dependency)]) -> ORJSONResponse:
    """Liveness: the process answers (async: no CPU work, no thread-pool hop), and the limits it answers within
    (the Client sizes its batches by them)."""
    limits = {name: getattr(settings, name) for name in LIMIT_FIELDS}
    return ORJSONResponse({"status": "ok", "version": __version__, "pid": os.getpid(), "limits": limits})


#: The settings a client needs to size its requests.
LIMIT_FIELDS = ("max_body_bytes", "max_batch", "max_contacts", "max_joints", "max_components", "solver_time_limit")


@router.get("/", include_in_schema=False)
async def root() -> RedirectResponse:
    """The service's front page is its interactive documentation."""
    return RedirectResponse("/docs", status_code=307)
