"""Test helpers for the MAVLink endpoint: a kinematic stand-in aircraft and an in-memory client.

`KinematicAircraft` is a STAND-IN, not the real vehicle: a point mass that turns toward its target
at a fixed rate, used only by the fast unit tests of the protocol core (they check bytes and state
machines, not flight). Tests that must show real flight use `vehicle.aircraft.Aircraft` (JSBSim).
`Client`: real pymavlink on an in-memory link; live: vehicle processes (consoles: tests/consoles.py).
"""

from __future__ import annotations

import contextlib
import math
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import (
    CommandResult,
    Event,
    Home,
    MissionItem,
    MissionItemReached,
    Mode,
    NavStatus,
    ParamSpec,
    VehicleState,
)

M = mavlink2
EARTH_RADIUS_M = 6_371_000.0


class DictParams:
    """A ParamStore over a dict, with ranges (the real one is vehicle.params)."""

    def __init__(self, specs: Sequence[ParamSpec]) -> None:
        self._specs = list(specs)
        self._by_name = {s.name: s for s in specs}
        self.values = {s.name: s.default for s in specs}

    def specs(self) -> Sequence[ParamSpec]:
        return self._specs

    def get(self, name: str) -> float:
        return self.values[name]

    def set(self, name: str, value: float) -> bool:
        spec = self._by_name.get(name)
        if spec is None or not spec.min <= value <= spec.max:
            return False
        self.values[name] = value
        return True


STANDIN_PARAMS = [
    ParamSpec("AIRSPEED_CRUISE", 30.0, 18.0, 45.0, "cruise airspeed m/s"),
    ParamSpec("TURN_RADIUS_M", 300.0, 50.0, 2000.0, "turn radius m"),
    ParamSpec("WP_RADIUS_M", 60.0, 5.0, 500.0, "waypoint acceptance radius m"),
    ParamSpec("GUID_PERIOD_MS", 100.0, 10.0, 1000.0, "guidance period", integer=True),
]


@dataclass
class KinematicAircraft:
    """STAND-IN aircraft: kinematic point mass, enough to exercise the protocol in unit tests."""

    home: Home = field(default_factory=lambda: Home(47.0, 8.0, 400.0))
    params: DictParams = field(default_factory=lambda: DictParams(STANDIN_PARAMS))
    _state: VehicleState = field(default_factory=VehicleState)
    _mission: list[MissionItem] = field(default_factory=list)
    _current: int = 0
    _target: tuple[float, float] | None = None
    _events: list[Event] = field(default_factory=list)
    airspeed_mps: float = 30.0

    def __post_init__(self) -> None:
        s = self._state
        s.lat_deg, s.lon_deg, s.alt_msl_m = self.home.lat_deg, self.home.lon_deg, self.home.alt_msl_m + 300
        s.alt_rel_m, s.in_air, s.heading_deg, s.airspeed_mps = 300.0, True, 90.0, 30.0

    def step(self, now_s: float) -> None:
        s = self._state
        dt = now_s - s.time_s
        if dt <= 0:
            return
        s.time_s = now_s
        target = self._active_target()
        if target is not None:
            bearing = math.degrees(math.atan2(*self._offset_m(target)))
            err = (bearing - s.heading_deg + 540.0) % 360.0 - 180.0
            s.heading_deg = (s.heading_deg + max(-6.0 * dt, min(6.0 * dt, err))) % 360.0
        dist = self.airspeed_mps * dt
        s.ve_mps = self.airspeed_mps * math.sin(math.radians(s.heading_deg))
        s.vn_mps = self.airspeed_mps * math.cos(math.radians(s.heading_deg))
        s.lat_deg += math.degrees(dist * math.cos(math.radians(s.heading_deg)) / EARTH_RADIUS_M)
        east_m = dist * math.sin(math.radians(s.heading_deg))
        s.lon_deg += math.degrees(east_m / (EARTH_RADIUS_M * math.cos(math.radians(s.lat_deg))))
        s.yaw_rad = math.radians(s.heading_deg)
        s.groundspeed_mps = s.airspeed_mps = self.airspeed_mps
        if target is not None and self._distance_m(target) < self.params.get("WP_RADIUS_M"):
            self._reached()

    def _active_target(self) -> tuple[float, float] | None:
        mode = self._state.mode
        if mode == Mode.GUIDED:
            return self._target
        if mode == Mode.RTL:
            return (self.home.lat_deg, self.home.lon_deg)
        if mode == Mode.AUTO and 0 < self._current < len(self._mission):
            item = self._mission[self._current]
            return (item.lat_deg, item.lon_deg)
        return None

    def _reached(self) -> None:
        if self._state.mode == Mode.AUTO:
            self._events.append(MissionItemReached(self._current))
            self._current = min(self._current + 1, len(self._mission) - 1)

    def _offset_m(self, target: tuple[float, float]) -> tuple[float, float]:
        s = self._state
        east = math.radians(target[1] - s.lon_deg) * EARTH_RADIUS_M * math.cos(math.radians(s.lat_deg))
        north = math.radians(target[0] - s.lat_deg) * EARTH_RADIUS_M
        return east, north

    def _distance_m(self, target: tuple[float, float]) -> float:
        return math.hypot(*self._offset_m(target))

    @property
    def sim_time_s(self) -> float:
        return self._state.time_s

    def state(self) -> VehicleState:
        return self._state

    def nav_status(self) -> NavStatus:
        target = self._active_target()
        return NavStatus(wp_dist_m=self._distance_m(target) if target else 0.0, xtrack_error_m=1.5)

    def arm(self, armed: bool, force: bool = False) -> CommandResult:
        self._state.armed = armed
        return CommandResult.ok()

    def set_mode(self, mode: Mode) -> CommandResult:
        if mode == Mode.AUTO and len(self._mission) < 2:
            return CommandResult.denied("no mission")
        self._state.mode = mode
        if mode == Mode.AUTO and self._current == 0:
            self._current = 1
        return CommandResult.ok()

    def takeoff(self, alt_rel_m: float | None = None) -> CommandResult:
        return CommandResult.denied("already flying")

    def set_mission(self, items: Sequence[MissionItem]) -> CommandResult:
        self._mission = list(items)
        self._current = 0
        return CommandResult.ok()

    def mission(self) -> list[MissionItem]:
        return list(self._mission)

    @property
    def mission_current(self) -> int:
        return self._current

    def set_mission_current(self, seq: int) -> CommandResult:
        if not 0 <= seq < len(self._mission):
            return CommandResult.denied("no such item")
        self._current = seq
        return CommandResult.ok()

    def goto(self, lat_deg: float, lon_deg: float, alt_rel_m: float) -> CommandResult:
        self._target = (lat_deg, lon_deg)
        return CommandResult.ok()

    def set_airspeed(self, airspeed_mps: float) -> CommandResult:
        if not 15.0 <= airspeed_mps <= 45.0:
            return CommandResult.denied("airspeed out of range")
        self.airspeed_mps = airspeed_mps
        return CommandResult.ok()

    def drain_events(self) -> list[Event]:
        events, self._events = self._events, []
        return events


