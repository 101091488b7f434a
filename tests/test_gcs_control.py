"""The ground station reads who controls each aircraft from the vehicle's SW_CTRL stream, and the
acks of what it commanded; values it cannot use are left out, other systems are ignored."""

from __future__ import annotations

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from gcs.fleet import aircraft_view
from gcs.telemetry import AircraftTelemetry
from vehicle.control import CONTROL_VALUE_NAME, RELEASE_COMMAND, Control


def frames(system: int, component: int, *messages: mavlink2.MAVLink_message) -> bytes:
    mav = mavlink2.MAVLink(None, system, component)
    return b"".join(bytes(m.pack(mav)) for m in messages)


def control_value(value: int, name: str = CONTROL_VALUE_NAME) -> mavlink2.MAVLink_message:
    return mavlink2.MAVLink_named_value_int_message(1000, name.encode(), value)


def test_control_and_acks_come_from_the_vehicles_autopilot_only() -> None:
    telemetry = AircraftTelemetry(4)
    assert telemetry.state.control is None and aircraft_view(telemetry, None, 0.0, 5.0)["control"] is None
    telemetry.feed(frames(4, 1, control_value(Control.CONSOLE)), 0.0, 0.0)
    assert telemetry.state.control is Control.CONSOLE
    assert aircraft_view(telemetry, None, 0.0, 5.0)["control"] == "console"
    telemetry.feed(frames(4, 191, control_value(Control.SWARM)), 0.1, 0.1)  # its companion: not the vehicle
    telemetry.feed(frames(5, 1, control_value(Control.SWARM)), 0.2, 0.2)  # another aircraft
    telemetry.feed(frames(4, 1, control_value(Control.SWARM, "OTHER")), 0.3, 0.3)
    telemetry.feed(frames(4, 1, control_value(7)), 0.4, 0.4)  # no such control: left as it was
    assert telemetry.state.control is Control.CONSOLE
    telemetry.feed(frames(4, 1, control_value(Control.FAILSAFE)), 0.5, 0.5)
    assert aircraft_view(telemetry, None, 0.5, 5.0)["control"] == "failsafe"
    ack = mavlink2.MAVLink_command_ack_message(RELEASE_COMMAND, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, 255, 190)
    telemetry.feed(frames(4, 1, ack), 0.6, 0.6)
    assert telemetry.state.acks == {RELEASE_COMMAND: mavlink2.MAV_RESULT_ACCEPTED}
