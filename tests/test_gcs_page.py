"""The live map in real headless Chromium (Debian's /usr/bin/chromium via playwright).

The page loads from the served app, Leaflet included (every request off 127.0.0.1 is aborted
and must not have been tried), shows the TEST PEER aircraft (gcs_support) moving, zooms and
pans (the view the user chose sticks across frames), the layers control hides the trails,
and its buttons send a formation switch and an obstacle field that the API records. Its
Commands panel lists every command with its state: without a bus a posted command fails at
once ("not delivered"); a started scenario's timeline stays queued (it waits for the swarm to
be heard), so the page's Cancel button cancels an entry through the real DELETE route. A
screenshot goes to the test's tmp dir and to artifacts/ (git-ignored). With a tile URL the map
is Web Mercator around the origin (tiles answered by the test). No console errors anywhere.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, wait_until
from playwright.sync_api import ConsoleMessage, Locator, Page, Response, Route, expect, sync_playwright

from gcs.api.routes.page import LEAFLET_DIR
from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from vehicle.control import Control

CHROMIUM = Path("/usr/bin/chromium")
TOKEN = "page-test-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# Its timeline (network faults first, then three entries) waits for the swarm on the bus: queued.
WAITING_SCENARIO = """
name: page-test
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft: {count: 2, speed_mps: 30, turn_radius_m: 300, max_turn_deg: 90, altitude_m: 300,
           launch: {point: [0, 0], interval_s: 5, heading_deg: 90}}
network: {topology: full, loss: 0.05, delay_ms: 0}
geofence: {polygon: [[-2000, -2000], [14000, -2000], [14000, 12000], [-2000, 12000]], max_alt_m: 1000}
timeline:
  - {command: assemble, point: [0, 2000], formation: {shape: inverted_v, spacing_m: 100, half_angle_deg: 45}}
  - {command: avoid, area: {center: [7000, 5000], length_m: 10000, width_m: 10000},
     obstacles: [{center: [3000, 7000], radius_m: 500}, {center: [5000, 4000], radius_m: 800}],
     reform: {shape: v, spacing_m: 100}}
  - {command: switch, formation: {shape: column, spacing_m: 120}}
"""

# A frame as strict JSON carries it when every number is non-finite or missing (null).
NULL_FRAME = """() => render({
  type: "telemetry", seq: 0, unix_s: null, origin: null, commands: null,
  overlay: {area: {center: [null, 0], length_m: 10, width_m: null},
            obstacles: [null, {center: [1, 2], radius_m: null}],
            geofence: {polygon: [[0, 0], [null, 1]], circle: null}},
  aircraft: [{id: 1, x_m: null, y_m: 5, heading_deg: null, link: null, mode: null, control: null},
             {id: 9, x_m: 10, y_m: 20, heading_deg: null, alt_m: null, armed: null, link: null}],
})"""

# Skipped on a developer machine without chromium; in CI (.ci/run installs it) a missing browser fails.
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists() and not os.environ.get("CI"),
    reason="needs Debian's chromium (apt-get install chromium)",
)


@pytest.fixture
def page(tmp_path: Path) -> Iterator[Page]:
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            args=CHROMIUM_ARGS,
            headless=True,
            viewport={"width": 1400, "height": 900},
        )
        try:
            yield context.new_page()
        finally:
            context.close()


def refused_by_api(url: str) -> bool:
    """An API answer of 4xx/5xx: the test provokes some (401, 504); the page shows them itself."""
    return urlsplit(url).path.startswith("/api/")


class PageWatch:
    """What the page must not do: a page or console error, a failed response for one of its
    assets, or any request off 127.0.0.1 (aborted, and recorded). `loaded` lists the answered URLs.
    The browser's own console line for a refused API call is not the page's error."""

    def __init__(self, page: Page) -> None:
        self.errors: list[str] = []
        self.external: list[str] = []
        self.loaded: list[str] = []
        page.on("pageerror", lambda exc: self.errors.append(f"page error: {exc}"))
        page.on("console", self._console)
        page.on("response", self._response)
        page.route("**/*", self._route)

    def _route(self, route: Route) -> None:
        if urlsplit(route.request.url).hostname == "127.0.0.1":
            route.continue_()
        else:
            self.external.append(route.request.url)
            route.abort()

    def _console(self, message: ConsoleMessage) -> None:
        failed_call = message.text.startswith("Failed to load resource") and refused_by_api(
            message.location.get("url", "")
        )
        if message.type == "error" and not failed_call:
            self.errors.append(f"console: {message.text}")

    def _response(self, response: Response) -> None:
        if response.status >= 400 and not refused_by_api(response.url):
            self.errors.append(f"{response.status} {response.url}")
        else:
            self.loaded.append(response.url)


def map_view(page: Page) -> dict[str, float]:
    """The map's zoom and centre (x east, y north: Leaflet's lng and lat in the local plane)."""
    view: dict[str, float] = page.evaluate(
        "() => ({ zoom: gcsMap.map.getZoom(), x: gcsMap.map.getCenter().lng, y: gcsMap.map.getCenter().lat })"
    )
    return view


def after_map_event(page: Page, event: str, action: Callable[[], Any]) -> dict[str, float]:
    """Do `action` (a real click or drag) and wait for the map's `event` (its animation ended)."""
    page.evaluate(
        "(event) => { window.mapEvent = new Promise((done) => gcsMap.map.once(event, done)); }", event
    )
    action()
    page.evaluate("() => window.mapEvent.then(() => true)")
    return map_view(page)