class Client:
    """A pymavlink peer on an in-memory link to an endpoint (system 255, component 190 = the gcs)."""

    def __init__(self, endpoint: MavlinkEndpoint, link_id: object = "gcs", system_id: int = 255) -> None:
        self.endpoint = endpoint
        self.link_id = link_id
        self.mav = M.MAVLink(None, system_id, 190)
        self.parser = M.MAVLink(None, system_id, 190)
        self.parser.robust_parsing = True
        self.received: list[M.MAVLink_message] = []
        endpoint.open_link(link_id)

    def send(self, msg: M.MAVLink_message, now_s: float) -> None:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.endpoint.receive(self.link_id, bytes(data), now_s)

    def pump(self, out: list[tuple[object, bytes]]) -> list[M.MAVLink_message]:
        """Decode the bytes addressed to this link from an endpoint poll()."""
        got: list[M.MAVLink_message] = []
        for link, data in out:
            if link == self.link_id:
                got.extend(self.parser.parse_buffer(data) or [])
        self.received.extend(got)
        return got

    def exchange(self, msg: M.MAVLink_message | None, now_s: float) -> list[M.MAVLink_message]:
        if msg is not None:
            self.send(msg, now_s)
        return self.pump(self.endpoint.poll(now_s))


def of_type(messages: Sequence[M.MAVLink_message], name: str) -> list[M.MAVLink_message]:
    return [m for m in messages if m.get_type() == name]


# ---------------------------------------------------------------------------------------------
# A real `python -m vehicle` process on loopback, for the live tests.

ROOT = Path(__file__).resolve().parents[1]


def tcp_port(vehicle_id: int) -> int:
    return 5760 + 10 * (vehicle_id - 1)


def udp_port(vehicle_id: int) -> int:
    return 14600 + vehicle_id


@dataclass
class VehicleProcess:
    """A running vehicle subprocess; `returncode` is set once it has been stopped."""

    vehicle_id: int
    proc: subprocess.Popen[str]
    returncode: int | None = None
    stderr: str = ""

    @property
    def tcp(self) -> str:
        return f"tcp:127.0.0.1:{tcp_port(self.vehicle_id)}"


def _wait_for_port(vp: VehicleProcess, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if vp.proc.poll() is not None:
            _, err = vp.proc.communicate()
            raise RuntimeError(f"vehicle {vp.vehicle_id} exited early: {err.strip()}")
        try:
            with socket.create_connection(("127.0.0.1", tcp_port(vp.vehicle_id)), timeout=0.5):
                return
        except OSError:
            time.sleep(0.05)  # polling a port that is not open yet; bounded by the deadline
    raise TimeoutError(f"vehicle {vp.vehicle_id} did not open its TCP port in {timeout_s} s")


@contextlib.contextmanager
def vehicle_process(
    vehicle_id: int, *extra: str, speedup: float = 8.0, stop_signal: int = signal.SIGTERM
) -> Iterator[VehicleProcess]:
    """Start `python -m vehicle` airborne at 300 m; signal (then kill) it on exit, never orphaned."""
    cmd = [
        sys.executable,
        "-m",
        "vehicle",
        "--id",
        str(vehicle_id),
        "--speedup",
        str(speedup),
        "--airborne-alt",
        "300",
        "--status-every",
        "0",
        *extra,
    ]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    vp = VehicleProcess(vehicle_id, proc)
    try:
        _wait_for_port(vp, 60.0)
        yield vp
    finally:
        if proc.poll() is None:
            proc.send_signal(stop_signal)
        try:
            _, vp.stderr = proc.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            _, vp.stderr = proc.communicate()
        vp.returncode = proc.returncode
