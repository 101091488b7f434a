"""The replay page in real headless Chromium: a `swarm run` folder flown in the test (lockstep,
kinematic airframes, the writer `swarm run` uses) served by the replay app `python -m gcs
--replay` runs, opened at `/#replay=run&token=...`.

Moving the scrubber to an instant puts every aircraft's marker where its tlog (read with
pymavlink, not the replay's reader) has it then, in the ground station's local plane, within
the distance flown in one sample spacing; play advances the instant at the chosen speed; the
Commands panel shows each command's state at the instant (the report's times); the live-only
controls are hidden; the trails and the plots are rebuilt from the timeline. The live page of a
ground station lists its recorded flights. No console errors, no request off 127.0.0.1. A
screenshot goes to artifacts/gcs-replay.png (git-ignored).
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from gcs_support import ORIGIN_LAT, ORIGIN_LON, MavlinkPeer, ServedApp, wait_until
from playwright.sync_api import Page, expect
from replay_support import RUN_SCENARIO, make_run_folder, position_at, tlog_positions
from test_gcs_page import ARTIFACTS, PageWatch, page

from gcs.app import create_app
from gcs.replay_app import create_replay_app
from gcs.replay_sources import RunFolder
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from gcs.telemetry import local_xy_m

__all__ = ["page"]  # the browser fixture, shared with test_gcs_page

TOKEN = "page-replay-token"
# How far a marker may be from the tlog's position: the lockstep vehicles send their position at
# 5 Hz and the page interpolates between samples, so within what is flown in one position period
# (30 m/s, no wind), and 2 m; far less than the 15 m flown in one sample spacing.
TOLERANCE_M = 30.0 * 0.2 + 2.0


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("replay-page") / "out"
    return out, make_run_folder(out)


@pytest.fixture
def served(run_folder: tuple[Path, dict[str, Any]]) -> Iterator[ServedApp]:
    with ServedApp(create_replay_app(RunFolder(run_folder[0]), TOKEN)) as served:
        yield served


def markers(page: Page) -> dict[int, tuple[float, float, str]]:
    """Every aircraft marker drawn: id -> (x, y, its heading rotation)."""
    drawn: list[list[Any]] = page.evaluate(
        """() => [...document.querySelectorAll('.leaflet-marker-pane .aircraft')].map((n) => [
            Number(n.dataset.id), Number(n.dataset.x), Number(n.dataset.y),
            n.firstElementChild.style.transform])"""
    )
    return {int(i): (x, y, turn) for i, x, y, turn in drawn}


def scrub_to(page: Page, t_s: float) -> None:
    """Move the scrubber as a user does (its value, then its input event)."""
    page.locator("#replay-scrubber").fill(str(t_s))
    expect(page.locator("#replay-time")).to_contain_text(f"t {t_s:.1f} s")


def status_of(page: Page, command_id: int) -> str | None:
    return page.locator(f'#commands-table tbody tr[data-id="{command_id}"]').get_attribute("data-status")


def test_the_scrubber_shows_the_flight_as_its_tlogs_have_it(
    page: Page, served: ServedApp, run_folder: tuple[Path, dict[str, Any]]
) -> None:
    out, report = run_folder
    epoch = report["epoch_unix_s"]
    first, second = report["commands"]
    watch = PageWatch(page)
    page.goto(f"{served.url}/#replay=run&token={TOKEN}")
    expect(page.locator("#link-status")).to_have_text("replay: replay-test")
    expect(page.locator("#formation-form")).to_be_hidden()
    expect(page.locator("#send-rtl")).to_be_hidden()
    assert page.evaluate("() => gcsMap.replay") is True
    tracks = {i: tlog_positions(out / "tlogs" / f"aircraft-{i}.tlog") for i in (1, 2, 3, 4)}
    origin = Origin(**RUN_SCENARIO["origin"])
    assert page.evaluate("() => gcsReplay.timeline.dt_s") == 0.5
    # during the first switch, the second still queued behind it; then between the two; then after
    for t_s in (first["started_at_s"] + 40.3, (first["completed_at_s"] + second["started_at_s"]) / 2, 211.7):
        scrub_to(page, t_s)
        drawn = wait_until(lambda: len(m := markers(page)) == 4 and m, 5, "four markers")
        for ident, (x, y, turn) in drawn.items():
            lat, lon, alt = position_at(tracks[ident], epoch + t_s)
            want_x, want_y = local_xy_m(lat, lon, alt, origin)
            off = ((x - want_x) ** 2 + (y - want_y) ** 2) ** 0.5
            assert off <= TOLERANCE_M, (t_s, ident, (x, y), (want_x, want_y))
            assert turn.startswith("rotate(")
        expect(page.locator("#replay-scrubber")).to_have_value(f"{t_s}")
        assert page.locator("#aircraft-table tbody tr").count() == 4
        assert page.locator(".leaflet-overlay-pane path.trail").count() == 4
    # the Commands panel as it stood: start 1, the switches 2 and 3 (the report's times)
    scrub_to(page, first["started_at_s"] + 40.3)
    assert (status_of(page, 1), status_of(page, 2), status_of(page, 3)) == (
        "executing",
        "executing",
        "queued",
    )
    expect(page.locator('#commands-table tr[data-id="3"] .detail')).to_have_text("queued behind #2")
    scrub_to(page, (first["completed_at_s"] + second["started_at_s"]) / 2)
    assert (status_of(page, 2), status_of(page, 3)) == ("done", "queued")
    scrub_to(page, 211.7)
    assert (status_of(page, 1), status_of(page, 2), status_of(page, 3)) == ("done", "done", "done")
    expect(page.locator("button.cancel")).to_have_count(0)
    # the plots rebuilt from the timeline: samples up to the instant, the instant last
    plotted = page.evaluate("() => gcsPlots.series().t")
    assert plotted and plotted[-1] == pytest.approx(211.7) and plotted[0] < 211.7 - 100.0
    # play at 10x: the instant moves ten seconds a second
    scrub_to(page, 20.0)
    page.locator("#replay-speed").select_option("10")
    started = page.evaluate("() => [gcsReplay.t, performance.now()]")
    page.locator("#replay-play").click()
    page.wait_for_timeout(1500)
    page.locator("#replay-play").click()  # pause
    ended = page.evaluate("() => [gcsReplay.t, performance.now(), gcsReplay.playing]")
    assert ended[2] is False
    rate = (ended[0] - started[0]) / ((ended[1] - started[1]) / 1000.0)
    assert 7.0 < rate <= 10.5, rate
    shown = page.evaluate("() => gcsReplay.t")
    expect(page.locator("#replay-time")).to_contain_text(f"t {shown:.1f} s")
    page.wait_for_timeout(300)
    assert page.evaluate("() => gcsReplay.t") == shown  # paused: it stays
    scrub_to(page, 150.0)
    page.wait_for_timeout(400)  # the plots redraw at most every 300 ms
    page.screenshot(path=str(out.parent / "replay.png"))
    ARTIFACTS.mkdir(exist_ok=True)
    shutil.copy(out.parent / "replay.png", ARTIFACTS / "gcs-replay.png")
    assert watch.errors == [] and watch.external == []
    assert f"{served.url}/static/replay.js" in watch.loaded


def test_without_the_token_the_page_asks_for_it(page: Page, served: ServedApp) -> None:
    watch = PageWatch(page)
    page.goto(f"{served.url}/")  # a replay server's page replays its run without the fragment
    expect(page.locator("#link-status")).to_have_text("replay: the token is needed")
    page.locator("#token").fill(TOKEN)
    page.locator("#token").dispatch_event("change")
    expect(page.locator("#link-status")).to_have_text("replay: replay-test")
    expect(page.locator("#replay-flights li a")).to_have_count(1)
    expect(page.locator("#replay-live")).to_have_count(0)  # nothing live to go back to
    assert watch.errors == [] and watch.external == []


RECORDED = """
name: page-replay-recorded
origin: {lat: 47.0, lon: 8.0, alt_m: 0}
aircraft: {count: 2, launch: {point: [0, 0], interval_s: 5, heading_deg: 90}}
timeline:
  - {command: assemble, point: [0, 2000], formation: {shape: inverted_v, spacing_m: 100}}
