"""Pilot authority on the vehicle's endpoint: console takeovers, the companion refused, release.

The real autopilot on the point-mass airframe (`vehicle.kinematic.KinematicAircraft`) behind a
`MavlinkEndpoint`, driven with explicit `now_s` by two pymavlink peers on their own links: a
console (system 255, component 190) and the aircraft's companion (system id, component 191).
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.control import COMPANION_COMPONENT, CONTROL_VALUE_NAME, RELEASE_COMMAND, Control
from vehicle.geo import LocalFrame
from vehicle.kinematic import KinematicAircraft
from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import InitialState, Mode

M = mavlink2
VID = 5
CUSTOM = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
REL = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


class Peer:
    """A pymavlink sender/receiver on its own link of the endpoint."""

    def __init__(self, flight: Flight, link: str, system_id: int, component_id: int) -> None:
        self.flight, self.link = flight, link
        self.mav = M.MAVLink(None, system_id, component_id)
        self.parser = M.MAVLink(None, system_id, component_id)
        self.parser.robust_parsing = True
        self.received: list[M.MAVLink_message] = []
        flight.endpoint.open_link(link)

    def send(self, msg: M.MAVLink_message) -> list[M.MAVLink_message]:
        """Send one message and poll: what this peer got in that poll."""
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.flight.endpoint.receive(self.link, bytes(data), self.flight.t)
        return self.flight.poll()[self.link]

    def take(self, data: bytes) -> list[M.MAVLink_message]:
        got = self.parser.parse_buffer(data) or []
        self.received.extend(got)
        return got

    def command(self, cmd: int, *params: float) -> tuple[int, list[M.MAVLink_message]]:
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        got = self.send(self.mav.command_long_encode(self.flight.vehicle_id, 1, cmd, 0, *p))
        acks = [m for m in of_type(got, "COMMAND_ACK") if m.command == cmd]
        assert len(acks) == 1, got
        return acks[0].result, got

    def set_mode(self, mode: Mode) -> tuple[int, list[M.MAVLink_message]]:
        got = self.send(self.mav.set_mode_encode(self.flight.vehicle_id, CUSTOM, int(mode)))
        acks = of_type(got, "COMMAND_ACK")
        assert len(acks) == 1 and acks[0].command == M.MAVLINK_MSG_ID_SET_MODE, got
        return acks[0].result, got

    def do_set_mode(self, mode: Mode) -> tuple[int, list[M.MAVLink_message]]:
        return self.command(M.MAV_CMD_DO_SET_MODE, CUSTOM, int(mode))

    def upload(self, points_xy: list[tuple[float, float]], alt_m: float = 300.0) -> int:
        """A mission (home + waypoints at local points) through the mission protocol: the final ack."""
        frame = LocalFrame(*self.flight.home)
        items = [(0.0, 0.0), *points_xy]
        vid = self.flight.vehicle_id
        got = self.send(self.mav.mission_count_encode(vid, 1, len(items), M.MAV_MISSION_TYPE_MISSION))
        while True:
            acks = of_type(got, "MISSION_ACK")
            if acks:
                return int(acks[0].type)
            seq = of_type(got, "MISSION_REQUEST_INT")[0].seq
            lat, lon = frame.to_geodetic(*items[seq])
            got = self.send(
                self.mav.mission_item_int_encode(
                    vid,
                    1,
                    seq,
                    REL,
                    M.MAV_CMD_NAV_WAYPOINT,
                    0,
                    1,
                    0,
                    0,
                    0,
                    0,
                    round(lat * 1e7),
                    round(lon * 1e7),
                    alt_m,
                )
            )


class Flight:
    """One airborne aircraft, its endpoint, a console and its companion on the clock `t`."""

    def __init__(
        self, vehicle_id: int = VID, airborne_alt_m: float | None = 300.0, heading_deg: float = 90.0
    ) -> None:
        self.home = (47.0, 8.0)
        initial = InitialState(*self.home, 400.0, heading_deg, airborne_alt_rel_m=airborne_alt_m)
        self.aircraft = KinematicAircraft(initial)
        self.notices: list[str] = []  # what the runtime's log gets
        self.endpoint = MavlinkEndpoint(self.aircraft, vehicle_id, notice=self.notices.append)
        self.vehicle_id = vehicle_id
        self.t = 0.0
        self.console = Peer(self, "console", 255, 190)
        self.companion = Peer(self, "companion", vehicle_id, COMPANION_COMPONENT)
        self.companion_beats = True  # the companion's 1 Hz HEARTBEAT while flying
        self.log: list[tuple[float, float, Mode, int]] = []  # (t, alt_rel_m, mode, SW_CTRL seen last)

    @property
    def control(self) -> Control:
        return self.endpoint.authority.control

    def poll(self) -> dict[str, list[M.MAVLink_message]]:
        got: dict[str, list[M.MAVLink_message]] = {"console": [], "companion": []}
        peers = {"console": self.console, "companion": self.companion}
        for link, data in self.endpoint.poll(self.t):
            if link in peers:
                got[link] += peers[link].take(data)
        return got

    def fly(self, seconds: float, dt: float = 0.1) -> dict[str, list[M.MAVLink_message]]:
        """Step the aircraft and the endpoint; the companion beats once a second if it is alive."""
        got: dict[str, list[M.MAVLink_message]] = {"console": [], "companion": []}
        end = self.t + seconds
        while self.t < end - 1e-9:
            self.t = round(self.t + dt, 6)
            self.aircraft.step(self.t)
            if self.companion_beats and abs(self.t - round(self.t)) < 1e-6:
                hb = self.companion.mav.heartbeat_encode(
                    M.MAV_TYPE_ONBOARD_CONTROLLER, M.MAV_AUTOPILOT_INVALID, 0, 0, 0
                )
                self.endpoint.receive("companion", bytes(hb.pack(self.companion.mav)), self.t)
            for link, messages in self.poll().items():
                got[link] += messages
            s = self.aircraft.state()
            self.log.append((self.t, s.alt_rel_m, s.mode, int(self.control)))
        return got


def of_type(messages: list[M.MAVLink_message], name: str) -> list[M.MAVLink_message]:
    return [m for m in messages if m.get_type() == name]


def texts(messages: list[M.MAVLink_message]) -> list[str]:
    return [m.text for m in of_type(messages, "STATUSTEXT")]


def control_values(messages: list[M.MAVLink_message]) -> list[int]:
    named = of_type(messages, "NAMED_VALUE_INT")
    return [m.value for m in named if m.name == CONTROL_VALUE_NAME]


@pytest.fixture
def flight() -> Flight:
    f = Flight()
    f.fly(3.0)  # the companion has been heard
    return f


def test_a_console_mode_change_is_a_takeover_and_the_companion_is_refused(flight: Flight) -> None:
    before = len(flight.companion.received)
    result, got = flight.console.do_set_mode(Mode.LOITER)
    assert result == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.CONSOLE
    # announced in the same poll, to every link: the text and the new value
    for seen in (got, flight.companion.received[before:]):
        takeovers = [m for m in of_type(seen, "STATUSTEXT") if m.text.startswith("takeover")]
        assert [m.text for m in takeovers] == ["takeover: LOITER by 255/190"]
        assert takeovers[0].severity == M.MAV_SEVERITY_NOTICE
        assert control_values(seen) == [int(Control.CONSOLE)]
    result, got = flight.companion.set_mode(Mode.AUTO)
    assert result == M.MAV_RESULT_DENIED
    assert texts(got) == ["companion refused: control is console"]
    result, got = flight.companion.do_set_mode(Mode.RTL)  # refused again, told only once
    assert result == M.MAV_RESULT_DENIED and texts(got) == []
    for refused in (
        (M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0),
        (M.MAV_CMD_NAV_RETURN_TO_LAUNCH,),
        (M.MAV_CMD_DO_CHANGE_SPEED, 0.0, 25.0, -1.0),
        (M.MAV_CMD_DO_SET_MISSION_CURRENT, 1.0),
    ):
        assert flight.companion.command(*refused)[0] == M.MAV_RESULT_DENIED, refused
    assert flight.companion.upload([(3000.0, 0.0)]) == M.MAV_MISSION_DENIED
    assert flight.aircraft.state().mode == Mode.LOITER and flight.aircraft.mission() == []
    assert flight.aircraft.state().armed
    # the console keeps full control; a second change is no new takeover
    result, got = flight.console.set_mode(Mode.CRUISE)
    assert result == M.MAV_RESULT_ACCEPTED and flight.aircraft.state().mode == Mode.CRUISE
    assert not [t for t in texts(got) if t.startswith("takeover")]
    assert flight.control == Control.CONSOLE


def test_sw_ctrl_streams_at_1_hz_on_every_link(flight: Flight) -> None:
    got = flight.fly(10.0)
    for link in ("console", "companion"):
        values = control_values(got[link])
        assert 9 <= len(values) <= 11 and set(values) == {int(Control.SWARM)}, link
    flight.console.command(M.MAV_CMD_NAV_LOITER_UNLIM)
    got = flight.fly(5.0)
    assert set(control_values(got["console"])) == {int(Control.CONSOLE)}


def test_a_console_mission_upload_is_a_takeover(flight: Flight) -> None:
    assert flight.console.upload([(3000.0, 0.0), (3000.0, 3000.0)]) == M.MAV_MISSION_ACCEPTED
    assert flight.control == Control.CONSOLE
    assert "takeover: mission by 255/190" in texts(flight.companion.received)


def test_a_console_arming_is_a_takeover(flight: Flight) -> None:
    assert flight.console.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.CONSOLE
    assert "takeover: arm by 255/190" in texts(flight.console.received)


def test_a_refused_change_is_no_takeover(flight: Flight) -> None:
    result, _ = flight.console.do_set_mode(Mode.AUTO)  # no mission: the aircraft refuses
    assert result == M.MAV_RESULT_FAILED
    result, _ = flight.console.set_mode(99)  # type: ignore[arg-type]  # no such mode
    assert result == M.MAV_RESULT_DENIED
    assert flight.console.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)[0] == M.MAV_RESULT_FAILED  # no force
    assert flight.console.command(M.MAV_CMD_DO_CHANGE_SPEED, 0.0, 25.0, -1.0)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.SWARM
    assert not [t for t in texts(flight.console.received) if t.startswith("takeover")]
    assert set(control_values(flight.fly(2.0)["console"])) == {int(Control.SWARM)}


def test_the_companion_commands_freely_while_swarm(flight: Flight) -> None:
    assert flight.companion.upload([(3000.0, 0.0), (3000.0, 3000.0)]) == M.MAV_MISSION_ACCEPTED
    assert flight.companion.do_set_mode(Mode.AUTO)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.companion.command(M.MAV_CMD_DO_CHANGE_SPEED, 0.0, 25.0, -1.0)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.SWARM and flight.aircraft.state().mode == Mode.AUTO


def test_release_hands_control_back_and_the_companion_commands_again(flight: Flight) -> None:
    result, got = flight.console.command(RELEASE_COMMAND, 1.0)  # already SWARM: accepted, no change
    assert result == M.MAV_RESULT_ACCEPTED and texts(got) == [] and control_values(got) == []
    flight.console.do_set_mode(Mode.LOITER)
    assert flight.companion.command(RELEASE_COMMAND, 1.0)[0] == M.MAV_RESULT_DENIED  # not its own
    assert flight.console.command(RELEASE_COMMAND, 0.0)[0] == M.MAV_RESULT_DENIED  # param1 must be 1
    assert flight.control == Control.CONSOLE
    result, got = flight.console.command(RELEASE_COMMAND, 1.0)
    assert result == M.MAV_RESULT_ACCEPTED and flight.control == Control.SWARM
    assert texts(got) == ["control: swarm (released by 255/190)"]
    assert control_values(got) == [int(Control.SWARM)]
    assert "control: swarm (released by 255/190)" in texts(flight.companion.received)
    # every control change also reaches the runtime's log, once
    assert flight.notices == ["takeover: LOITER by 255/190", "control: swarm (released by 255/190)"]
    result, got = flight.companion.do_set_mode(Mode.RTL)
    assert result == M.MAV_RESULT_ACCEPTED and flight.aircraft.state().mode == Mode.RTL
    assert flight.control == Control.SWARM and texts(got) == ["Mode RTL"]


def test_a_takeover_cancels_the_companions_upload_in_progress(flight: Flight) -> None:
    companion = flight.companion
    got = companion.send(companion.mav.mission_count_encode(VID, 1, 3, M.MAV_MISSION_TYPE_MISSION))
    assert of_type(got, "MISSION_REQUEST_INT")[0].seq == 0
    flight.console.do_set_mode(Mode.LOITER)
    item = companion.mav.mission_item_int_encode(
        VID, 1, 0, REL, M.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 470000000, 80000000, 300.0
    )
    got = companion.send(item)
    assert [a.type for a in of_type(got, "MISSION_ACK")] == [M.MAV_MISSION_DENIED]
    got = flight.fly(3.0)["companion"]  # no retries of the cancelled upload
    assert of_type(got, "MISSION_REQUEST_INT") == [] and of_type(got, "MISSION_ACK") == []
    # and the console can upload at once (the upload slot is free)
    assert flight.console.upload([(3000.0, 0.0)]) == M.MAV_MISSION_ACCEPTED
