"""The live map in real headless Chromium (Debian's /usr/bin/chromium via playwright).

The page loads from the served app, shows the TEST PEER aircraft (test_gcs_support) moving,
and its buttons send a formation switch and an obstacle field that the API records. A
screenshot goes to the test's tmp dir and to artifacts/ (git-ignored).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, sync_playwright
from test_gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, wait_until

from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings, Origin

CHROMIUM = Path("/usr/bin/chromium")
TOKEN = "page-test-token"
ARTIFACTS = Path(__file__).resolve().parents[1] / "artifacts"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip

# Skipped on a developer machine without chromium; in CI (.ci/run installs it) a missing browser fails.
pytestmark = pytest.mark.skipif(
    not CHROMIUM.exists() and not os.environ.get("CI"),
    reason="needs Debian's chromium (apt-get install chromium)",
)


@pytest.fixture
def page(tmp_path: Path) -> Iterator[Page]:
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as pw:
        context = pw.chromium.launch_persistent_context(
            profile, executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, headless=True,
            viewport={"width": 1400, "height": 900},
        )  # fmt: skip
        try:
            yield context.new_page()
        finally:
            context.close()


def test_live_map_shows_motion_and_sends_commands(tmp_path: Path, page: Page) -> None:
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two:
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in (one, two)],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
            telemetry_rate_hz=10.0,
        )
        with ServedApp(create_app(settings, token=TOKEN)) as served:
            errors: list[str] = []
            page.on("pageerror", lambda exc: errors.append(str(exc)))
            page.goto(f"{served.url}/#token={TOKEN}")
            marker = page.locator('#aircraft g.aircraft[data-id="1"]')
            marker.wait_for(timeout=10_000)
            first_x = float(marker.get_attribute("data-x") or "nan")
            wait_until(
                lambda: float(marker.get_attribute("data-x") or "nan") > first_x + 5, 10, "the marker to move"
            )
            assert page.locator('#aircraft g.aircraft[data-id="2"]').count() == 1
            trail = page.locator("#trails polyline").first.get_attribute("points") or ""
            assert len(trail.split()) >= 2  # the track flown so far
            assert page.locator("#aircraft-table tbody tr").count() == 2
            assert page.locator("#link-status").inner_text() == "telemetry: live"
            assert "GUIDED" in page.locator('#aircraft-table tr[data-id="1"]').inner_text()

            page.select_option("#shape", "column")
            page.fill("#spacing", "120")
            page.click("#send-formation")
            status = page.locator("#command-status")
            wait_until(lambda: "formation command" in status.inner_text(), 10, "the formation reply")
            formation_id = int(status.get_attribute("data-command-id") or "0")
            recorded = httpx.get(f"{served.url}/api/commands/{formation_id}").json()
            assert recorded["kind"] == "formation"
            assert recorded["body"]["formation"]["shape"] == "column"
            assert recorded["body"]["formation"]["spacing_m"] == 120.0

            page.fill("#obstacles", "3000,7000,500\n5000,4000,800")
            page.click("#send-avoid")
            wait_until(lambda: "avoid command" in status.inner_text(), 10, "the avoid reply")
            avoid = httpx.get(f"{served.url}/api/commands/{status.get_attribute('data-command-id')}").json()
            assert avoid["body"]["obstacles"][1] == {"center": [5000.0, 4000.0], "radius_m": 800.0}
            page.locator("#overlay circle.obstacle").nth(1).wait_for(timeout=5_000)
            assert page.locator("#overlay rect.area").count() == 1

            page.fill("#token", "wrong")
            page.click("#send-formation")
            wait_until(lambda: "refused (401)" in status.inner_text(), 10, "the 401 shown")
            shot = tmp_path / "gcs-live-map.png"
            page.screenshot(path=str(shot))
            assert errors == []
    assert shot.stat().st_size > 10_000
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copy(shot, ARTIFACTS / "gcs-live-map.png")
