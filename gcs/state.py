"""What one running ground station holds: settings, store, fleet, fan-out, sink, counters.

Routes reach it through the `GcsDep` dependency (`request.app.state.gcs`), never a module global,
so two apps in one process (tests) never share anything.
"""

from __future__ import annotations

import asyncio
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Annotated, Any

from fastapi import Depends
from starlette.requests import HTTPConnection

from companion.net.commands import Setup
from companion.planning.types import Kinematics
from gcs.fanout import FanOut
from gcs.fleet import Fleet
from gcs.mavlink_client import MavlinkLink
from gcs.settings import GcsSettings
from gcs.sink import CommandSink
from gcs.store import Store
from station.figures import InstantFigures


@dataclass(frozen=True, slots=True)
class LiveFigures:
    """The swarm's figures at the runner's latest tick (the plots' data), with the separation
    minimums they were measured against and the flight command whose formation was measured."""

    figures: InstantFigures = field(default_factory=InstantFigures)
    safe_distance_m: float = Setup().safe_distance_m
    vertical_separation_m: float = Setup().vertical_separation_m
    command_id: int | None = None

    def report(self) -> dict[str, Any]:
        """A telemetry frame's `figures`."""
        return {
            **self.figures.report(),
            "safe_distance_m": self.safe_distance_m,
            "vertical_separation_m": self.vertical_separation_m,
            "command_id": self.command_id,
        }


@dataclass
class GcsState:
    settings: GcsSettings
    token: str
    store: Store
    fleet: Fleet
    fanout: FanOut
    sink: CommandSink
    started_monotonic_s: float = field(default_factory=time.monotonic)
    telemetry_arrived: asyncio.Event = field(default_factory=asyncio.Event)  # set by every link's read
    http_requests: Counter[tuple[str, int]] = field(default_factory=Counter)
    commands_accepted: Counter[str] = field(default_factory=Counter)
    overlay: dict[str, Any] = field(default_factory=lambda: {"area": None, "obstacles": [], "geofence": None})
    turn_radius_m: float = Kinematics().turn_radius_m  # the started scenario's: planned routes drawn with it
    figures: LiveFigures = field(default_factory=LiveFigures)  # the runner's, each tick (gcs.runner)
    # (aircraft, reason) -> cases its companion could not handle, as its latest Progress says
    companion_errors: dict[tuple[int, str], int] = field(default_factory=dict)
    links: dict[int, MavlinkLink] = field(default_factory=dict)  # aircraft id -> its MAVLink link
    ws_refused: int = 0  # telemetry WebSocket handshakes refused (token or origin)
    # background task -> times it raised and was started again (gcs.supervise)
    task_restarts: Counter[str] = field(default_factory=Counter)


def get_state(connection: HTTPConnection) -> GcsState:
    state: GcsState = connection.app.state.gcs
    return state


GcsDep = Annotated[GcsState, Depends(get_state)]
