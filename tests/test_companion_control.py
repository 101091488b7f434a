"""Who controls the aircraft, as the companion reads it: its vehicle's NAMED_VALUE_INT SW_CTRL.

While the vehicle says a console (or its failsafe) has it, the companion sends it no mode,
mission, speed or arm command, takes part in no command and beacons that control; peers plan
without an aircraft whose beacon says so. Driven with MAVLink bytes built by pymavlink and
with bus messages, on an explicit clock."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import msgpack
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.net.commands import Formation, Order, Setup, Switch
from companion.net.liveness import Liveness
from companion.net.messages import GCS_ID, Ack, Beacon, Message, MessageError, Progress
from companion.net.wire import HEADER, VERSION, Envelope, WireError, decode, encode, sign
from companion.vehicle_link import TransferStatus, VehicleLink
from vehicle.control import CONTROL_VALUE_NAME, Control
from vehicle.geo import LocalFrame
from vehicle.mavlink.framing import FrameParser
from vehicle.model import MissionItem, Mode

M = mavlink2
KEY = b"k" * 32
ORIGIN = (47.0, 8.0)
# What the companion may always send its vehicle: these are not commands to fly.
NOT_COMMANDS = {M.MAV_CMD_SET_MESSAGE_INTERVAL}
HOME = MissionItem(0, M.MAV_CMD_NAV_WAYPOINT, M.MAV_FRAME_GLOBAL, lat_deg=47.0, lon_deg=8.0, alt_m=0.0)


def beacon(aircraft_id: int, time_s: float, control: int = 0) -> Beacon:
    return Beacon(
        aircraft_id, time_s, 0.0, 150.0 * aircraft_id, 300.0, 30.0, 0.0, 90.0, 1, 65535, [], control
    )


@dataclass
class Rig:
    """One companion agent (aircraft 1) fed telemetry of an aircraft flying east at 30 m/s, and
    what it sends: the commanding frames to its vehicle (commands, missions) and bus messages."""

    agent: CompanionAgent = field(
        default_factory=lambda: CompanionAgent(AgentConfig(1, *ORIGIN, altitude_m=300.0))
    )
    vehicle: mavlink2.MAVLink = field(default_factory=lambda: mavlink2.MAVLink(None, 1, 1))
    parser: FrameParser = field(default_factory=lambda: FrameParser(1, 1))
    frame: LocalFrame = field(default_factory=lambda: LocalFrame(*ORIGIN))
    control: Control = Control.SWARM
    mode: Mode = Mode.LOITER
    commanded: list[tuple[float, str, int]] = field(default_factory=list)  # (t, type, command)
    sent: list[tuple[float, Message]] = field(default_factory=list)
    t_s: float = 0.0

    def pack(self, msg: mavlink2.MAVLink_message) -> bytes:
        return bytes(msg.pack(self.vehicle))

    def telemetry(self, t_s: float) -> bytes:
        lat, lon = self.frame.to_geodetic(30.0 * t_s, 0.0)
        flags = M.MAV_MODE_FLAG_SAFETY_ARMED | M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        v = self.vehicle
        return b"".join(
            self.pack(m)
            for m in (
                v.heartbeat_encode(
                    M.MAV_TYPE_FIXED_WING, M.MAV_AUTOPILOT_ARDUPILOTMEGA, flags, int(self.mode), 4
                ),
                v.global_position_int_encode(
                    int(t_s * 1000), round(lat * 1e7), round(lon * 1e7), 300_000, 300_000, 0, 3000, 0, 9000
                ),
                v.vfr_hud_encode(30.0, 30.0, 90, 50, 300.0, 0.0),
                v.named_value_int_encode(int(t_s * 1000), CONTROL_VALUE_NAME.encode(), int(self.control)),
            )
        )

    def command(self, command_id: int, t_s: float) -> None:
        order = Order(command_id, Switch(formation=Formation(shape="v")), t_s, (1,), Setup())
        self.agent.on_bus(Envelope(GCS_ID, 1, command_id, t_s, order.to_message()), t_s)

    def run_until(self, end_s: float) -> None:
        """Step every 0.1 s to end_s: telemetry in (at 1 Hz the control too), frames out; the
        vehicle accepts every mission at once and acknowledges no command (retries show)."""
        while self.t_s < end_s - 1e-9:
            self.t_s = t = round(self.t_s + 0.1, 6)
            self.agent.on_vehicle(self.telemetry(t), t)
            data, messages = self.agent.step(t)
            self.sent += [(t, m) for m in messages]
            for msg in self.parser.feed(data):
                kind = msg.get_type()
                if kind == "COMMAND_LONG" and msg.command not in NOT_COMMANDS:
                    self.commanded.append((t, kind, msg.command))
                elif kind.startswith("MISSION_"):
                    self.commanded.append((t, kind, 0))
                    if kind == "MISSION_COUNT":
                        ack = self.vehicle.mission_ack_encode(1, 191, M.MAV_MISSION_ACCEPTED, 0)
                        self.agent.on_vehicle(self.pack(ack), t)

    def commanded_since(self, t_s: float) -> list[tuple[float, str, int]]:
        return [c for c in self.commanded if c[0] >= t_s]

    def beacons_since(self, t_s: float) -> list[Beacon]:
        return [m for t, m in self.sent if t >= t_s and isinstance(m, Beacon)]

    def progress_of(self, command_id: int) -> list[Progress]:
        return [m for _, m in self.sent if isinstance(m, Progress) and m.command_id == command_id]

    def acks_of(self, command_id: int) -> list[Ack]:
        return [m for _, m in self.sent if isinstance(m, Ack) and m.command_id == command_id]


@pytest.mark.parametrize("taken", [Control.CONSOLE, Control.FAILSAFE])
def test_a_vehicle_not_under_swarm_control_gets_no_command_until_released(taken: Control) -> None:
    rig = Rig()
    rig.run_until(1.0)
    rig.command(1, 1.0)
    rig.run_until(8.0)
    flying = {(kind, cmd) for _, kind, cmd in rig.commanded}
    assert ("MISSION_COUNT", 0) in flying  # it flies a plan: mission, AUTO, airspeed
    assert ("COMMAND_LONG", M.MAV_CMD_DO_SET_MODE) in flying
    assert ("COMMAND_LONG", M.MAV_CMD_DO_CHANGE_SPEED) in flying
    assert rig.beacons_since(0.0)[-1].control == Control.SWARM
    assert rig.agent.last_run is not None

    rig.control = taken  # the vehicle says someone else has it
    rig.run_until(8.1)
    assert rig.agent.link.control is taken and rig.agent.handed_over
    rig.run_until(12.0)
    rig.command(2, 12.0)  # a command while taken over: acknowledged, not flown
    rig.run_until(30.0)
    assert rig.commanded_since(8.1) == []  # no mode, mission, speed or arm, and no retry either
    assert rig.acks_of(2) and all(ack.ok for ack in rig.acks_of(2))
    assert rig.progress_of(2) == []  # no part in it: the ground station plans it without us
    assert rig.agent.run is None and rig.agent.last_run is None and rig.agent.pilot.flight is None
    later = rig.beacons_since(8.1)
    assert later and all(b.control == taken and b.plan_id == 0 for b in later)  # it keeps beaconing
    assert not rig.agent.errors

    rig.control = Control.SWARM  # released
    rig.run_until(31.0)
    assert not rig.agent.handed_over and rig.beacons_since(30.1)[-1].control == Control.SWARM
    assert rig.commanded_since(30.1) == []  # nothing of its own until a command lists it
    rig.command(3, 31.0)
    rig.run_until(40.0)
    resumed = {(kind, cmd) for _, kind, cmd in rig.commanded_since(31.0)}
    assert ("MISSION_COUNT", 0) in resumed and ("COMMAND_LONG", M.MAV_CMD_DO_SET_MODE) in resumed
    assert ("COMMAND_LONG", M.MAV_CMD_DO_CHANGE_SPEED) in resumed  # its airspeed commanded afresh
    assert "executing" in {p.status for p in rig.progress_of(3)}


def test_a_takeover_drops_the_pending_mission_upload_without_failing_the_command() -> None:
    link = VehicleLink(1)
    link.upload_mission([HOME], 0.0)
    link.command(M.MAV_CMD_DO_SET_MODE, [1.0, float(Mode.AUTO)], 0.0)
    link.poll(0.0)
    vehicle = mavlink2.MAVLink(None, 1, 1)
    link.receive(bytes(vehicle.named_value_int_encode(0, CONTROL_VALUE_NAME.encode(), 1).pack(vehicle)), 0.5)
    assert link.control is Control.CONSOLE and not link.commanding
    assert link.mission_status is TransferStatus.IDLE  # not FAILED: that would fail the command
    sent = FrameParser(1, 191).feed(link.poll(3.0))  # past every retry time
    assert [m.get_type() for m in sent if m.get_type() not in ("HEARTBEAT",)] == []
    link.set_airspeed(25.0, 3.0)
    link.upload_mission([HOME], 3.0)
    assert link.withheld == 2 and link.poll(3.1) == b""


def test_only_the_vehicles_own_known_control_value_counts() -> None:
    link = VehicleLink(1)
    own, console = mavlink2.MAVLink(None, 1, 1), mavlink2.MAVLink(None, 255, 190)
    for sender, name, value in (
        (console, CONTROL_VALUE_NAME, 1),
        (own, "OTHER", 1),
        (own, CONTROL_VALUE_NAME, 7),
    ):
        link.receive(bytes(sender.named_value_int_encode(0, name.encode(), value).pack(sender)), 0.0)
    assert link.control is Control.SWARM and link.unknown_control == 1
    link.receive(bytes(own.named_value_int_encode(0, CONTROL_VALUE_NAME.encode(), 2).pack(own)), 0.0)
    assert link.control is Control.FAILSAFE


def test_the_beacons_control_is_checked_and_travels_last_on_the_wire() -> None:
    b = beacon(3, 1.0, Control.FAILSAFE)
    assert b.control == 2 and type(b.control) is int
    bad: Any
    for bad in (3, -1, 1.5, True, "1"):
        with pytest.raises(MessageError, match="control"):
            replace(b, control=bad)
    frame = encode(b, key=KEY, sender_id=3, epoch=1, counter=1, sent_s=1.0)
    assert decode(frame, KEY).message == b
    fields = msgpack.unpackb(frame[HEADER.size : -32])
    assert len(fields) == 12 and fields[-1] == 2

    def signed(body: list[object], sender: int) -> bytes:
        head = HEADER.pack(VERSION, Beacon.KIND, sender, 0, 1, 1, 1.0)
        data = head + msgpack.packb(body)
        return data + sign(KEY, data)

    body: list[object] = [3, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0, 0, [], 1]
    assert decode(signed(body, 3), KEY).message.control == 1  # type: ignore[union-attr]
    for bad_body, sender, reason in (
        (body, 4, "bad_sender"),  # no one speaks for another aircraft
        (body[:-1], 3, "malformed"),  # the layout before `control`
        ([*body[:-1], 5], 3, "malformed"),
    ):
        with pytest.raises(WireError) as err:
            decode(signed(bad_body, sender), KEY)
        assert err.value.reason == reason


def test_a_peer_beaconing_another_control_is_alive_but_not_available() -> None:
    live = Liveness(1, timeout_s=4.0)
    live.on_beacon(beacon(2, 1.0), 1.0)
    live.on_beacon(beacon(3, 1.0, Control.CONSOLE), 1.0)
    assert live.alive(1.5) == {2, 3} and live.available(1.5) == {2}
    live.on_beacon(beacon(3, 0.5), 1.6)  # a late older beacon does not speak for it
    assert live.available(1.7) == {2}
    live.on_beacon(beacon(3, 2.0), 2.0)  # released
    assert live.available(2.1) == {2, 3}
    live.on_beacon(beacon(3, 3.0, Control.FAILSAFE), 3.0)
    live.forget(3)
    live.on_beacon(beacon(3, 4.0), 4.0)  # dropped, heard again: what it said before no longer counts
    assert live.available(4.1) == {2, 3}


def test_an_agent_plans_without_a_peer_beaconing_console_control() -> None:
    agent = CompanionAgent(AgentConfig(1, *ORIGIN))
    for k, (peer, control) in enumerate(((2, Control.SWARM), (3, Control.CONSOLE), (4, Control.SWARM))):
        agent.on_bus(Envelope(peer, 1, k + 1, 1.0, beacon(peer, 1.0, control)), 1.0)
    assert agent.live_members(1.5) == {1, 2, 4}
    agent.on_bus(Envelope(3, 1, 9, 2.0, beacon(3, 2.0)), 2.0)
    assert agent.live_members(2.5) == {1, 2, 3, 4}
