"""Screenshot of a replay for docs/gcs.md: `.venv/bin/python scripts/gcs_replay_screenshot.py`.

Flies six aircraft through a formation switch and an obstacle field in the lockstep runtime
(kinematic airframes, a few seconds), writes the run folder as `swarm run` does, serves it as
`python -m gcs --replay` does (on a free loopback port), opens the replay in headless Chromium,
scrubs to the swarm between the obstacles, opens one aircraft's tooltip and writes docs/gcs-replay.png
(or --out). Nothing leaves the machine.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from contextlib import ExitStack
from pathlib import Path

from playwright.sync_api import sync_playwright

ROOT = Path(__file__).resolve().parents[1]
TOKEN = "screenshot-token"
SCENARIO = {
    "name": "replay-screenshot",
    "origin": {"lat": 47.0, "lon": 8.0, "alt_m": 0.0},
    "aircraft": {
        "count": 6,
        "initial": {"positions": [[0, y] for y in range(0, 900, 150)], "heading_deg": 90.0},
    },
    "geofence": {
        "polygon": [[-1500, -3000], [16000, -3000], [16000, 4000], [-1500, 4000]],
        "max_alt_m": 1000,
    },
    "timeline": [
        {"command": "switch", "formation": {"shape": "v", "spacing_m": 100}},
        {
            "command": "avoid",
            "area": {"center": [5200, 400], "length_m": 3000, "width_m": 2400},
            "obstacles": [{"center": [4800, 600], "radius_m": 180}, {"center": [5600, 150], "radius_m": 220}],
            "reform": {"shape": "v", "spacing_m": 100},
        },
    ],
}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "gcs-replay.png")
    parser.add_argument(
        "--at", type=float, default=200.0, help="scenario seconds shown (the swarm between the obstacles)"
    )
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT / "tests"))
    from gcs_support import ServedApp

    from gcs.replay_app import create_replay_app
    from gcs.replay_sources import RunFolder
    from station.scenario import parse_scenario
    from swarm.lockstep import LockstepRun, RunOptions
    from swarm.report import build_report, write_run_folder

    with ExitStack() as stack:
        folder = Path(stack.enter_context(tempfile.TemporaryDirectory())) / "run"
        folder.mkdir()
        scenario = parse_scenario(SCENARIO)
        began = time.perf_counter()
        run = LockstepRun(scenario, RunOptions(airframe="kinematic", hold_s=20.0, out_dir=folder))
        run.run()
        report = build_report(run, scenario.name, time.perf_counter() - began)
        write_run_folder(run, report, folder)
        at = args.at
        served = stack.enter_context(ServedApp(create_replay_app(RunFolder(folder), TOKEN)))
        pw = stack.enter_context(sync_playwright())
        browser = pw.chromium.launch(
            executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-gpu"]
        )
        page = browser.new_page(viewport={"width": 1400, "height": 900})
        page.route("**/*", lambda r: r.continue_() if "//127.0.0.1:" in r.request.url else r.abort())
        page.goto(f"{served.url}/#replay=run&token={TOKEN}")
        page.wait_for_function("() => window.gcsReplay && gcsReplay.timeline", timeout=30_000)
        page.locator("#replay-scrubber").fill(f"{at:.1f}")
        page.locator("#replay-speed").select_option("10")
        page.click("#fit-view")  # the swarm and the obstacles, closer than the whole flight
        page.evaluate(
            "() => gcsMap.layers.aircraft.getLayers().find((m) => m.aircraft.id === 3).openTooltip()"
        )
        page.wait_for_timeout(800)  # the plots redraw
        args.out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(args.out))
        browser.close()
    print(f"wrote {args.out} (t = {at:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
