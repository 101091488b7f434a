"""The live map: GET / serves gcs/web/index.html; its script and style live under /static."""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter
from fastapi.responses import FileResponse

WEB_DIR = Path(__file__).resolve().parents[2] / "web"
router = APIRouter(tags=["page"])


@router.get("/", response_class=FileResponse, responses={200: {"content": {"text/html": {}}}})
async def live_map() -> FileResponse:
    return FileResponse(WEB_DIR / "index.html", media_type="text/html")
