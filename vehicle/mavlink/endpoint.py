"""The vehicle's MAVLink 2 endpoint: bytes in per link, bytes out per link, no sockets inside.

A link is anything that carries bytes to one peer (a TCP connection, a UDP peer address, an
in-memory pipe); the runtime names it with any hashable `link_id`. `receive` feeds a link's own
parser and dispatches each message to its concern (mission, parameters, commands, stream rates,
identity); `poll(now_s)` returns the replies and the telemetry that is due, each message encoded
once and handed to every link that wants it. `now_s` is the clock the peers live in (wall time in
the live runtime, simulated time in lockstep): stream rates and protocol timeouts count in it,
while message timestamps come from the aircraft's simulated time.

The geofence (`vehicle.fence`) arrives as MAV_MISSION_TYPE_FENCE; with FENCE_ENABLE the
endpoint checks it every `FENCE_CHECK_S` simulated seconds while the aircraft is armed in the
air, and on a breach says so (STATUSTEXT CRITICAL) and flies FENCE_ACTION (docs/autopilot.md).

With a `LinkSigning` every frame we send is signed, and every frame received passes its
verifier before any handler sees it (docs/mavlink.md, Signing). SETUP_SIGNING is never obeyed:
the key is the operator's file, not something a peer can change over a link.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Hashable, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Protocol

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.battery import BatteryMonitor, battery_level, failsafe_text
from vehicle.control import HOLD_ON_LAYER_COMMAND, RELEASE_COMMAND
from vehicle.fence import Fence
from vehicle.mavlink import identity
from vehicle.mavlink.authority import ControlAuthority, LayerHold, Sender
from vehicle.mavlink.codec import Encoder, Message, statustext
from vehicle.mavlink.commands import ACCEPTED, Command, FlightCommands, Outcome, denied, mode_from_set_mode
from vehicle.mavlink.framing import FrameParser
from vehicle.mavlink.ftp import FtpServer
from vehicle.mavlink.mission import MissionProtocol
from vehicle.mavlink.params import ParamProtocol
from vehicle.mavlink.signing import LinkSigning
from vehicle.mavlink.streams import STREAM_GROUPS, LinkStreams, interval_request_s
from vehicle.mavlink.telemetry import TelemetrySource
from vehicle.model import AircraftControl, Event, MissionItemReached, Mode, StatusText
from vehicle.strict import strict

M = mavlink2
LinkId = Hashable
BATTERY_CHECK_S = 1.0  # simulated seconds between battery failsafe checks
FENCE_CHECK_S = 0.1  # simulated seconds between fence checks (ArduPlane checks at 10 Hz)
_TYPEMASK_POSITION_IGNORED = (
    M.POSITION_TARGET_TYPEMASK_X_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | M.POSITION_TARGET_TYPEMASK_Z_IGNORE
)
# Commands that steer the aircraft: refused from the companion unless control is SWARM ...
_STEERING = frozenset(
    {
        M.MAV_CMD_COMPONENT_ARM_DISARM,
        M.MAV_CMD_NAV_TAKEOFF,
        M.MAV_CMD_DO_SET_MODE,
        M.MAV_CMD_DO_REPOSITION,
        M.MAV_CMD_DO_CHANGE_SPEED,
        M.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        M.MAV_CMD_MISSION_START,
        M.MAV_CMD_DO_SET_MISSION_CURRENT,
        M.MAV_CMD_NAV_LOITER_UNLIM,
        HOLD_ON_LAYER_COMMAND,
    }
)
# ... and of them, the mode changes and arming that are a takeover when a console's is accepted
_TAKEOVER = _STEERING - {M.MAV_CMD_DO_CHANGE_SPEED, M.MAV_CMD_DO_SET_MISSION_CURRENT}
_MISSION_STEERING = frozenset(
    {
        M.MAVLINK_MSG_ID_MISSION_COUNT,
        M.MAVLINK_MSG_ID_MISSION_ITEM_INT,
        M.MAVLINK_MSG_ID_MISSION_ITEM,
        M.MAVLINK_MSG_ID_MISSION_CLEAR_ALL,
        M.MAVLINK_MSG_ID_MISSION_SET_CURRENT,
    }
)

# What a command sends after its COMMAND_ACK: a message, wire bytes, or a builder of wire bytes
# called after the ack (telemetry packs and signs as it builds).
Reply = Message | bytes | Callable[[], bytes]


class _Paced(Protocol):
    """A protocol with work that spans polls (mission retries, parameter lists, FTP bursts)."""

    @property
    def busy(self) -> bool: ...

    def poll(self, now_s: float) -> Sequence[tuple[LinkId, Message]]: ...


@dataclass(slots=True)
class _Link:
    parser: FrameParser
    streams: LinkStreams


@dataclass(slots=True)
class EndpointStats:
    frames_in: int = 0
    frames_bad: int = 0
    messages_out: int = 0
    handler_errors: int = 0
    last_handler_error: str = ""  # message type and exception of the newest handler error
    setup_signing_ignored: int = 0
    links_refused: int = 0  # datagrams from an unknown peer without one acceptable frame: no link


class MavlinkEndpoint:
    """MAVLink 2 server of one aircraft (system `system_id`, component `component_id`)."""

    def __init__(
        self,
        aircraft: AircraftControl,
        system_id: int,
        component_id: int = 1,
        *,
        epoch_unix_s: float = 0.0,
        signing: LinkSigning | None = None,
        notice: Callable[[str], None] = lambda text: None,
    ) -> None:
        self.signing = signing
        self._notice = notice  # every control change and failsafe, for the runtime's own log
        self._encoder = Encoder(system_id, component_id, None if signing is None else signing.signer)
        mav = self._encoder.mav
        self._mav = mav
        self._aircraft = aircraft
        self.system_id = system_id
        self.component_id = component_id
        self._links: dict[LinkId, _Link] = {}
        self.authority = authority = ControlAuthority(system_id, aircraft.params)
        self.battery = battery = BatteryMonitor()  # the highest battery failsafe level reached
        self._battery_due_s = 0.0
        self._telemetry = TelemetrySource(
            aircraft, self._encoder, epoch_unix_s, lambda: authority.control, lambda: battery.level
        )
        self._stream_ids = self._telemetry.message_ids()
        self.fence = Fence()
        self.fence_breach = ""  # what is breached now ('' inside the fence)
        self.fence_breaches = 0  # breaches this flight (each counted when it starts)
        self._fence_due_s = 0.0
        self._mission = MissionProtocol(aircraft, mav, self._telemetry.mission_current, self.fence)
        self._params = ParamProtocol(aircraft.params, mav)
        self._ftp = FtpServer(aircraft.params, mav)
        self._paced: tuple[_Paced, ...] = (self._mission, self._params, self._ftp)
        self._commands = FlightCommands(aircraft)
        self._replies: list[tuple[LinkId, bytes]] = []  # already encoded, in sending order
        self._next_stream_due_s = -math.inf
        self.stats = EndpointStats()
        handlers: dict[int, Callable[[LinkId, Message, float], None]] = {
            M.MAVLINK_MSG_ID_COMMAND_LONG: self._on_command_long,
            M.MAVLINK_MSG_ID_COMMAND_INT: self._on_command_int,
            M.MAVLINK_MSG_ID_SET_MODE: self._on_set_mode,
            M.MAVLINK_MSG_ID_SET_POSITION_TARGET_GLOBAL_INT: self._on_position_target,
            M.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: self._on_request_data_stream,
            M.MAVLINK_MSG_ID_TIMESYNC: self._on_timesync,
            M.MAVLINK_MSG_ID_SETUP_SIGNING: self._on_setup_signing,
        }
        for msg_id in self._mission.message_ids():
            handlers[msg_id] = self._to_mission
        for msg_id in self._params.message_ids():
            handlers[msg_id] = self._to_params
        for msg_id in self._ftp.message_ids():
            handlers[msg_id] = partial(self._relay, self._ftp.handle)
        self._handlers = handlers

    # links ------------------------------------------------------------------------------------
    def open_link(self, link_id: LinkId) -> None:
        """Start serving a link (idempotent); telemetry flows to it at the default rates."""
        if link_id not in self._links:
            self._add_link(link_id, _Link(FrameParser(self.system_id, self.component_id), LinkStreams()))

    def _add_link(self, link_id: LinkId, link: _Link) -> None:
        self._links[link_id] = link
        self._next_stream_due_s = -math.inf

    def close_link(self, link_id: LinkId) -> None:
        if self._links.pop(link_id, None) is not None:
            self._mission.close_link(link_id)
            self._params.close_link(link_id)
            self._ftp.close_link(link_id)
            self._replies = [(k, m) for k, m in self._replies if k != link_id]

    @property
    def links(self) -> tuple[LinkId, ...]:
        return tuple(self._links)

    # input ------------------------------------------------------------------------------------
    def receive(self, link_id: LinkId, data: bytes, now_s: float, *, admit_only_valid: bool = False) -> bool:
        """Bytes from a link (opened on first use). Garbage is counted and skipped, never raised.

        `admit_only_valid` (a datagram from a peer not yet served): the link opens only if the
        bytes hold a valid MAVLink frame that signing admits, so garbage or, with signing
        required, an unsigned peer is not served telemetry. Whether the link is open after."""
        link = self._links.get(link_id)
        trial = link is None and admit_only_valid
        if link is None:
            link = _Link(FrameParser(self.system_id, self.component_id), LinkStreams())
            if not trial:
                self._add_link(link_id, link)
        parser = link.parser
        bad_before = parser.frames_bad
        messages = parser.feed(data)
        self.stats.frames_bad += parser.frames_bad - bad_before
        verifier = None if self.signing is None else self.signing.verifier
        if trial:
            if verifier is not None:  # the rejected are counted by the verifier
                messages = [m for m in messages if verifier.admit(m.get_msgbuf(), m.get_msgId())]
                verifier = None  # admitted already
            if not messages:
                self.stats.links_refused += 1
                return False
            self._add_link(link_id, link)
        for msg in messages:
            if verifier is not None and not verifier.admit(msg.get_msgbuf(), msg.get_msgId()):
                continue  # counted by the verifier
            self.stats.frames_in += 1
            self.authority.heard(
                (msg.get_srcSystem(), msg.get_srcComponent()), self._aircraft.sim_time_s, now_s
            )
            if not self._addressed_to_us(msg):
                continue
            handler = self._handlers.get(msg.get_msgId())
            if handler is not None:
                try:
                    handler(link_id, msg, now_s)
                except Exception as exc:  # a handler bug must not take the aircraft down (strict: raise)
                    if strict():
                        raise
                    self.stats.handler_errors += 1
                    self.stats.last_handler_error = f"{msg.get_type()}: {exc!r}"
        return True

    def _addressed_to_us(self, msg: Message) -> bool:
        """Targeted at us (or broadcast), and not our own frames echoed back by a loop."""
        if msg.get_srcSystem() == self.system_id and msg.get_srcComponent() == self.component_id:
            return False
        target_system = getattr(msg, "target_system", 0)
        if target_system not in (0, self.system_id):
            return False
        target_component = getattr(msg, "target_component", 0)
        return target_component in (0, self.component_id)

    # output -----------------------------------------------------------------------------------
    def poll(self, now_s: float) -> Sequence[tuple[LinkId, bytes]]:
        """Replies, protocol retries, events and due telemetry as (link_id, wire bytes).

        Cheap when nothing is due (an empty tuple, no allocation), so it can be called every step.
        """
        sim_s = self._aircraft.sim_time_s  # the failsafe counts simulated seconds, as the swarm does
        if sim_s >= self.authority.failsafe_due_s():
            self._failsafe(sim_s, now_s)
        if sim_s >= self._battery_due_s:
            self._check_battery(sim_s)
        if sim_s >= self._fence_due_s:
            self._check_fence(sim_s)
        events = self._aircraft.drain_events()
        streams_due = now_s >= self._next_stream_due_s and bool(self._links)
        protocols = self._paced
        busy = self._mission.busy or self._params.busy or self._ftp.busy  # no generator: this is hot
        if not (events or self._replies or streams_due or busy):
            return ()
        out = self._replies
        self._replies = []
        pack = self._encoder.pack
        for protocol in protocols:  # work spanning polls: retries, lists, bursts
            if protocol.busy:
                for link_id, msg in protocol.poll(now_s):
                    out.append((link_id, pack(msg)))
        if events:
            self._broadcast_events(events, out)
        if streams_due:
            self._poll_streams(now_s, out)
        self.stats.messages_out += len(out)
        return out

    def next_due_s(self) -> float:
        """When `poll` next has something to send without new input: -inf while replies wait or
        a protocol is mid-transfer, else the next telemetry slot (inf with no links). The
        failsafe deadline is in simulated seconds and not part of it: the runtimes poll at least
        every 0.1 simulated s (vehicle.live), every tick in lockstep."""
        if self._replies or self._mission.busy or self._params.busy or self._ftp.busy:
            return -math.inf
        return self._next_stream_due_s if self._links else math.inf

    # control ----------------------------------------------------------------------------------
    def _failsafe(self, sim_s: float, now_s: float) -> None:
        """Companion lost (armed, in the air): fly the failsafe action on this aircraft's layer."""
        hold = self.authority.failsafe(sim_s, self._aircraft.state(), now_s)
        if hold is None:
            return
        self._announce("failsafe: companion lost", M.MAV_SEVERITY_WARNING)
        self._fly_failsafe(hold)

    def _check_battery(self, sim_s: float) -> None:
        """Every BATTERY_CHECK_S while armed in the air: a battery failsafe level reached for the
        first time is said in ArduPilot's words and its action flown on this aircraft's layer."""
        self._battery_due_s = (math.floor(sim_s / BATTERY_CHECK_S) + 1.0) * BATTERY_CHECK_S
        s = self._aircraft.state()
        if not (s.armed and s.in_air):
            return
        authority = self.authority
        left_mah = authority.param("BATT_CAPACITY") - s.battery_consumed_mah
        level = self.battery.update(
            battery_level(left_mah, s.battery_voltage_v, authority.battery_thresholds())
        )
        if level is None:
            return
        text = failsafe_text(level, s.battery_voltage_v, s.battery_consumed_mah)
        hold = authority.battery_failsafe(level)
        self._announce(text, M.MAV_SEVERITY_WARNING, control=hold is not None)
        if hold is not None:
            self._fly_failsafe(hold)

    def _check_fence(self, sim_s: float) -> None:
        """Every FENCE_CHECK_S, armed in the air with FENCE_ENABLE: a new breach is said
        (CRITICAL) and FENCE_ACTION flown once; the next needs the aircraft back inside first."""
        self._fence_due_s = (math.floor(sim_s / FENCE_CHECK_S) + 1.0) * FENCE_CHECK_S
        param = self.authority.param
        if param("FENCE_ENABLE") < 1.0:
            self.fence_breach = ""
            return
        s = self._aircraft.state()
        if not (s.armed and s.in_air):
            self.fence.floor_armed = False
            self.fence_breach = ""
            return
        was = self.fence_breach
        self.fence_breach = self.fence.breach(
            self._aircraft.home,
            s.lat_deg,
            s.lon_deg,
            s.alt_rel_m,
            param("FENCE_ALT_MIN"),
            param("FENCE_ALT_MAX"),
        )
        if not self.fence_breach or was:
            return
        self.fence_breaches += 1
        hold = self.authority.fence_failsafe()
        action = "; RTL" if hold is not None else ""
        self._announce(
            f"fence breach: {self.fence_breach}{action}", M.MAV_SEVERITY_CRITICAL, control=hold is not None
        )
        if hold is not None:
            self._fly_failsafe(hold)

    def _fly_failsafe(self, hold: LayerHold) -> None:
        """Fly a failsafe's hold on this aircraft's layer (the plain mode if the layer is refused)."""
        flown = self._aircraft.hold_on_layer(hold.mode, hold.alt_rel_m, hold.radius_m)
        if not flown.accepted:  # e.g. a layer out of the aircraft's range: the plain mode still
            self._announce(f"failsafe: {flown.reason}; plain {hold.mode.name}", M.MAV_SEVERITY_WARNING)
            self._aircraft.set_mode(hold.mode)

    def _announce(self, text: str, severity: int = M.MAV_SEVERITY_NOTICE, control: bool = True) -> None:
        """A control change: its STATUSTEXT and (`control`) SW_CTRL at once to every link ('' = no change)."""
        if not text:
            return
        self._notice(text)
        msgs = [statustext(self._mav, severity, text)]
        if control:
            msgs.append(self._telemetry.control_value())
        for msg in msgs:
            data = self._encoder.pack(msg)
            self._replies.extend((link_id, data) for link_id in self._links)

    def _steered(self, sender: Sender, what: str) -> None:
        self._announce(self.authority.steered(sender, what))

    def _mode_name(self) -> str:
        return Mode(self._aircraft.state().mode).name

    def _broadcast_events(self, events: list[Event], out: list[tuple[LinkId, bytes]]) -> None:
        for event in events:
            if isinstance(event, MissionItemReached):
                msg = self._mav.mission_item_reached_encode(event.seq)
            elif isinstance(event, StatusText):
                msg = statustext(self._mav, event.severity, event.text)
            else:
                continue
            data = self._encoder.pack(msg)
            for link_id in self._links:
                out.append((link_id, data))

    def _poll_streams(self, now_s: float, out: list[tuple[LinkId, bytes]]) -> None:
        """Due telemetry on every link; a message due on several links is encoded once."""
        telemetry = self._telemetry
        telemetry.refresh()
        stats = self.stats
        received = stats.frames_in + stats.frames_bad
        telemetry.comm_drop_rate = stats.frames_bad / received if stats.frames_bad else 0.0
        encoded: dict[int, bytes] = {}
        next_due = math.inf
        for link_id, link in self._links.items():
            streams = link.streams
            for msg_id in streams.take_all_due(now_s):
                data = encoded.get(msg_id)
                if data is None:
                    data = encoded[msg_id] = telemetry.build(msg_id)
                if data:
                    out.append((link_id, data))
            due = streams.earliest_due_s()
            if due < next_due:
                next_due = due
        self._next_stream_due_s = next_due

    def _reply(self, link_id: LinkId, msg: Message | bytes) -> None:
        data = msg if isinstance(msg, bytes) else self._encoder.pack(msg)
        self._replies.append((link_id, data))

    # handlers ---------------------------------------------------------------------------------
    def _relay(
        self,
        handle: Callable[[LinkId, Message, float], list[Message]],
        link_id: LinkId,
        msg: Message,
        now_s: float,
    ) -> None:
        """A protocol's replies go back on the link the request came from."""
        for reply in handle(link_id, msg, now_s):
            self._reply(link_id, reply)

    def _to_mission(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        """Mission messages; the companion's changes are refused while it does not control the
        aircraft, and a mission stored from anyone else is a takeover."""
        msg_id = msg.get_msgId()
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg_id in _MISSION_STEERING:
            refused, reason = self.authority.refusal(sender)
            if refused:
                self._mission.abort_upload(sender)
                if msg_id != M.MAVLINK_MSG_ID_MISSION_SET_CURRENT:  # it has no ack
                    mtype = getattr(msg, "mission_type", M.MAV_MISSION_TYPE_MISSION)
                    self._reply(link_id, self._mav.mission_ack_encode(*sender, M.MAV_MISSION_DENIED, mtype))
                if reason:
                    self._reply(link_id, statustext(self._mav, M.MAV_SEVERITY_WARNING, reason))
                return
        self._relay(self._mission.handle, link_id, msg, now_s)
        stored_by = self._mission.stored_by
        while stored_by:
            self._steered(stored_by.pop(0), "mission")

    def _to_params(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        """Parameter replies; the PARAM_VALUE answering a PARAM_SET goes to every link (spec), so
        all consoles see the value now in force."""
        is_set = msg.get_msgId() == M.MAVLINK_MSG_ID_PARAM_SET
        for reply in self._params.handle(link_id, msg, now_s):
            if is_set and reply.get_msgId() == M.MAVLINK_MSG_ID_PARAM_VALUE:
                data = self._encoder.pack(reply)
                self._replies.extend((other, data) for other in self._links)
            else:
                self._reply(link_id, reply)

    def _on_command_long(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        self._command(link_id, msg, Command.from_long(msg))

    def _on_command_int(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        self._command(link_id, msg, Command.from_int(msg))

    def _command(self, link_id: LinkId, msg: Message, cmd: Command) -> None:
        """Run a command; COMMAND_ACK first, then whatever it asked for (ArduPilot's order)."""
        number = cmd.command
        extra: list[Reply] = []
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        if number in _STEERING:
            refused, reason = self.authority.refusal(sender)
            if refused:
                self._ack(link_id, msg, number, Outcome(M.MAV_RESULT_DENIED, reason))
                return
        if number == RELEASE_COMMAND:
            result, text = self.authority.release(sender, cmd.param1)
            accepted = result == M.MAV_RESULT_ACCEPTED
            self._ack(link_id, msg, number, Outcome(result, "" if accepted else text))
            self._announce(text if accepted else "")
            return
        if number in (M.MAV_CMD_REQUEST_MESSAGE, M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
            outcome = self._request_message(cmd, extra)
        elif number == M.MAV_CMD_GET_HOME_POSITION:
            home_request = Command(number, M.MAVLINK_MSG_ID_HOME_POSITION, 0, 0, 0, 0, 0, 0)
            outcome = self._request_message(home_request, extra)
        elif number == M.MAV_CMD_SET_MESSAGE_INTERVAL:
            outcome = self._set_interval(link_id, cmd)
        elif number == M.MAV_CMD_GET_MESSAGE_INTERVAL:
            outcome = self._get_interval(link_id, cmd, extra)
        elif number == HOLD_ON_LAYER_COMMAND:
            outcome = self._hold_on_layer(cmd.param1)
        else:
            outcome = self._commands.execute(cmd)
            if number == M.MAV_CMD_DO_SET_MISSION_CURRENT and outcome.result == M.MAV_RESULT_ACCEPTED:
                extra.append(self._telemetry.mission_current())
        self._ack(link_id, msg, number, outcome)
        for reply in extra:  # after the ack, so each is signed (and so stamped) after it
            self._reply(link_id, reply() if callable(reply) else reply)
        if number in _TAKEOVER and outcome.result == M.MAV_RESULT_ACCEPTED:
            if number == M.MAV_CMD_COMPONENT_ARM_DISARM:
                self._steered(sender, "arm" if cmd.param1 == 1.0 else "disarm")
            else:
                self._steered(sender, self._mode_name())

    def _hold_on_layer(self, mode_number: float) -> Outcome:
        """RTL or LOITER on this aircraft's own layer and circle (`vehicle.control`)."""
        if mode_number not in (Mode.RTL, Mode.LOITER):
            return Outcome(M.MAV_RESULT_DENIED, "hold on layer: param1 must be 11 RTL or 12 LOITER")
        hold = self.authority.layer(Mode(int(mode_number)))
        result = self._aircraft.hold_on_layer(hold.mode, hold.alt_rel_m, hold.radius_m)
        return (
            Outcome(M.MAV_RESULT_ACCEPTED) if result.accepted else Outcome(M.MAV_RESULT_FAILED, result.reason)
        )

    def _ack(self, link_id: LinkId, msg: Message, command: int, outcome: Outcome) -> None:
        ack = self._mav.command_ack_encode(
            command, outcome.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self._reply(link_id, ack)
        if outcome.reason:
            self._reply(link_id, statustext(self._mav, M.MAV_SEVERITY_WARNING, outcome.reason))

    def _request_message(self, cmd: Command, extra: list[Reply]) -> Outcome:
        """REQUEST_MESSAGE (param1 = id) and the older REQUEST_AUTOPILOT_CAPABILITIES."""
        if cmd.command == M.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            msg_id = M.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        elif math.isfinite(cmd.param1):
            msg_id = int(cmd.param1)
        else:
            return denied("request message: bad id")
        if msg_id == M.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            extra.append(identity.autopilot_version(self._mav, self.system_id))
        elif self._telemetry.can_build(msg_id):
            self._telemetry.refresh()
            if not self._telemetry.build(msg_id):
                return Outcome(M.MAV_RESULT_FAILED, f"request message: {msg_id} cannot be encoded now")
            extra.append(partial(self._telemetry.build, msg_id))  # packed (signed) after the ack
        else:
            return denied(f"request message: {msg_id} not available")
        return ACCEPTED

    def _set_interval(self, link_id: LinkId, cmd: Command) -> Outcome:
        msg_id = int(cmd.param1) if math.isfinite(cmd.param1) else -1
        if not self._telemetry.can_build(msg_id):
            return denied(f"message interval: {msg_id} not streamed")
        interval_s = interval_request_s(msg_id, cmd.param2)
        if interval_s is None:
            return denied("message interval: bad interval")
        self._links[link_id].streams.set_interval(msg_id, interval_s)
        self._next_stream_due_s = -math.inf
        return ACCEPTED

    def _get_interval(self, link_id: LinkId, cmd: Command, extra: list[Reply]) -> Outcome:
        msg_id = int(cmd.param1) if math.isfinite(cmd.param1) else -1
        if not 0 <= msg_id <= 0xFFFF:
            return denied("message interval: bad id")
        interval_s = self._links[link_id].streams.interval_s(msg_id)
        extra.append(self._mav.message_interval_encode(msg_id, int(interval_s * 1e6) if interval_s else -1))
        return ACCEPTED

    def _on_set_mode(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        sender = (msg.get_srcSystem(), msg.get_srcComponent())
        refused, reason = self.authority.refusal(sender)
        if refused:
            self._ack(link_id, msg, M.MAVLINK_MSG_ID_SET_MODE, Outcome(M.MAV_RESULT_DENIED, reason))
            return
        outcome = self._commands.set_mode(mode_from_set_mode(msg.base_mode, msg.custom_mode))
        self._ack(link_id, msg, M.MAVLINK_MSG_ID_SET_MODE, outcome)
        if outcome.result == M.MAV_RESULT_ACCEPTED:
            self._steered(sender, self._mode_name())

    def _on_position_target(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        if msg.type_mask & _TYPEMASK_POSITION_IGNORED:
            return  # velocity/acceleration-only targets are not supported; no ack exists for this message
        refused, reason = self.authority.refusal((msg.get_srcSystem(), msg.get_srcComponent()))
        if refused:
            if reason:
                self._reply(link_id, statustext(self._mav, M.MAV_SEVERITY_WARNING, reason))
            return
        lat_deg, lon_deg = msg.lat_int / 1e7, msg.lon_int / 1e7
        outcome = self._commands.goto_global(lat_deg, lon_deg, msg.alt, msg.coordinate_frame)
        if outcome.reason:
            self._reply(link_id, statustext(self._mav, M.MAV_SEVERITY_WARNING, outcome.reason))

    def _on_request_data_stream(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        group = STREAM_GROUPS.get(msg.req_stream_id)
        if group is None:
            return
        rate_hz = float(msg.req_message_rate) if msg.start_stop else 0.0
        self._links[link_id].streams.set_rate(group, rate_hz)
        self._next_stream_due_s = -math.inf

    def _on_setup_signing(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        self.stats.setup_signing_ignored += 1

    def _on_timesync(self, link_id: LinkId, msg: Message, now_s: float) -> None:
        if msg.tc1 == 0:  # a request; tc1 != 0 would be a reply to a sync we never start
            self._reply(link_id, identity.timesync_reply(self._mav, msg.ts1, now_s))
