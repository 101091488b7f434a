"""The live map: GET / serves gcs/web/index.html; its script and style live under /static, and
Leaflet (the xstatic-leaflet package, so the page needs no internet) under /static/leaflet."""

from __future__ import annotations

import html
from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import HTMLResponse
from xstatic.pkg import leaflet

from gcs.state import GcsDep

WEB_DIR = Path(__file__).resolve().parents[2] / "web"
LEAFLET_DIR = Path(leaflet.BASE_DIR)
router = APIRouter(tags=["page"])


def page_html(tile_url: str | None, replay: str = "") -> str:
    """index.html with the basemap tile URL (empty for none) in `data-tile-url` and, on a server
    that only replays, the flight it serves in `data-replay` (the page then opens no WebSocket)."""
    page = (WEB_DIR / "index.html").read_text(encoding="utf-8")
    tile = html.escape(tile_url or "", quote=True)
    page = page.replace('data-tile-url=""', f'data-tile-url="{tile}"', 1)
    return page.replace('data-replay=""', f'data-replay="{html.escape(replay, quote=True)}"', 1)


@router.get("/", response_class=HTMLResponse, responses={200: {"content": {"text/html": {}}}})
def live_map(gcs: GcsDep) -> HTMLResponse:
    """The page, with the basemap tile URL (`tile_url`, empty for none) in `data-tile-url`."""
    return HTMLResponse(page_html(gcs.settings.tile_url))
