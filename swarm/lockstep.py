"""The lockstep runtime: a whole swarm in one process on a simulated clock.

Real vehicles (JSBSim + autopilot + MAVLink endpoint) and real companions exchange real
encoded bytes: MAVLink frames over in-memory links, signed swarm-bus frames over the in-memory
medium with the scenario's seeded faults. The ground station is the ground station's own object
(`station.ground.GroundStation`, the one `swarm up` runs): the scenario is started on it at
time 0, every tick it takes what the bus brought and returns what is due, holding each
formation `hold_s` before the next command while the formation error is measured. The
network is this shell's medium, so a faults command is carried out there (from the tick it
is issued), not by the companions. Deterministic for a given
scenario and seed (no wall clock enters the simulation). With `mavlink_signing` every vehicle
requires signed MAVLink and every companion signs, on signing clocks at epoch + simulated time.
"""

from __future__ import annotations

import heapq
import itertools
import random
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.flight import FlightTuning
from companion.net.bus import SwarmBus
from companion.net.commands import Avoid, Drop, Faults, Formation, Order
from companion.net.faults import FaultModel
from companion.net.kinds import CommandState
from companion.net.memory import MemoryMedium
from companion.net.messages import GCS_ID
from companion.planning.types import Kinematics
from companion.shared_work import SharedWork
from station.director import Director, Timing, Tracked
from station.figures import formation_error
from station.ground import GroundStation
from station.scenario import ProcessFault, Scenario
from station.separation import SeparationMonitor
from vehicle.aircraft import Aircraft
from vehicle.control import Control
from vehicle.geo import LocalFrame
from vehicle.kinematic import KinematicAircraft
from vehicle.mavlink.endpoint import MavlinkEndpoint
from vehicle.mavlink.framing import split_frames
from vehicle.mavlink.signing import LinkSigning, SigningMode, key_from_passphrase
from vehicle.mavlink.tlog import RotatingTlog
from vehicle.model import InitialState, Mode

COLLISION_M = 5.0  # closer than this (3-D, about a wingspan plus margin) counts as a collision
COMPANION_LINK = "companion"
TLOG_LINK = "tlog"
CONSOLE_LINK = "console"  # a console's link to a vehicle (process fault `console_takeover`)
CONSOLE_COMPONENT = 190  # MAV_COMP_ID_MISSIONPLANNER, as QGroundControl and MAVProxy send
LOCKSTEP_KEY = b"lockstep-run-key-not-secret"
LOCKSTEP_MAVLINK_KEY = key_from_passphrase("lockstep-mavlink-passphrase-not-secret")
TLOG_MAX_BYTES = 1 << 30  # per aircraft and run; hours of telemetry, a cap should a run go on


@dataclass(frozen=True, slots=True)
class RunOptions:
    seed: int = 0
    out_dir: Path | None = None
    wind_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    toa_loop: bool = True
    hold_s: float = 60.0
    tick_s: float = 0.1
    max_time_s: float = 3600.0
    epoch_unix_s: float = 1_767_225_600.0  # 2026-01-01T00:00:00Z: tlog times line up across runs
    airframe: Literal["jsbsim", "kinematic"] = "jsbsim"  # kinematic: the fast point-mass stand-in
    mavlink_signing: bool = False  # every vehicle requires signed MAVLink; companions sign


@dataclass(slots=True)
class Node:
    """One aircraft: vehicle, its MAVLink endpoint, its companion and its bus port."""

    id: int
    aircraft: Aircraft | KinematicAircraft
    endpoint: MavlinkEndpoint
    agent: CompanionAgent
    bus: SwarmBus
    tlog: RotatingTlog | None
    alive: bool = True  # False: the aircraft is lost (vehicle and companion gone)
    vehicle_alive: bool = True  # False: the vehicle stopped answering, its companion runs on
    companion_alive: bool = True  # False: the companion process is down, its vehicle flies on


