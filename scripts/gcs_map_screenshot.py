"""Screenshot of the live map for docs/gcs.md: `.venv/bin/python scripts/gcs_map_screenshot.py`.

Serves the ground station on a free loopback port with three TEST PEER aircraft (tests/gcs_support:
real MAVLink over TCP, flying east), starts a scenario with an obstacle field and a geofence (no
swarm bus: its timeline just waits), opens the page in headless Chromium, lets the trails grow,
opens the layers control and one aircraft's tooltip, and writes docs/gcs-map.png (or --out).
Nothing leaves the machine: no basemap, Leaflet from the ground station.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from contextlib import ExitStack
from pathlib import Path

import httpx
from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "screenshot-token"
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SCENARIO = """
name: map-screenshot
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft: {count: 3, speed_mps: 40, turn_radius_m: 300, max_turn_deg: 90, altitude_m: 300,
           launch: {point: [0, 0], interval_s: 5, heading_deg: 90}}
geofence: {polygon: [[-400, -300], [4200, -300], [4200, 1800], [-400, 1800]], max_alt_m: 1000}
timeline:
  - {command: avoid, area: {center: [2600, 700], length_m: 1600, width_m: 1200},
     obstacles: [{center: [2300, 850], radius_m: 150}, {center: [2900, 550], radius_m: 200}],
     reform: {shape: v, spacing_m: 100}}
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "gcs-map.png")
    parser.add_argument("--seconds", type=float, default=15.0, help="flight time before the shot")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp

    from gcs.app import create_app
    from gcs.settings import AircraftEndpoint, GcsSettings, Origin

    with ExitStack() as stack:
        data = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        peers = [stack.enter_context(MavlinkPeer(i, speed_mps=40.0)) for i in range(1, 4)]
        settings = GcsSettings(
            data_dir=data / "gcs",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in peers],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
        )
        served = stack.enter_context(ServedApp(create_app(settings, token=TOKEN)))
        created = httpx.post(
            f"{served.url}/api/scenarios", content=SCENARIO, headers={**AUTH, "Content-Type": "text/yaml"}
        )
        created.raise_for_status()
        httpx.post(
            f"{served.url}/api/scenarios/{created.json()['id']}/start", headers=AUTH
        ).raise_for_status()
        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(
            executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.route("**/*", lambda r: r.continue_() if "//127.0.0.1:" in r.request.url else r.abort())
        page.goto(f"{served.url}/#token={TOKEN}")
        page.locator('.leaflet-marker-pane .aircraft[data-id="3"]').wait_for(timeout=10_000)
        page.wait_for_timeout(args.seconds * 1000)
        page.hover(".leaflet-control-layers")
        page.evaluate(
            "() => gcsMap.layers.aircraft.getLayers().find((m) => m.aircraft.id === 2).openTooltip()"
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.out))
        browser.close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
