"""Every value a vehicle sends the ground station is checked at the boundary: a message with a
value no aircraft can have (latitude 95 degrees, a NaN attitude) changes nothing and is counted
for that aircraft; no field value of any message it reads raises; another aircraft is untouched."""

from __future__ import annotations

import math
from typing import Any

from conftest import examples
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.fleet import aircraft_view
from gcs.telemetry import _HANDLERS, AircraftTelemetry

M = mavlink2


def frames(system: int, *messages: M.MAVLink_message) -> bytes:
    mav = M.MAVLink(None, system, 1)
    return b"".join(bytes(m.pack(mav)) for m in messages)


def good_position(lat_deg: float) -> M.MAVLink_message:
    return M.MAVLink_global_position_int_message(
        1000, int(lat_deg * 1e7), int(8.0 * 1e7), 300_000, 300_000, 0, 0, 0, 9000
    )


def test_a_bad_aircraft_changes_nothing_and_never_stops_another() -> None:
    bad, good = AircraftTelemetry(1), AircraftTelemetry(2)
    bad.feed(frames(1, good_position(47.0)), 0.0, 0.0)
    bad.feed(
        frames(
            1,
            good_position(95.0),
            M.MAVLink_attitude_message(0, math.nan, 0.0, 0.0, 0.0, 0.0, 0.0),
            M.MAVLink_home_position_message(int(91e7), 0, 0, 0.0, 0.0, 0.0, [1, 0, 0, 0], 0.0, 0.0, 0.0),
            M.MAVLink_vfr_hud_message(math.inf, 30.0, 90, 50, 300.0, 0.0),
        ),
        1.0,
        1.0,
    )
    assert bad.state.lat == 47.0 and bad.state.roll_deg is None and bad.state.airspeed_mps is None
    assert dict(bad.link.bad_values) == {
        "GLOBAL_POSITION_INT": 1,
        "ATTITUDE": 1,
        "HOME_POSITION": 1,
        "VFR_HUD": 1,
    }
    assert aircraft_view(bad, None, 1.0, 5.0)["link"]["bad_values"] == 4
    good.feed(frames(2, good_position(47.001)), 1.0, 1.0)
    assert good.state.lat == 47.001 and not good.link.bad_values


def _values(field_type: str) -> st.SearchStrategy[Any]:
    if field_type in ("float", "double"):
        return st.floats(allow_nan=True, allow_infinity=True, width=32 if field_type == "float" else 64)
    if field_type == "char":
        return st.binary(max_size=10)
    bits = {"int8_t": 8, "uint8_t": 8, "int16_t": 16, "uint16_t": 16, "int32_t": 32, "uint32_t": 32}.get(
        field_type, 64
    )
    signed = field_type.startswith("int")
    return st.integers(-(2 ** (bits - 1)) if signed else 0, 2 ** (bits - 1) - 1 if signed else 2**bits - 1)


@st.composite
def messages(draw: st.DrawFn) -> M.MAVLink_message:
    name = draw(st.sampled_from(sorted(_HANDLERS)))
    cls = M.mavlink_map[getattr(M, f"MAVLINK_MSG_ID_{name}")]
    args = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))  # wire order
    for name_, field_type in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = lengths[name_]
        if field_type == "char":
            args.append(draw(_values("char")))
        elif length:
            args.append([draw(_values(field_type)) for _ in range(length)])
        else:
            args.append(draw(_values(field_type)))
    return cls(*args)


@settings(max_examples=examples(300), deadline=None, database=None)
@given(st.lists(messages(), min_size=1, max_size=6))
def test_no_field_value_of_any_message_raises(batch: list[M.MAVLink_message]) -> None:
    telemetry = AircraftTelemetry(3)
    telemetry.feed(frames(3, *batch), 0.0, 0.0)
    view = aircraft_view(telemetry, None, 0.0, 5.0)
    for key in ("lat", "lon", "alt_m", "roll_deg", "pitch_deg", "airspeed_mps", "heading_deg"):
        value = view[key]
        assert value is None or math.isfinite(value), (key, value)
    assert view["lat"] is None or -90.0 <= view["lat"] <= 90.0
