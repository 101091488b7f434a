"""Mission validation and sequencing (DO_JUMP, DO_CHANGE_SPEED), ArduPilot semantics."""

from __future__ import annotations

from vehicle.autopilot import mission as ms
from vehicle.model import MissionItem


def wp(seq: int, cmd: int = ms.NAV_WAYPOINT, **kw) -> MissionItem:
    kw.setdefault("lat_deg", 47.0 + 0.001 * seq)
    kw.setdefault("lon_deg", 8.0)
    return MissionItem(seq, cmd, **kw)


def test_validate_accepts_a_plain_mission_and_names_what_is_wrong() -> None:
    items = [wp(0), wp(1), wp(2)]
    assert ms.validate(items) == ""
    assert "seq" in ms.validate([wp(0), wp(2)])
    assert "not supported" in ms.validate([wp(0), wp(1, cmd=999)])
    assert "frame" in ms.validate([wp(0), wp(1, frame=2)])
    assert "latitude 0" in ms.validate([wp(0), wp(1, lat_deg=0.0, lon_deg=0.0)])
    assert "DO_JUMP" in ms.validate([wp(0), wp(1), MissionItem(2, ms.DO_JUMP, param1=7, param2=1)])
    nan = float("nan")
    assert "altitude" in ms.validate([wp(0), wp(1, alt_m=nan)])
    assert "param1" in ms.validate([wp(0), wp(1, cmd=ms.NAV_LOITER_TURNS, param1=nan)])
    assert "DO_JUMP" in ms.validate([wp(0), wp(1), MissionItem(2, ms.DO_JUMP, param1=nan, param2=1)])
    assert "NAV_TAKEOFF" in ms.validate([wp(0), MissionItem(1, ms.NAV_TAKEOFF, alt_m=0.0)])
    assert ms.validate([wp(0), wp(1, param4=nan)]) == ""  # yaw NaN (MAVSDK sends it): ignored


def test_altitude_frames() -> None:
    assert ms.alt_rel_m(wp(1, frame=3, alt_m=100.0), 400.0) == 100.0
    assert ms.alt_rel_m(wp(1, frame=0, alt_m=500.0), 400.0) == 100.0
    assert ms.alt_rel_m(wp(1, frame=5, alt_m=500.0), 400.0) == 100.0


def test_do_jump_repeats_then_falls_through() -> None:
    m = ms.Mission()
    m.load([wp(0), wp(1), wp(2), MissionItem(3, ms.DO_JUMP, param1=1, param2=2), wp(4)])
    order = []
    idx = m.first_nav(1)
    while idx is not None and len(order) < 20:
        order.append(idx)
        idx = m.first_nav(idx + 1)
    assert order == [1, 2, 1, 2, 1, 2, 4]


def test_peek_does_not_consume_jumps_and_do_items_apply_in_passing() -> None:
    m = ms.Mission()
    m.load(
        [
            wp(0),
            wp(1),
            MissionItem(2, ms.DO_CHANGE_SPEED, param2=25.0),
            MissionItem(3, ms.DO_JUMP, param1=1, param2=1),
            wp(4),
        ]
    )
    assert m.peek_nav(1) == 1 and m.peek_nav(1) == 1
    seen: list[int] = []
    assert m.first_nav(2, lambda it: seen.append(it.command)) == 1
    assert seen == [ms.DO_CHANGE_SPEED]
    assert m.first_nav(2) == 4  # the jump is used up


def test_endless_jump_loop_without_nav_items_terminates() -> None:
    m = ms.Mission()
    m.load([wp(0), MissionItem(1, ms.DO_JUMP, param1=1, param2=-1)])
    assert m.first_nav(1) is None
    assert not m.flyable
