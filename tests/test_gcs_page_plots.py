"""The live plots under the map (real headless Chromium): what they plot is what the frames carry.

Three TEST PEER aircraft (gcs_support.MavlinkPeer) fly east 50 m apart in a line, level at
300 m. The ground station is on a swarm bus nobody answers, so a posted switch goes out (`sent`)
and is the formation in effect: the formation error is measured against it. Every sample of
`gcsPlots.series()` is compared with the frame of the same swarm time as the page received it
(captured from its WebSocket): altitudes and link ages per aircraft, the closest pair and the
formation error as `frame.figures` carries them; the altitudes also equal GET /api/aircraft.
Each canvas has its lines drawn, reset() clears and update() takes a synthesized frame (as a
replay feeds them). No console errors, no request off 127.0.0.1. A screenshot goes to
artifacts/gcs-live-plots.png (git-ignored).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import free_udp_port
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, wait_until
from playwright.sync_api import Page, WebSocket, expect
from test_gcs_page import ARTIFACTS, PageWatch, page

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin

__all__ = ["page"]  # the browser fixture, shared with test_gcs_page

TOKEN = "page-plots-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
KEY = b"page-plots-test-key-0123456789"
IDS = (1, 2, 3)
LINE_ABREAST = {"shape": "line_abreast", "spacing_m": 50}  # as the peers fly: 50 m apart, north-south
FIGURES = ("formation_error_max_m", "formation_error_rms_m", "horizontal_m", "vertical_m", "ratio")
MINIMUMS = ("safe_distance_m", "vertical_separation_m")
# Coloured pixels on a canvas: the chart's lines (its background, grid, axes and text are grey).
COLOURED_PIXELS = """(selector) => {
  const canvas = document.querySelector(selector);
  const data = canvas.getContext("2d").getImageData(0, 0, canvas.width, canvas.height).data;
  let coloured = 0;
  for (let i = 0; i < data.length; i += 4) {
    const r = data[i], g = data[i + 1], b = data[i + 2];
    if (Math.max(r, g, b) - Math.min(r, g, b) > 60) coloured += 1;
  }
  return coloured;
}"""
SYNTHESIZED = """() => {
  gcsPlots.reset();
  const cleared = gcsPlots.series().t.length;
  const frame = (t, alt, age, figures) => ({
    swarm_s: t, unix_s: null, figures,
    aircraft: [{ id: 1, alt_m: alt, last_seen_s: age }, { id: 4, alt_m: 310, last_seen_s: 0.1 }],
  });
  gcsPlots.update(frame(10, 300, 0.1, { horizontal_m: 80, vertical_m: 5, safe_distance_m: 50,
                                        vertical_separation_m: 30, closest_pair: [1, 4], command_id: 3 }));
  gcsPlots.update(frame(10.1, 301, 0.2, null));  // closer than 0.25 s: no sample
  gcsPlots.update(frame(11, null, null, null));  // nulls: gaps
  return { cleared, series: gcsPlots.series() };
}"""


def by_time(frames: list[dict[str, Any]]) -> dict[float, dict[str, Any]]:
    return {f["swarm_s"]: f for f in frames if f.get("type") == "telemetry"}


def check_against_frames(series: dict[str, Any], frames: dict[float, dict[str, Any]]) -> None:
    """Every sample is one received frame's values (the same swarm time), as the frame carries them."""
    assert all(b - a >= 0.25 for a, b in zip(series["t"], series["t"][1:], strict=False)), series["t"]
    for i, t in enumerate(series["t"]):
        frame = frames[t]
        rows = {a["id"]: a for a in frame["aircraft"]}
        for ident in IDS:
            assert series["altitude_m"][str(ident)][i] == rows[ident]["alt_m"], (t, ident)
            assert series["link_age_s"][str(ident)][i] == rows[ident]["last_seen_s"], (t, ident)
        figures = frame["figures"]
        for key in (*FIGURES, *MINIMUMS, "closest_pair", "command_id"):
            assert series[key][i] == figures[key], (t, key)


