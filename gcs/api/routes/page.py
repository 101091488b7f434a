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


@router.get("/", response_class=HTMLResponse, responses={200: {"content": {"text/html": {}}}})
def live_map(gcs: GcsDep) -> HTMLResponse:
    """The page, with the basemap tile URL (`tile_url`, empty for none) in `data-tile-url`."""
    page = (WEB_DIR / "index.html").read_text(encoding="utf-8")
    tile_url = html.escape(gcs.settings.tile_url or "", quote=True)
    return HTMLResponse(page.replace('data-tile-url=""', f'data-tile-url="{tile_url}"', 1))
