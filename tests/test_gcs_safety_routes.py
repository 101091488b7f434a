"""POST /api/commands/rtl and /hold: each preempts what runs and cancels what is queued; the body
is empty (or `{}`), anything else is a 422 naming the field; both need the token."""

from __future__ import annotations

from pathlib import Path

import httpx
from gcs_support import ServedApp

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings

TOKEN = "safety-routes-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SWITCH = {"formation": {"shape": "column"}}


def test_rtl_and_hold_preempt_and_cancel_the_queue(tmp_path: Path) -> None:
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1), AircraftEndpoint(id=2)])
    with ServedApp(create_app(settings, token=TOKEN)) as served, httpx.Client(base_url=served.url) as client:
        assert client.post("/api/commands/rtl").status_code == 401
        scenario = {
            "name": "t",
            "aircraft": {"count": 2, "initial": {"positions": [[0, 0], [0, 100]]}},
            "timeline": [{"command": "switch", "formation": {"shape": "v"}}],
        }
        created = client.post("/api/scenarios", json=scenario, headers=AUTH).json()
        client.post(f"/api/scenarios/{created['id']}/start", headers=AUTH)  # waits for the swarm
        queued = client.post("/api/commands/switch", json=SWITCH, headers=AUTH).json()
        assert queued["status"] == "queued"
        rtl = client.post("/api/commands/rtl", headers=AUTH)
        assert rtl.status_code == 202 and rtl.json()["kind"] == "rtl", rtl.text
        listed = {c["id"]: c for c in client.get("/api/commands").json()}
        assert listed[queued["id"]]["status"] == "cancelled"
        assert listed[queued["id"]]["reason"] == f"cancelled by rtl {rtl.json()['id']}"
        hold = client.post("/api/commands/hold", json={}, headers=AUTH)
        assert hold.status_code == 202 and hold.json()["kind"] == "hold", hold.text
        bad = client.post("/api/commands/hold", json={"radius_m": 5}, headers=AUTH)
        assert bad.status_code == 422 and "radius_m" in bad.text
