"""The figures the ground station's plots show, on a fake swarm clock: no sockets, no loop.

The runner measures each tick from the fleet's telemetry (`gcs.runner.live_figures`): the
closest pair among every airborne member against the separation minimums it holds, the
formation error among the aircraft the flight in effect was sent to and the swarm controls,
against that flight's formation; the telemetry frame carries them as `figures`.
"""

from __future__ import annotations

import asyncio
import json
import math
from pathlib import Path

import numpy as np
import pytest
from test_gcs_runner import RecordingSink

from companion.net.commands import Formation, Switch
from gcs.api.routes.telemetry import build_frame, strict_json
from gcs.fanout import FanOut
from gcs.fleet import Airborne, Fleet
from gcs.runner import CommandRunner, live_figures
from gcs.settings import AircraftEndpoint, GcsSettings, Origin
from gcs.state import GcsState, LiveFigures
from gcs.store import Store
from station.director import Timing
from station.figures import InstantFigures, ground_velocity
from station.ground import FlightInEffect
from station.separation import SeparationMonitor
from vehicle.control import Control
from vehicle.geo import LocalFrame

COLUMN = Formation(shape="column", spacing_m=100.0)
FIGURE_KEYS = [
    "formation_error_max_m",
    "formation_error_rms_m",
    "closest_pair",
    "horizontal_m",
    "vertical_m",
    "ratio",
    "safe_distance_m",
    "vertical_separation_m",
    "command_id",
]


def place(fleet: Fleet, ident: int, x: float, y: float, alt: float, heading_deg: float = 0.0) -> None:
    """Aircraft `ident` armed at local (x, y, alt MSL), flying `heading_deg` at 30 m/s."""
    s = fleet.aircraft[ident].state
    s.lat, s.lon = LocalFrame(47.0, 8.0).to_geodetic(x, y)
    s.alt_msl_m, s.alt_m, s.armed = alt, alt, True
    s.groundspeed_mps, s.heading_deg = 30.0, heading_deg


def test_the_runner_measures_each_tick_and_the_frame_carries_it(tmp_path: Path) -> None:
    async def main() -> None:
        ids = [1, 2, 3]
        fleet = Fleet(ids, Origin(lat=47.0, lon=8.0), 3.0)
        for ident, y in zip(ids, (0.0, -100.0, -200.0), strict=True):  # a column, flying north
            place(fleet, ident, 0.0, y, 300.0)
        settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=i, port=1) for i in ids])
        sink = RecordingSink()
        state = GcsState(settings, "t", Store(tmp_path / "gcs.sqlite3"), fleet, FanOut(8), sink)
        runner = CommandRunner(state, lambda: 1000.0, Timing())
        runner.observe_separation()
        nothing_flown = build_frame(state, 0, 0.0, 0.0)["figures"]
        assert list(nothing_flown) == FIGURE_KEYS
        assert nothing_flown["formation_error_max_m"] is None and nothing_flown["command_id"] is None
        assert nothing_flown["closest_pair"] == [1, 2]
        assert nothing_flown["horizontal_m"] == pytest.approx(100.0)
        assert (nothing_flown["safe_distance_m"], nothing_flown["vertical_separation_m"]) == (50.0, 30.0)

        record = await runner.submit(Switch(formation=COLUMN), {"formation": COLUMN.model_dump()})
        assert record.status == "sent" and sink.sent[-1].command_id == record.id
        runner.separation.set_minimums(80.0, 20.0)  # as a started scenario's would
        runner.observe_separation()
        flown = build_frame(state, 1, 0.0, 0.0)["figures"]
        assert flown["command_id"] == record.id
        assert flown["formation_error_max_m"] == pytest.approx(0.0, abs=0.05)  # the column, flown
        assert (flown["safe_distance_m"], flown["vertical_separation_m"]) == (80.0, 20.0)
        assert flown["ratio"] == pytest.approx(100.0 / 80.0, abs=1e-3)

        place(fleet, 3, 30.0, -200.0, 300.0)  # 30 m out of line: the fit shares it out
        runner.observe_separation()
        off = state.figures.figures
        assert off.formation_error_max_m == pytest.approx(20.0, abs=0.1)
        assert off.formation_error_rms_m == pytest.approx(math.sqrt((10.0**2 * 2 + 20.0**2) / 3), abs=0.1)
        fleet.aircraft[3].state.control = Control.CONSOLE  # taken over: not in the formation
        runner.observe_separation()
        assert state.figures.figures.formation_error_max_m == pytest.approx(0.0, abs=0.05)
        assert state.figures.figures.closest_pair == (1, 2)  # still in the separation rule
        assert json.loads(strict_json(build_frame(state, 2, 0.0, 0.0)))["figures"]["command_id"] == record.id
        state.store.close()

    asyncio.run(main())


def test_live_figures_measure_the_formation_on_the_flights_members_only() -> None:
    positions = np.array([[0.0, 0.0, 300.0], [0.0, -100.0, 300.0], [500.0, -900.0, 240.0]])
    north = np.array([ground_velocity(30.0, 0.0)] * 3)
    airborne = Airborne([1, 2, 3], positions, north, np.ones(3, dtype=bool))
    pairs = SeparationMonitor(50.0, 30.0).observe(0.0, airborne.ids, positions)
    dropped = FlightInEffect(9, COLUMN, frozenset({1, 2}))  # aircraft 3 dropped, flying home
    figures = live_figures(airborne, dropped, pairs, 50.0, 30.0)
    assert figures.command_id == 9 and figures.figures.closest_pair == (1, 2)
    assert figures.figures.formation_error_max_m == pytest.approx(0.0, abs=1e-9)
    everyone = live_figures(airborne, FlightInEffect(9, COLUMN, frozenset({1, 2, 3})), pairs, 50.0, 30.0)
    error = everyone.figures.formation_error_max_m
    assert error is not None and error > 100.0  # aircraft 3 is far from any column slot
    circling = live_figures(airborne, FlightInEffect(10, None, frozenset({1, 2, 3}), True), pairs, 50.0, 30.0)
    assert circling.figures.formation_error_max_m is None and circling.command_id == 10
    alone = Airborne([1], positions[:1], north[:1], np.ones(1, dtype=bool))
    assert live_figures(alone, None, None, 50.0, 30.0) == LiveFigures(InstantFigures(), 50.0, 30.0, None)
    assert ground_velocity(None, 90.0) == (0.0, 0.0)
    assert ground_velocity(30.0, 90.0) == pytest.approx((30.0, 0.0))


def test_the_airborne_rows_line_up() -> None:
    fleet = Fleet([1, 2, 3], Origin(lat=47.0, lon=8.0), 3.0)
    place(fleet, 1, 10.0, 20.0, 300.0, heading_deg=90.0)
    place(fleet, 3, -10.0, 0.0, 330.0)
    fleet.aircraft[3].state.control = Control.FAILSAFE
    airborne = fleet.airborne()  # aircraft 2 has not reported: not airborne
    assert airborne.ids == [1, 3] == fleet.airborne_positions()[0]
    assert airborne.positions == pytest.approx(np.array([[10.0, 20.0, 300.0], [-10.0, 0.0, 330.0]]), abs=0.01)
    assert airborne.velocities_xy == pytest.approx(np.array([[30.0, 0.0], [0.0, 30.0]]))
    assert airborne.swarm_controlled.tolist() == [True, False]
    empty = Fleet([1], None, 3.0).airborne()
    assert empty.ids == [] and empty.positions.shape == (0, 3) and empty.velocities_xy.shape == (0, 2)