def drag(page: Page, dx: float, dy: float) -> None:
    """Drag the map by (dx, dy) pixels from a point off the swarm (the lower left of the map)."""
    box = page.locator("#map").bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] * 0.25, box["y"] + box["height"] * 0.8
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + dx, y + dy, steps=10)
    page.mouse.up()


def check_zoom_pan_and_layers(page: Page) -> None:
    """Zoom in and out, drag, fit, hide and show the trails: each changes what it should, and the
    user's view is not refitted by later frames."""
    fitted = map_view(page)
    zoomed = after_map_event(page, "zoomend", lambda: page.click(".leaflet-control-zoom-in"))
    assert zoomed["zoom"] == fitted["zoom"] + 1
    unzoomed = after_map_event(page, "zoomend", lambda: page.click(".leaflet-control-zoom-out"))
    assert unzoomed["zoom"] == fitted["zoom"]
    dragged = after_map_event(page, "moveend", lambda: drag(page, 200, -120))
    # the content follows the mouse right and up: the centre moves west and south
    assert dragged["x"] < unzoomed["x"] and dragged["y"] < unzoomed["y"], (unzoomed, dragged)
    page.wait_for_timeout(1500)  # a dozen frames: none refits the view
    assert map_view(page) == dragged
    page.click("#fit-view")
    shown = "(m) => gcsMap.map.getBounds().contains(m.getLatLng())"
    assert page.evaluate(f"() => gcsMap.layers.aircraft.getLayers().every({shown})")
    assert map_view(page) != dragged

    trails = page.locator(".leaflet-overlay-pane path.trail")
    expect(trails).to_have_count(2)
    page.hover(".leaflet-control-layers")
    toggle = page.locator(".leaflet-control-layers").get_by_label("trails", exact=True)
    toggle.uncheck()
    expect(trails).to_have_count(0)
    assert page.evaluate("() => gcsMap.map.hasLayer(gcsMap.layers.trails)") is False
    toggle.check()
    expect(trails).to_have_count(2)
    page.mouse.move(5, 5)  # off the control, which folds up again


def command_row(page: Page, command_id: int) -> Locator:
    return page.locator(f'#commands-table tbody tr[data-id="{command_id}"]')


def expect_row(page: Page, command_id: int, status: str, detail: str) -> Locator:
    """The panel's row shows the command's state and what it waits for (or why it ended)."""
    row = command_row(page, command_id)
    expect(row).to_have_attribute("data-status", status)
    expect(row.locator(".state")).to_have_text(status)
    expect(row.locator(".detail")).to_contain_text(detail)
    expect(row.locator("button.cancel")).to_have_count(1 if status == "queued" else 0)
    return row


def start_waiting_scenario(url: str) -> dict[str, int]:
    """Upload and start WAITING_SCENARIO; its command ids by kind (start, faults, assemble, ...)."""
    created = httpx.post(
        f"{url}/api/scenarios", content=WAITING_SCENARIO, headers={**AUTH, "Content-Type": "text/yaml"}
    )
    assert created.status_code == 201, created.text
    scenario_id = created.json()["id"]
    assert httpx.post(f"{url}/api/scenarios/{scenario_id}/start", headers=AUTH).status_code == 202
    listed = httpx.get(f"{url}/api/commands").json()
    return {c["kind"]: c["id"] for c in listed if c["scenario_id"] == scenario_id}


