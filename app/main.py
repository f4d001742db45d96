"""graspforce ASGI application: `uvicorn graspforce.app.main:app`."""

from contextlib import asynccontextmanager

import anyio.to_thread
from fastapi_offline import FastAPIOffline

from fastapi.openapi.utils import get_openapi
from fastapi.staticfiles import StaticFiles

from graspforce import __version__
from graspforce.app import errors
from graspforce.app.allocator import settle_allocator
from graspforce.app.collector import settle_collector
from graspforce.app.config import get_settings
from graspforce.app.direct import DirectGraspRoutes
from graspforce.app.middleware import BodySizeLimit
from graspforce.app.routes import batch, grasps, health, viewer
from graspforce.app.routes.viewer import STATIC
from graspforce.schemas.requests import REQUEST_MODELS
from graspforce.schemas.responses import BatchRequest

DESCRIPTION = """Contact-force analysis and optimization for multifingered robot hands.
**[Open the 3-D grasp viewer](/viewer)** (`/viewer?example=fig2`, `fig3`, `fig4`).

The contact-force space R^n splits into four subspaces through the null spaces of the grasp matrix W and the hand
Jacobian J (Zhang & Gruver, IROS 1996): active fp1, passive fp2, controllable internal fh1 and uncontrollable internal
fh2 forces. The object's connectivity Nc classifies the grasp (dexterous Nc = 6, intermediate, power Nc = 0). A
friction-cone SOCP then chooses the controllable components and returns the joint torques.

Sign convention: f is the force the hand applies on the object; W f + w = 0; tau = J^T f. Units SI.

The metric: orthogonal complements, the split of a force and "fh2 held at its nominal value" use the plain dot product
of the SI components of f (the paper's definition; independent of object.origin), or, when every contact gives
`stiffness`, the compliance metric <f, g> = f^T K^-1 g. Answers say which in `metric` and then carry `compliance`
(grasp stiffness, object displacement and contact-force response under the request's wrench).
Errors are application/problem+json (RFC 9457) with an `errors` list naming each bad field.
"""


@asynccontextmanager
async def lifespan(_app):
    # The handlers are CPU-bound: a few threads per worker process are enough, and each keeps its own small
    # cache of Clarabel solvers, so anyio's default of 40 would only cost memory.
    anyio.to_thread.current_default_thread_limiter().total_tokens = get_settings().threads
    # everything imported so far lives as long as the worker: out of the collector's sight (app.collector); a
    # batch's stacks reuse the heap (app.allocator)
    settle_collector()
    settle_allocator()
    yield


def create_app(direct_routes: bool = True):
    """The application; ``direct_routes=False`` leaves the grasp routes to FastAPI alone (tests compare the two)."""
    settings = get_settings()
    application = FastAPIOffline(title="graspforce", version=__version__, description=DESCRIPTION, lifespan=lifespan)
    errors.install(application)
    application.include_router(health.router)
    application.include_router(grasps.router)
    application.include_router(batch.router)
    application.include_router(viewer.router)
    application.mount("/static", StaticFiles(directory=STATIC), name="static")
    if direct_routes:  # inside the body-size limit (added last: the outermost of the two)
        application.add_middleware(DirectGraspRoutes, application=application)
    application.add_middleware(BodySizeLimit, max_bytes=settings.max_body_bytes)

    def openapi() -> dict:
        """FastAPI's schema plus the request models the grasp routes validate themselves."""
        if application.openapi_schema is None:
            schema = get_openapi(title=application.title, version=application.version,
                                 description=application.description, routes=application.routes)
            components = schema.setdefault("components", {}).setdefault("schemas", {})
            for model in (*REQUEST_MODELS.values(), BatchRequest):
                request_schema = model.model_json_schema(ref_template="#/components/schemas/{model}")
                for name, definition in request_schema.pop("$defs", {}).items():
                    components.setdefault(name, definition)
                components[model.__name__] = request_schema
            application.openapi_schema = schema
        return application.openapi_schema

    application.openapi = openapi
    return application


app = create_app()
