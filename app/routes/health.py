import os

from fastapi import APIRouter
from fastapi.responses import RedirectResponse

from app import __version__
from app.encoding import ORJSONResponse
from schemas.responses import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health, response_class=ORJSONResponse)
async def healthz() -> ORJSONResponse:
    """Liveness: the process answers (async: no CPU work, no thread-pool hop)."""
    return ORJSONResponse({"status": "ok", "version": __version__, "pid": os.getpid()})


@router.get("/", include_in_schema=False)
async def root() -> RedirectResponse:
    """The service's front page is its interactive documentation."""
    return RedirectResponse("/docs", status_code=307)