def test_live_map_shows_motion_and_sends_commands(tmp_path: Path, page: Page) -> None:
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two:
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in (one, two)],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
            telemetry_rate_hz=10.0,
        )
        app = create_app(settings, token=TOKEN)
        with ServedApp(app) as served:
            watch = PageWatch(page)
            page.goto(f"{served.url}/#token={TOKEN}")
            marker = page.locator('.leaflet-marker-pane .aircraft[data-id="1"]')
            marker.wait_for(timeout=10_000)
            assert page.evaluate("() => L.version").startswith("1.9.")
            for asset in ("leaflet.js", "leaflet.css"):
                assert f"{served.url}/static/leaflet/{asset}" in watch.loaded
            first_x = float(marker.get_attribute("data-x") or "nan")
            first_box = marker.bounding_box()
            wait_until(
                lambda: float(marker.get_attribute("data-x") or "nan") > first_x + 5, 10, "the marker to move"
            )
            moved_box = marker.bounding_box()  # flying east: to the right on the screen
            assert first_box is not None and moved_box is not None and moved_box["x"] > first_box["x"]
            assert page.locator('.leaflet-marker-pane .aircraft[data-id="2"]').count() == 1
            tooltip = page.evaluate(
                "() => gcsMap.layers.aircraft.getLayers().find((m) => m.aircraft.id === 1).getTooltip()"
                ".getContent().textContent"
            )
            assert tooltip.startswith("aircraft 1 · GUIDED · control –"), tooltip
            trail = page.locator(".leaflet-overlay-pane path.trail").first
            wait_until(  # the track flown so far: a point every 0.2 s, a path of two or more
                lambda: "L" in (trail.get_attribute("d") or ""), 5, "a trail of two points"
            )
            check_zoom_pan_and_layers(page)
            assert page.locator("#aircraft-table tbody tr").count() == 2
            assert page.locator("#link-status").inner_text() == "telemetry: live"
            assert "GUIDED" in page.locator('#aircraft-table tr[data-id="1"]').inner_text()

            page.select_option("#shape", "column")
            page.fill("#spacing", "120")
            page.click("#send-formation")
            status = page.locator("#command-status")
            wait_until(lambda: "switch command" in status.inner_text(), 10, "the switch reply")
            formation_id = int(status.get_attribute("data-command-id") or "0")
            recorded = httpx.get(f"{served.url}/api/commands/{formation_id}").json()
            assert recorded["kind"] == "switch"
            assert recorded["body"]["formation"]["shape"] == "column"
            assert recorded["body"]["formation"]["spacing_m"] == 120.0

            page.fill("#obstacles", "3000,7000,500\n5000,4000,800")
            page.click("#send-avoid")
            wait_until(lambda: "avoid command" in status.inner_text(), 10, "the avoid reply")
            avoid = httpx.get(f"{served.url}/api/commands/{status.get_attribute('data-command-id')}").json()
            assert avoid["body"]["obstacles"][1] == {"center": [5000.0, 4000.0], "radius_m": 800.0}
            # drawn (off the view the user chose: Leaflet gives a path out of sight no outline)
            page.locator(".leaflet-overlay-pane path.obstacle").nth(1).wait_for(
                state="attached", timeout=5_000
            )
            assert page.locator(".leaflet-overlay-pane path.area").count() == 1

            # the panel: without a bus both failed at once, with the reason
            expect_row(page, formation_id, "failed", "not delivered: the ground station has no swarm bus")
            ids = start_waiting_scenario(served.url)
            expect(page.locator(".leaflet-overlay-pane path.geofence")).to_have_count(1)  # the scenario's
            expect_row(page, ids["start"], "executing", "")
            expect_row(page, ids["faults"], "queued", "next in queue")
            expect_row(page, ids["assemble"], "queued", f"queued behind #{ids['faults']}")
            expect_row(page, ids["switch"], "queued", f"queued behind #{ids['avoid']}")
            expect(command_row(page, ids["switch"]).locator(".kind")).to_have_text("switch")

            page.click("#send-formation")  # queued behind the whole timeline
            wait_until(lambda: f"behind #{ids['switch']}" in status.inner_text(), 10, "a queued reply")
            queued_id = int(status.get_attribute("data-command-id") or "0")
            expect_row(page, queued_id, "queued", f"queued behind #{ids['switch']}")
            page.check("#formation-preempt")  # ahead of the queue, sent at once, so not delivered
            page.click("#send-formation")
            wait_until(lambda: "failed" in status.inner_text(), 10, "the preempting reply")
            preempt_id = int(status.get_attribute("data-command-id") or "0")
            expect_row(page, preempt_id, "failed", "not delivered")
            page.uncheck("#formation-preempt")

            command_row(page, ids["switch"]).locator("button.cancel").click()
            wait_until(lambda: f"command {ids['switch']}: cancelled" in status.inner_text(), 10, "cancelled")
            cancelled = httpx.get(f"{served.url}/api/commands/{ids['switch']}").json()
            assert (cancelled["status"], cancelled["reason"]) == ("cancelled", "cancelled")
            expect_row(page, ids["switch"], "cancelled", "cancelled")
            expect_row(page, queued_id, "queued", f"queued behind #{ids['avoid']}")  # moved up
            listed = httpx.get(f"{served.url}/api/commands").json()
            rows = page.locator("#commands-table tbody tr")
            expect(rows).to_have_count(len(listed))  # newest first, as GET /api/commands lists them
            assert [int(r.get_attribute("data-id") or "0") for r in rows.all()] == [c["id"] for c in listed]
            assert [r.get_attribute("data-status") for r in rows.all()] == [c["status"] for c in listed]

            page.fill("#token", "wrong")
            command_row(page, queued_id).locator("button.cancel").click()
            wait_until(lambda: "refused (401)" in status.inner_text(), 10, "the cancel's 401 shown")
            assert httpx.get(f"{served.url}/api/commands/{queued_id}").json()["status"] == "queued"
            page.click("#send-formation")
            wait_until(lambda: "switch refused (401)" in status.inner_text(), 10, "the 401 shown")
            # a console took aircraft 2, as its vehicle would say: shown, with a release button
            app.state.gcs.fleet.aircraft[2].state.control = Control.CONSOLE
            row = page.locator('#aircraft-table tr[data-id="2"]')
            wait_until(lambda: "console" in row.inner_text(), 10, "aircraft 2 shown under the console")
            expect(page.locator('.leaflet-marker-pane .aircraft[data-id="2"]')).to_have_attribute(
                "data-control", "console"
            )
            page.fill("#token", TOKEN)
            row.locator("button.release").click()  # the stand-in answers no command: 504 after the tries
            wait_until(
                lambda: "release of aircraft 2 refused (504)" in status.inner_text(), 15, "the release"
            )
            page.click("#send-rtl")
            wait_until(lambda: "rtl command" in status.inner_text(), 10, "the rtl reply")
            rtl_id = int(status.get_attribute("data-command-id") or "0")
            assert httpx.get(f"{served.url}/api/commands/{rtl_id}").json()["kind"] == "rtl"
            assert httpx.get(f"{served.url}/api/commands/{queued_id}").json()["status"] == "cancelled"
            command_row(page, queued_id).scroll_into_view_if_needed()
            shot = tmp_path / "gcs-live-map.png"
            page.screenshot(path=str(shot))
            assert watch.errors == []
            assert watch.external == []
    assert shot.stat().st_size > 10_000
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copy(shot, ARTIFACTS / "gcs-live-map.png")