def test_the_plots_show_what_the_frames_carry(
    tmp_path: Path, page: Page, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_KEY", KEY.decode())
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two, MavlinkPeer(3) as three:
        peers = (one, two, three)
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in peers],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
            telemetry_rate_hz=10.0,
            swarm_bus_port=free_udp_port(),  # on a bus, answered by nobody: a command goes out
        )
        with ServedApp(create_app(settings, token=TOKEN)) as served:
            watch = PageWatch(page)
            received: list[dict[str, Any]] = []

            def on_socket(ws: WebSocket) -> None:
                ws.on("framereceived", lambda payload: received.append(json.loads(payload)))

            page.on("websocket", on_socket)
            page.goto(f"{served.url}/#token={TOKEN}")
            expect(page.locator("#link-status")).to_have_text("telemetry: live")
            expect(page.locator("#plots-panel")).to_have_attribute("open", "")

            def series() -> dict[str, Any]:
                value: dict[str, Any] = page.evaluate("() => gcsPlots.series()")
                return value

            def flying() -> bool:
                s = series()
                last = {i: s["altitude_m"].get(str(i), [None])[-1] for i in IDS}
                return len(s["t"]) >= 8 and all(v is not None for v in last.values())

            wait_until(flying, 15, "samples of every aircraft's altitude")
            early = series()
            assert early["formation_error_max_m"][-1] is None  # nothing flown yet
            assert early["closest_pair"][-1] in ([1, 2], [2, 3])  # 50 m apart, level
            assert early["horizontal_m"][-1] == pytest.approx(50.0, abs=2.0)

            posted = httpx.post(
                f"{served.url}/api/commands/switch", json={"formation": LINE_ABREAST}, headers=AUTH
            )
            assert posted.status_code == 202 and posted.json()["status"] == "sent", posted.text
            command_id = posted.json()["id"]
            wait_until(
                lambda: series()["formation_error_max_m"][-4:].count(None) == 0, 10, "the formation error"
            )
            page.wait_for_timeout(600)  # a few more frames, and their WebSocket events reach us
            shown = series()
            assert shown["command_id"][-1] == command_id
            assert 0.0 <= shown["formation_error_max_m"][-1] < 5.0  # the line they fly
            assert shown["formation_error_rms_m"][-1] <= shown["formation_error_max_m"][-1]
            assert (shown["safe_distance_m"][-1], shown["vertical_separation_m"][-1]) == (50.0, 30.0)
            ages = [v for ident in IDS for v in shown["link_age_s"][str(ident)]]
            assert all(v is not None and 0.0 <= v < 3.0 for v in ages)  # a healthy link, always
            check_against_frames(shown, by_time(received))

            listed = {a["id"]: a for a in httpx.get(f"{served.url}/api/aircraft").json()}
            for ident in IDS:  # the peers fly level: what the API says now, the plots showed last
                assert shown["altitude_m"][str(ident)][-1] == pytest.approx(listed[ident]["alt_m"], abs=1e-6)

            for chart in ("formation", "separation", "altitude", "link"):
                # a line drawn: its pixels grow with the samples (the formation error's began
                # with the command, a second ago), so wait for enough of them, not a fixed count
                wait_until(
                    lambda c=chart: page.evaluate(COLOURED_PIXELS, f"#plot-{c} canvas") > 100,
                    10,
                    f"the {chart} chart drawn",
                )
            altitude_keys = page.locator("#plot-altitude .legend .key")
            expect(altitude_keys).to_have_count(3)
            assert altitude_keys.evaluate_all("(keys) => keys.map((k) => k.dataset.label)") == ["1", "2", "3"]
            expect(page.locator("#plot-separation .legend .key")).to_have_count(4)
            expect(page.locator("#plot-formation figcaption")).to_contain_text(f"command #{command_id}")
            shot = tmp_path / "gcs-live-plots.png"
            page.screenshot(path=str(shot))
            ARTIFACTS.mkdir(exist_ok=True)
            shutil.copy(shot, ARTIFACTS / shot.name)

            page.click("#plots-panel summary")  # folded: the map takes the room
            expect(page.locator("#plot-altitude canvas")).to_be_hidden()
            page.click("#plots-panel summary")
            expect(page.locator("#plot-altitude canvas")).to_be_visible()

            synthesized = page.evaluate(SYNTHESIZED)
            assert synthesized["cleared"] == 0
            s = synthesized["series"]
            assert s["t"][:2] == [10, 11] and s["altitude_m"]["1"][:2] == [300, None]
            assert s["altitude_m"]["4"][:2] == [310, 310] and s["link_age_s"]["1"][:2] == [0.1, None]
            assert s["closest_pair"][:2] == [[1, 4], None] and s["horizontal_m"][:2] == [80, None]
            assert s["formation_error_max_m"][:2] == [None, None]
            page.wait_for_timeout(600)  # live frames after it (later swarm time) go on being added
            assert math.isfinite(series()["t"][-1]) and series()["t"][-1] > 11
    assert watch.errors == []
    assert watch.external == []
