"""GET /viewer: the 3-D grasp viewer, a static page (three.js vendored from the npm registry, no CDN)."""

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

STATIC = Path(__file__).resolve().parent.parent / "static"

router = APIRouter(tags=["viewer"])


@router.get("/viewer", include_in_schema=False)
async def viewer() -> FileResponse:
    """The viewer page; ?example=fig2|fig3|fig4 loads one of the paper's grasps."""
    return FileResponse(STATIC / "viewer.html", media_type="text/html")