"""


def test_the_live_page_lists_its_recorded_flights_and_replays_one(page: Page, tmp_path: Path) -> None:
    auth = {"Authorization": f"Bearer {TOKEN}"}
    with MavlinkPeer(1) as one, MavlinkPeer(2) as two:
        settings = GcsSettings(
            data_dir=tmp_path / "data",
            aircraft=[AircraftEndpoint(id=p.aircraft_id, port=p.port) for p in (one, two)],
            origin=Origin(lat=ORIGIN_LAT, lon=ORIGIN_LON),
        )
        with ServedApp(create_app(settings, token=TOKEN)) as served:
            created = httpx.post(
                f"{served.url}/api/scenarios", content=RECORDED, headers={**auth, "Content-Type": "text/yaml"}
            )
            started = httpx.post(f"{served.url}/api/scenarios/{created.json()['id']}/start", headers=auth)
            flight = f"start-{started.json()['command_id']}"
            page.wait_for_timeout(3000)  # three seconds of flight recorded
            watch = PageWatch(page)
            page.goto(f"{served.url}/#token={TOKEN}")
            expect(page.locator("#link-status")).to_have_text("telemetry: live")
            link = page.locator(f'#replay-flights a[data-flight="{flight}"]')
            expect(link).to_have_text("page-replay-recorded")
            link.click()
            expect(page.locator("#link-status")).to_have_text("replay: page-replay-recorded")
            assert f"replay={flight}" in page.evaluate("() => location.hash")
            assert page.evaluate("() => gcsMap.replay") is True
            end = page.evaluate("() => gcsReplay.timeline.duration_s")
            assert end > 2.5
            scrub_to(page, round(end - 0.5, 1))
            drawn = wait_until(lambda: len(m := markers(page)) == 2 and m, 5, "both markers")
            for ident, (x, y, _) in drawn.items():  # the TEST PEERs fly east, 500 + 50 * id m north
                assert x > 1000.0 and y == pytest.approx(500.0 + 50.0 * ident, abs=3.0)
            start_row = page.locator(f'#commands-table tr[data-id="{started.json()["command_id"]}"]')
            expect(start_row).to_have_attribute("data-status", "executing")
            page.locator("#replay-live").click()
            expect(page.locator("#link-status")).to_have_text("telemetry: live")
            expect(page.locator("#replay-bar")).to_have_count(0)
    assert watch.errors == [] and watch.external == []
