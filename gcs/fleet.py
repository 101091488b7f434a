"""The fleet view: every aircraft's telemetry, the local-plane origin, and the JSON-ready snapshot.

The origin of x/y is the one the settings or the started scenario give; failing both, the
first aircraft's home. `view(now_s)` is pure: it reads the state machines and a clock value
the caller passes, and returns the fields docs/architecture.md lists for `GET /api/aircraft`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gcs.settings import Origin
from gcs.telemetry import AircraftTelemetry, local_xy_m, mode_name, telemetry_signing
from station.figures import ground_velocity
from vehicle.control import Control


@dataclass(frozen=True, slots=True)
class Airborne:
    """The airborne members at one instant (ids ascending), row for row: (k, 3) positions (x
    east, y north, altitude MSL; m), (k, 2) ground velocities (east, north; m/s) and whether the
    swarm controls each (a vehicle that has not said is taken to be the swarm's)."""

    ids: list[int]
    positions: np.ndarray
    velocities_xy: np.ndarray
    swarm_controlled: np.ndarray


class Fleet:
    """All aircraft the ground station listens to, keyed by id."""

    def __init__(
        self,
        aircraft_ids: list[int],
        origin: Origin | None,
        link_timeout_s: float,
        mavlink_key: bytes | None = None,
        watched_ids: tuple[int, ...] = (),
    ) -> None:
        self.aircraft = {
            ident: AircraftTelemetry(ident, None if mavlink_key is None else telemetry_signing(mavlink_key))
            for ident in sorted({*aircraft_ids, *watched_ids})
        }
        self.members = frozenset(aircraft_ids)  # the swarm; a watched vehicle decides nothing
        self._origin = origin
        self.link_timeout_s = link_timeout_s

    def set_origin(self, origin: Origin) -> None:
        """A started scenario's origin replaces whatever was in use."""
        self._origin = origin

    def origin(self) -> Origin | None:
        if self._origin is not None:
            return self._origin
        for telemetry in self.aircraft.values():
            if telemetry.state.home is not None:
                return telemetry.state.home
        return None

    def on_catapult(self) -> bool:
        """Every aircraft has reported and none is armed: the whole swarm waits on its catapults.
        (An aircraft not heard yet is not known to be there.)"""
        states = [t.state for ident, t in self.aircraft.items() if ident in self.members]
        return bool(states) and all(s.mode_number is not None and not s.armed for s in states)

    def airborne_positions(self) -> tuple[list[int], np.ndarray]:
        """The armed aircraft with a fix (ids ascending) and their (k, 3) positions: x east,
        y north in the local plane, altitude above mean sea level (m); none without an origin.
        Armed is airborne here: an aircraft waits on its catapult disarmed. Members only."""
        airborne = self.airborne()
        return airborne.ids, airborne.positions

    def airborne(self) -> Airborne:
        """The aircraft of `airborne_positions`, with their ground velocities and who controls them."""
        origin = self.origin()
        ids: list[int] = []
        rows: list[tuple[float, float, float]] = []
        velocities: list[tuple[float, float]] = []
        swarm: list[bool] = []
        for ident, telemetry in self.aircraft.items():
            s = telemetry.state
            if ident not in self.members or origin is None or not s.armed:
                continue
            if s.lat is None or s.lon is None or s.alt_msl_m is None:
                continue
            ids.append(ident)
            rows.append((*local_xy_m(s.lat, s.lon, s.alt_msl_m, origin), s.alt_msl_m))
            velocities.append(ground_velocity(s.groundspeed_mps, s.heading_deg))
            swarm.append(s.control in (None, Control.SWARM))
        return Airborne(
            ids,
            np.array(rows, dtype=float).reshape(-1, 3),
            np.array(velocities, dtype=float).reshape(-1, 2),
            np.array(swarm, dtype=bool),
        )

    def view(self, now_s: float) -> list[dict[str, Any]]:
        origin = self.origin()
        return [
            aircraft_view(t, origin, now_s, self.link_timeout_s, member=ident in self.members)
            for ident, t in self.aircraft.items()
        ]

    def view_one(self, aircraft_id: int, now_s: float) -> dict[str, Any] | None:
        telemetry = self.aircraft.get(aircraft_id)
        if telemetry is None:
            return None
        member = aircraft_id in self.members
        return aircraft_view(telemetry, self.origin(), now_s, self.link_timeout_s, member=member)


def aircraft_view(
    telemetry: AircraftTelemetry,
    origin: Origin | None,
    now_s: float,
    link_timeout_s: float,
    member: bool = True,
) -> dict[str, Any]:
    """One aircraft as the API shows it; x/y are None until both a fix and an origin exist."""
    s, link = telemetry.state, telemetry.link
    x_m = y_m = None
    if origin is not None and s.lat is not None and s.lon is not None:
        x_m, y_m = local_xy_m(s.lat, s.lon, s.alt_msl_m or 0.0, origin)
    age_s = None if link.last_seen_now_s is None else max(0.0, now_s - link.last_seen_now_s)
    return {
        "id": telemetry.aircraft_id,
        "member": member,
        "lat": s.lat,
        "lon": s.lon,
        "alt_m": s.alt_m,
        "alt_msl_m": s.alt_msl_m,
        "x_m": x_m,
        "y_m": y_m,
        "heading_deg": s.heading_deg,
        "airspeed_mps": s.airspeed_mps,
        "groundspeed_mps": s.groundspeed_mps,
        "climb_mps": s.climb_mps,
        "throttle_pct": s.throttle_pct,
        "roll_deg": s.roll_deg,
        "pitch_deg": s.pitch_deg,
        "mode": None if s.mode_number is None else mode_name(s.mode_number),
        "mode_number": s.mode_number,
        "armed": s.armed,
        "control": None if s.control is None else s.control.label,
        "battery_remaining_pct": s.battery_remaining_pct,
        "last_seen_s": age_s,
        "last_seen_unix_s": link.last_seen_unix_s,
        "link": {
            "connected": link.connected,
            "healthy": link.connected and age_s is not None and age_s <= link_timeout_s,
            "connects": link.connects,
            "disconnects": link.disconnects,
            "messages": link.messages,
            "bytes_in": link.bytes_in,
            "foreign_messages": link.foreign_messages,
            "bad_frames": link.bad_frames,
            "bad_values": sum(link.bad_values.values()),
            "signing_rejected": 0 if telemetry.signing is None else telemetry.signing.stats.rejected,
        },
    }