@dataclass(slots=True)
class CommandRecord:
    """One command as flown: the director's view of it and what the runtime measured."""

    tracked: Tracked
    formation: Formation | None  # the formation flown once it is done (a drop: the last one)
    hold_errors_m: list[float] = field(default_factory=list)
    at_completion_m: list[float] = field(default_factory=list)

    @property
    def command(self) -> str:
        return self.tracked.spec.command

    @property
    def members(self) -> tuple[int, ...]:
        return tuple(sorted(self.tracked.members))

    @property
    def status(self) -> str:
        return self.tracked.state

    @property
    def completed_at_s(self) -> float | None:
        t = self.tracked
        return t.ended_s if t.state in (CommandState.DONE, CommandState.FAILED) else None


class LockstepRun:
    """Builds the swarm of a scenario and runs its timeline; `run()` returns the raw records."""

    def __init__(self, scenario: Scenario, options: RunOptions) -> None:
        self.scenario = scenario
        self.options = options
        ac = scenario.aircraft
        self.kin = Kinematics(ac.speed_mps, ac.turn_radius_m, ac.max_turn_deg)
        self.frame = LocalFrame(scenario.origin.lat, scenario.origin.lon)
        # the run option, when given, overrides the scenario's wind
        given = options.wind_ned_mps
        self.wind_ned_mps = given if any(given) else scenario.environment.wind_ned_mps()
        self.medium = MemoryMedium(FaultModel(rng=random.Random(options.seed)))  # faults: by command
        self.gcs = SwarmBus.memory(self.medium, node_id=GCS_ID, key=LOCKSTEP_KEY, boot_s=0.0)
        self.now_s = 0.0
        self.shared_work = SharedWork()  # plans and message readings every companion would repeat
        self.nodes = [self._make_node(i + 1) for i in range(ac.count)]
        schedule = self.nodes[0].agent.schedule
        self.station = GroundStation((n.id for n in self.nodes), Timing(schedule, dwell_s=options.hold_s))
        self.station.start(scenario, 0.0, start_s=0.0)
        self.records: list[CommandRecord] = []
        self.samples: list[tuple[float, np.ndarray]] = []  # (time, n x 3 positions, NaN when gone)
        self.min_separation_m = float("inf")
        self.close_pairs: set[tuple[int, int]] = set()  # pairs that came within COLLISION_M
        # the separation rule (horizontal or vertical minimum), overall and per command in effect
        self.separation = SeparationMonitor(ac.safe_distance_m, ac.vertical_separation_m)
        self.obstacles = np.zeros((0, 3))  # (x, y, radius) of the active avoid command
        self.min_clearance_m = float("inf")
        self.violations: set[tuple[int, int]] = set()  # (aircraft, obstacle) that met inside
        self._events: list[tuple[float, int, Callable[[LockstepRun], None]]] = []
        self._event_seq = itertools.count()  # ties at one time run in the order scheduled
        for fault in scenario.process_faults:
            self._schedule_process_fault(fault)

    def _make_node(self, aircraft_id: int) -> Node:
        sc = self.scenario
        ac = sc.aircraft
        if ac.initial is not None:
            x, y = ac.initial.positions[aircraft_id - 1]
            h = ac.initial.heading_deg
            heading = h[aircraft_id - 1] if isinstance(h, list) else h
            airborne: float | None = ac.altitude_m
        else:
            assert ac.launch is not None  # the scenario schema demands one of the two
            (x, y), heading, airborne = ac.launch.point, ac.launch.heading_deg, None  # on the catapult
        lat, lon = self.frame.to_geodetic(x, y)
        airframe = KinematicAircraft if self.options.airframe == "kinematic" else Aircraft
        aircraft = airframe(
            InitialState(
                lat_deg=lat,
                lon_deg=lon,
                alt_msl_m=sc.origin.alt_m,
                heading_deg=heading,
                airborne_alt_rel_m=airborne,
                speed_mps=ac.speed_mps,
            )
        )
        if any(self.wind_ned_mps):
            aircraft.set_wind_ned(*self.wind_ned_mps)
        turbulence = sc.environment.turbulence
        if turbulence is not None:
            aircraft.set_turbulence(turbulence.for_aircraft(aircraft_id, self.options.seed))
        epoch = self.options.epoch_unix_s
        endpoint = MavlinkEndpoint(aircraft, aircraft_id, epoch_unix_s=epoch, signing=self._mavlink_signing())
        endpoint.open_link(COMPANION_LINK)
        tlog = None
        if self.options.out_dir is not None:
            endpoint.open_link(TLOG_LINK)
            tlog = RotatingTlog(self.options.out_dir / "tlogs", aircraft_id, TLOG_MAX_BYTES, keep_files=1)
        config = AgentConfig(
            aircraft_id=aircraft_id,
            origin_lat_deg=sc.origin.lat,
            origin_lon_deg=sc.origin.lon,
            kin=self.kin,
            altitude_m=ac.altitude_m,
            tuning=FlightTuning(toa_loop=self.options.toa_loop),
        )
        agent = CompanionAgent(config, mavlink_signing=self._mavlink_signing(), shared=self.shared_work)
        bus = SwarmBus.memory(self.medium, node_id=aircraft_id, key=LOCKSTEP_KEY, boot_s=0.0)
        return Node(aircraft_id, aircraft, endpoint, agent, bus, tlog)

    # ------------------------------------------------------------------ loop
    def run(self, progress: Callable[[float, str], None] | None = None) -> None:
        opts = self.options
        station, director = self.station, self.director
        tick = opts.tick_s
        step = 0
        for order in station.step(0.0):  # the timeline's first command goes out at scenario time 0
            self._issue(order, 0.0)
        while True:
            step += 1
            self.now_s = t = step * tick
            while self._events and self._events[0][0] <= t:
                heapq.heappop(self._events)[2](self)
            self._step_swarm(t)
            self._collect_gcs(t)
            last = self.records[-1] if self.records else None
            done_s = last.completed_at_s if last is not None else None
            if (
                last is not None
                and done_s is not None
                and t <= done_s + opts.hold_s
                and step % round(1 / tick) == 0
            ):
                last.hold_errors_m.extend(self._formation_errors(last))
            for order in station.step(t):
                self._issue(order, t)
            if (director.idle and t >= director.last_end_s + opts.hold_s) or t >= opts.max_time_s:
                break
            if progress is not None and step % round(1.0 / tick) == 0:
                active = director.commands[director.active] if director.active is not None else None
                progress(t, active.spec.command if active is not None else "")
        for node in self.nodes:
            if node.tlog is not None:
                node.tlog.close()

    @property
    def director(self) -> Director:
        return self.station.director

    def schedule(self, at_s: float, event: Callable[[LockstepRun], None]) -> None:
        """Run `event(self)` once the simulated clock reaches at_s (fault injection in tests)."""
        heapq.heappush(self._events, (at_s, next(self._event_seq), event))

    def _schedule_process_fault(self, fault: ProcessFault) -> None:
        i = fault.aircraft
        if fault.fault == "aircraft_lost":
            self.schedule(fault.at_s, lambda run: run.lose_aircraft(i))
        elif fault.fault == "vehicle_silent":
            self.schedule(fault.at_s, lambda run: run.fail_vehicle(i))
        elif fault.fault == "companion_lost":
            self.schedule(fault.at_s, lambda run: run.stop_companion(i))
        elif fault.fault == "console_takeover":
            self.schedule(fault.at_s, lambda run: run.console_takeover(i))
        else:
            self.schedule(fault.at_s, lambda run: run.stop_companion(i))
            self.schedule(fault.at_s + fault.restart_after_s, lambda run: run.restart_companion(i))

    def lose_aircraft(self, aircraft_id: int) -> None:
        """The whole aircraft is gone (vehicle and companion), without any command."""
        node = self.nodes[aircraft_id - 1]
        node.alive = False
        node.bus.close()

    def stop_companion(self, aircraft_id: int) -> None:
        """The companion process dies (its vehicle flies on, its bus port is gone)."""
        node = self.nodes[aircraft_id - 1]
        node.companion_alive = False
        node.bus.close()

    def console_takeover(self, aircraft_id: int, mode: Mode = Mode.LOITER) -> None:
        """A console (system 255, component 190) on a link of its own puts the vehicle in `mode`:
        a takeover, as a pilot's mode change from QGroundControl is (what it answers is dropped)."""
        node = self.nodes[aircraft_id - 1]
        node.endpoint.open_link(CONSOLE_LINK)  # idempotent
        console = mavlink2.MAVLink(None, GCS_ID, CONSOLE_COMPONENT)
        set_mode = console.command_long_encode(
            aircraft_id,
            1,
            mavlink2.MAV_CMD_DO_SET_MODE,
            0,
            mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            int(mode),
            0,
            0,
            0,
            0,
            0,
        )
        node.endpoint.receive(CONSOLE_LINK, bytes(set_mode.pack(console)), self.now_s)

    def fail_vehicle(self, aircraft_id: int) -> None:
        """The vehicle stops answering (frozen, silent); its companion keeps running."""
        self.nodes[aircraft_id - 1].vehicle_alive = False

    def restart_companion(self, aircraft_id: int) -> None:
        """Replace a companion by a fresh one (no memory) on a new bus port, as after a restart."""
        node = self.nodes[aircraft_id - 1]
        if not node.alive:
            return
        node.bus.close()
        node.agent = CompanionAgent(
            node.agent.config, mavlink_signing=self._mavlink_signing(), shared=self.shared_work
        )
        node.bus = SwarmBus.memory(self.medium, node_id=node.id, key=LOCKSTEP_KEY, boot_s=self.now_s)
        node.companion_alive = True

    def _mavlink_signing(self) -> LinkSigning | None:
        """A vehicle's or companion's own signing, its clock at the swarm's present (if the run signs)."""
        unix_s, on = self.options.epoch_unix_s + self.now_s, self.options.mavlink_signing
        return LinkSigning(LOCKSTEP_MAVLINK_KEY, SigningMode.REQUIRED, unix_s) if on else None

    def _step_swarm(self, t: float) -> None:
        epoch = self.options.epoch_unix_s
        for env_node in self.nodes:
            if not (env_node.alive and env_node.companion_alive):
                continue
            for env in env_node.bus.receive(t):
                env_node.agent.on_bus(env, t)
        positions = np.full((len(self.nodes), 3), np.nan)
        for k, node in enumerate(self.nodes):
            if not node.alive:
                continue
            for signing in (node.endpoint.signing, node.agent.link.signing):
                if signing is not None:
                    signing.advance(epoch + t)
            if node.vehicle_alive:
                node.aircraft.step(t)
                for link, data in node.endpoint.poll(t):
                    if link == COMPANION_LINK:
                        if node.companion_alive:
                            node.agent.on_vehicle(data, t)
                    elif link == TLOG_LINK and node.tlog is not None:
                        node.tlog.write(data, epoch + t)
            if node.companion_alive:
                to_vehicle, messages = node.agent.step(t)
                if to_vehicle and node.vehicle_alive:
                    node.endpoint.receive(COMPANION_LINK, to_vehicle, t)
                    if node.tlog is not None:  # the uplink too, as a console's tlog has it (missions)
                        for frame in split_frames(to_vehicle):
                            node.tlog.write(frame, epoch + t)
                for m in messages:
                    node.bus.send(m, t)
            s = node.aircraft.state()
            x, y = self.frame.to_local(s.lat_deg, s.lon_deg)
            node.bus.transport.set_position(node.id, x, y)
            if s.in_air and node.vehicle_alive:  # waiting on the catapult, or failed: not flying
                positions[k] = (x, y, s.alt_msl_m)
        self._check_safety(positions)
        if round(t / self.options.tick_s) % 20 == 0:
            self.samples.append((t, positions))

    def _check_safety(self, positions: np.ndarray) -> None:
        live = np.flatnonzero(~np.isnan(positions[:, 0]))
        p = positions[live]
        in_effect = self.records[-1].tracked.command_id if self.records else None
        pairs = self.separation.observe(self.now_s, live + 1, p, in_effect)
        if pairs is not None:  # the same pairs' 3-D distances: least separation and collisions
            dist2 = pairs.horizontal2_m2 + pairs.vertical2_m2
            self.min_separation_m = min(self.min_separation_m, float(np.sqrt(dist2.min())))
            for q in np.flatnonzero(dist2 < COLLISION_M * COLLISION_M):
                self.close_pairs.add((int(live[pairs.a[q]]) + 1, int(live[pairs.b[q]]) + 1))
        if len(self.obstacles) and len(p):
            c = self.obstacles
            gap = np.hypot(p[:, None, 0] - c[None, :, 0], p[:, None, 1] - c[None, :, 1]) - c[None, :, 2]
            self.min_clearance_m = min(self.min_clearance_m, float(gap.min()))
            for a, o in zip(*np.nonzero(gap < 0.0), strict=True):
                self.violations.add((int(live[a]) + 1, int(o)))

    def _collect_gcs(self, t: float) -> None:
        """The ground station's bus node: what arrived goes to the station."""
        station = self.station
        for env in self.gcs.receive(t):
            station.on_message(env.message, t)
        for change in station.drain_changes():
            tracked = station.tracked(change.command_id)
            if tracked is None:
                continue  # a start's own record
            rec = self._record(tracked.command_id)
            if rec is not None and tracked.state == CommandState.DONE and not rec.at_completion_m:
                rec.at_completion_m = self._formation_errors(rec)
            self.on_command_changed(tracked)

    def on_command_changed(self, tracked: Tracked) -> None:
        """Called once a tick for each command whose state or figures changed; a subclass that
        observes the run (a test, a study) overrides it."""

    def _record(self, command_id: int) -> CommandRecord | None:
        return next((r for r in self.records if r.tracked.command_id == command_id), None)

    def _issue(self, order: Order, t: float) -> None:
        """A command the station sends. A faults command changes this shell's medium. Any other:
        the first time, the simulated world changes with it (a drop loses its aircraft, an
        avoid's obstacles become the ones checked); every time (the station repeats it until
        every member has acked), it goes on the bus."""
        if isinstance(order.spec, Faults):
            self.station.settle(order, self.medium.faults.apply_command(order.spec, order.issued_s), t)
            return
        if self._record(order.command_id) is None:
            self._first_issue(order)
        self.gcs.send(order.to_message(), t)

    def _first_issue(self, order: Order) -> None:
        cmd = order.spec
        formation = cmd.final_formation
        if isinstance(cmd, Drop):
            for node in self.nodes:
                if node.id in cmd.aircraft and node.alive:
                    node.alive = False
                    node.bus.close()
            if formation is None and self.records:
                formation = self.records[-1].formation
        if isinstance(cmd, Avoid):
            self.obstacles = np.array([[*o.center, o.radius_m] for o in cmd.obstacles]).reshape(-1, 3)
        else:
            self.obstacles = np.zeros((0, 3))
        self.records.append(CommandRecord(self.director.commands[order.command_id], formation))

    def _formation_errors(self, rec: CommandRecord) -> list[float]:
        flown = [n for n in self.nodes if n.alive and n.id in rec.members]
        # an aircraft a console or its own failsafe flies is not in the swarm's formation
        states = [n.aircraft.state() for n in flown if n.endpoint.authority.control == Control.SWARM]
        xy = np.array([self.frame.to_local(s.lat_deg, s.lon_deg) for s in states]).reshape(-1, 2)
        v = np.array([[s.ve_mps, s.vn_mps] for s in states]).reshape(-1, 2)
        errors = formation_error(xy, v, rec.formation)  # None: nothing to measure
        return [] if errors is None else [float(e) for e in errors]
