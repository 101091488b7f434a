"""Watched vehicles: shown and logged by the ground station, never part of the swarm.

A vehicle given with `--watch` (a chase plane, an ArduPlane SITL) gets a link, telemetry and a
tlog like a member, but decides nothing: the catapult rule and the separation figures count
the swarm's aircraft only, and an id is a member or watched, never both.
"""

from __future__ import annotations

import pytest
from pydantic import ValidationError
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.__main__ import build_parser, settings_from_args
from gcs.fleet import Fleet
from gcs.settings import GcsSettings, Origin

M = mavlink2
ORIGIN = Origin(lat=47.0, lon=8.0, alt_m=0.0)


def _heartbeat(system: int, armed: bool) -> bytes:
    flags = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    mav = M.MAVLink(None, system, 1)
    message = mav.heartbeat_encode(M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, 10, 4)
    return bytes(message.pack(mav))


def _position(system: int, lat: float) -> bytes:
    mav = M.MAVLink(None, system, 1)
    message = mav.global_position_int_encode(0, int(lat * 1e7), int(8e7), 300_000, 200_000, 0, 0, 0, 0)
    return bytes(message.pack(mav))


def test_the_watch_list_comes_from_the_flag_and_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    args = build_parser().parse_args(["--aircraft", "1,2", "--watch", "9:10.0.0.5:5800"])
    settings = settings_from_args(args)
    assert [(a.id, a.host, a.tcp_port()) for a in settings.watch] == [(9, "10.0.0.5", 5800)]
    assert [a.id for a in settings.vehicles()] == [1, 2, 9]
    monkeypatch.setenv("SWARM_GCS_WATCH", "7")
    assert [a.id for a in GcsSettings().watch] == [7]


def test_an_id_is_a_member_or_watched_not_both() -> None:
    with pytest.raises(ValidationError, match="in the swarm and watched"):
        GcsSettings(aircraft="1,2", watch="2")


def test_a_watched_vehicle_is_shown_but_decides_nothing() -> None:
    fleet = Fleet([1, 2], ORIGIN, 3.0, watched_ids=(9,))
    for ident in (1, 2):
        fleet.aircraft[ident].feed(_heartbeat(ident, armed=False), 0.0, 0.0)
    fleet.aircraft[9].feed(_heartbeat(9, armed=True) + _position(9, 47.001), 0.0, 0.0)
    assert fleet.on_catapult()  # the swarm waits on its catapults, whatever the watched one does
    assert fleet.airborne_positions()[0] == []  # nor does it count in the separation
    views = {row["id"]: row for row in fleet.view(0.0)}
    assert (views[1]["member"], views[9]["member"]) == (True, False)
    assert views[9]["armed"] and views[9]["y_m"] == pytest.approx(111.2, abs=0.5)
    for ident in (1, 2):
        fleet.aircraft[ident].feed(_heartbeat(ident, armed=True) + _position(ident, 47.0), 1.0, 1.0)
    assert not fleet.on_catapult() and fleet.airborne_positions()[0] == [1, 2]
