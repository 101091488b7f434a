"""`python -m gcs --replay DIR`: the map page and the replay API for one `swarm run` output folder.

No vehicles, no swarm bus, no store: the page (with `data-replay="run"`, so it replays at once
and opens no WebSocket), Leaflet, the page's files and /api/replay (the token as the ground
station's: SWARM_GCS_TOKEN, else generated and printed). Built on the same routes as the live
ground station's replay, so a run folder replays as a recorded flight does. The timeline is
built before the server listens, so the page a user opens from the printed URL has it at once.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.responses import HTMLResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from gcs import errors
from gcs.api.routes import replay
from gcs.api.routes.page import LEAFLET_DIR, WEB_DIR, page_html
from gcs.replay_sources import RUN_FLIGHT, ReplayService, RunFolder, RunFolderSource


def create_replay_app(folder: RunFolder, token: str, tile_url: str | None = None) -> FastAPI:
    """The replay server of `folder` (already checked: RunFolder raises RunFolderError)."""
    source = RunFolderSource(folder)

    @asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        await source.timeline(RUN_FLIGHT)  # built once, kept while the files are unchanged
        yield

    app = FastAPI(
        lifespan=lifespan,
        title="fixedwing-swarm replay",
        version="0.1.0",
        description=f"Replay of the swarm run in {folder.directory}. The replay routes need "
        "`Authorization: Bearer <token>`.",
    )
    app.state.replay = ReplayService(source, token)
    app.add_exception_handler(RequestValidationError, errors.validation_error)
    app.add_exception_handler(StarletteHTTPException, errors.http_error)

    @app.get("/", response_class=HTMLResponse, responses={200: {"content": {"text/html": {}}}})
    def replay_page() -> HTMLResponse:
        """The map page in replay mode."""
        return HTMLResponse(page_html(tile_url, RUN_FLIGHT))

    app.include_router(replay.router)
    app.state.route_methods = errors.route_methods(list(app.routes))
    app.mount("/static/leaflet", StaticFiles(directory=LEAFLET_DIR), name="leaflet")
    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")
    return app
