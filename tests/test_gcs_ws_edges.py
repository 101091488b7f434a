"""The telemetry WebSocket opens only with the token and, from a browser, only for this server's
own page; its frames are strict JSON (a non-finite number is null, which `JSON.parse` reads)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from gcs_support import ServedApp
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from gcs.api.routes.telemetry import strict_json
from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings

TOKEN = "ws-edges-token"


def test_the_websocket_needs_the_token_and_a_same_origin_page(tmp_path: Path) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1)])
    app = create_app(settings, token=TOKEN)
    with ServedApp(app) as served:
        url = f"{served.ws_url}/api/telemetry"
        refused = [
            (url, None),
            (f"{url}?token=wrong", None),
            (f"{url}?token={TOKEN}", "http://evil.example"),
            (f"{url}?token={TOKEN}", f"http://127.0.0.1:{served.port + 1}"),
        ]
        for address, origin in refused:
            with pytest.raises(InvalidStatus) as info:
                connect(address, origin=origin, open_timeout=5)  # type: ignore[arg-type]
            assert info.value.response.status_code == 403, (address, origin)
        assert app.state.gcs.ws_refused == len(refused)
        for origin in (None, served.url):  # a program (no Origin) or the map itself
            with connect(f"{url}?token={TOKEN}", origin=origin, open_timeout=5) as ws:  # type: ignore[arg-type]
                assert json.loads(ws.recv(timeout=5))["type"] == "telemetry"


def test_frames_are_strict_json() -> None:
    frame = {"aircraft": [{"roll_deg": math.nan, "x_m": math.inf, "alt_m": 3.5, "ids": (1, -math.inf)}]}
    text = strict_json(frame)
    assert json.loads(text) == {"aircraft": [{"roll_deg": None, "x_m": None, "alt_m": 3.5, "ids": [1, None]}]}
    assert "NaN" not in text and "Infinity" not in text