def test_live_map_on_a_basemap(tmp_path: Path, page: Page) -> None:
    """With a tile URL the map is Web Mercator around the origin: the tiles come from that URL
    (answered here, so nothing leaves the machine) and the marker sits at the aircraft's lat/lon."""
    with MavlinkPeer(1) as one:
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=1, port=one.port)],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
            tile_url="/tiles/{z}/{x}/{y}.png",
        )
        with ServedApp(create_app(settings, token=TOKEN)) as served:
            watch = PageWatch(page)
            tiles: list[str] = []
            tile = (LEAFLET_DIR / "images" / "layers.png").read_bytes()  # any PNG will do

            def answer_tile(route: Route) -> None:
                tiles.append(route.request.url)
                route.fulfill(body=tile, content_type="image/png")

            page.route("**/tiles/**", answer_tile)  # the later route is asked first
            page.goto(f"{served.url}/#token={TOKEN}")
            page.locator('.leaflet-marker-pane .aircraft[data-id="1"]').wait_for(timeout=10_000)
            assert page.evaluate("() => gcsMap.map.options.crs.code") == "EPSG:3857"
            expect(page.locator(".leaflet-tile-pane img.leaflet-tile-loaded").first).to_be_visible()
            assert tiles and all(t.startswith(f"{served.url}/tiles/") for t in tiles)
            where = page.evaluate(
                "() => { const m = gcsMap.layers.aircraft.getLayers()[0]; const p = m.getLatLng();"
                " return [p.lat, p.lng, m.aircraft.lat, m.aircraft.lon]; }"
            )
            north_m = (where[0] - where[2]) * 111_132.0
            east_m = (where[1] - where[3]) * 111_132.0 * math.cos(math.radians(ORIGIN_LAT))
            assert math.hypot(north_m, east_m) < 1.0, where  # local metres back to lat/lon
            expect(
                page.locator(".leaflet-control-layers").get_by_label("basemap", exact=True)
            ).to_be_checked()
            page.evaluate(NULL_FRAME)  # null where a frame's numbers were not finite: drawn without an error
            page.wait_for_timeout(300)  # and the live frames after it
            assert watch.errors == []
            assert watch.external == []
