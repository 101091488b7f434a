"""The companion agent: one aircraft's share of the distributed formation algorithm.

A driven state machine (see docs/companion.md): `on_vehicle(data, now_s)` takes MAVLink bytes
from its own vehicle, `on_bus(envelope, now_s)` a verified swarm-bus message, and
`step(now_s)` returns what to send: MAVLink bytes for the vehicle and messages for the bus.
No sockets, no clock reads (a timer is injected only to measure planning time), and no state
shared with other agents unless they are given one `SharedWork` (companion/shared_work.py: the
lockstep runtime's, which saves time and changes no result).

Phases: idle (no formation yet) -> planning (rounds of a PlanRun, `companion.agreement`) ->
flying (route to the slot, time-of-arrival loop) -> holding (slot keeping) -> planning again
on the next command, a dropped member, or when the swarm alive is not the one in the formation
flown (a peer lost, one back, one left out, one taken over).

While its vehicle says the swarm does not control it (`VehicleLink.control`: a console took it
over, or the vehicle flies its failsafe) the agent is *handed over*: it drops its plans and the
pilot's route, sends the vehicle no command and takes part in no plan run (commands are
acknowledged and left alone); it keeps beaconing, with that control, so its peers plan without
it. Once control is back it takes part again: in the next command that lists it, or in the
re-plan its peers start when they see it available again.

Every input is handled totally: a case the agent cannot handle is counted by reason
(`errors`, reported in every Progress) and the aircraft keeps flying its last good plan.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable

from companion.agent_config import AgentConfig, Status
from companion.agreement import Agreement
from companion.endurance import VehicleEnergy
from companion.geofence import fence_items, fence_params
from companion.layer_hold import STEADY_MPS, LayerHold, goal_of
from companion.net.commands import CommandError, Drop, Faults, Geofence, Hold, Order, Rtl, order_of
from companion.net.liveness import Liveness
from companion.net.messages import GCS_ID, Ack, Beacon, Command, Message, Plan
from companion.net.wire import Envelope
from companion.pilot import Pilot
from companion.plan_runs import PlanExecutor, launching
from companion.planning.separation import altitude_profile, snap_altitude_m
from companion.planning.types import Pose
from companion.reporter import PlanFacts, Reporter
from companion.rounds import PlanRun, poses_from_body
from companion.shared_work import SharedWork
from companion.vehicle_link import VehicleLink
from vehicle.geo import LocalFrame
from vehicle.mavlink.signing import LinkSigning
from vehicle.model import Mode

PERIODIC_ROUND = 65535  # beacons outside any communication event
LIVENESS_CHECK_S = 0.5  # how often the swarm alive is compared with the formation flown
PROGRESS_REPEAT_PERIODS = 2.0  # beacon periods between repeats of the latest Progress
# A command's `issued_s` is the instant every member's rounds and plan start from: one further
# from this companion's swarm clock than these was stamped on another clock (or forged), and
# planning from it would predict the aircraft hours away. A retransmission reaching a member
# that was cut off for minutes is still within the age.
COMMAND_MAX_AGE_S = 600.0
COMMAND_MAX_AHEAD_S = 60.0


def issued_off_clock(issued_s: float, now_s: float) -> str:
    """Why a command issued at `issued_s` is refused at `now_s` (swarm seconds), or ''."""
    if issued_s < now_s - COMMAND_MAX_AGE_S or issued_s > now_s + COMMAND_MAX_AHEAD_S:
        return (
            f"issued_s {issued_s:.1f} is {issued_s - now_s:+.0f} s from this companion's swarm clock "
            f"(accepted: {-COMMAND_MAX_AGE_S:g} to +{COMMAND_MAX_AHEAD_S:g} s)"
        )
    return ""


class CompanionAgent:
    """The distributed formation algorithm for aircraft `config.aircraft_id`."""

    def __init__(
        self,
        config: AgentConfig,
        timer: Callable[[], float] = time.perf_counter,
        *,
        mavlink_signing: LinkSigning | None = None,
        shared: SharedWork | None = None,
    ) -> None:
        self.config = config
        self.schedule = config.schedule
        # Where a "faults" command goes, `apply_faults(faults, sent_s)` -> None or why not: the live
        # shell sets it to change its transport's fault model. Unset (lockstep, whose medium the
        # runtime owns) the command is only acknowledged.
        self.apply_faults: Callable[[Faults, float], str | None] | None = None
        self.id = config.aircraft_id
        self.frame = LocalFrame(config.origin_lat_deg, config.origin_lon_deg)
        self.link = VehicleLink(self.id, mavlink_signing)
        read_heard = dict if shared is None else shared.heard_ages
        self.liveness = Liveness(self.id, self.schedule.peer_timeout_s, read_heard=read_heard)
        self.planless: set[int] = set()  # peers whose latest beacon says they fly no plan
        self.pilot = Pilot(config, self.link, self.frame)
        self.reporter = Reporter(self.id, PROGRESS_REPEAT_PERIODS * self.schedule.beacon_period_s)
        self._outbox: list[Message] = []
        self.agreement = Agreement(
            self.id,
            self.schedule,
            PlanExecutor(config.kin, timer, shared),
            self.pilot,
            self.reporter,
            self._planning_pose,
            self._plan_members,
            self._outbox.append,
            poses_from_body if shared is None else shared.poses_in,
            VehicleEnergy(self.link),
        )
        self.left = False
        self.handed_over = False  # its vehicle is not under swarm control (see `_follow_control`)
        self.layer_hold: LayerHold | None = None  # the `rtl` or `hold` it flies, until the next command
        self._peer_alts: dict[int, tuple[float, float]] = {}  # peer -> (beacon time, altitude)
        self._peer_climbs: dict[int, float] = {}  # peer -> |climb rate| between its last two beacons
        self._next_beacon_s = 0.0
        self._fence_sent: Geofence | None = None  # the geofence last sent to the vehicle
        self._next_liveness_s = 0.0

    # What the runtimes and tests read: the plan being agreed and the one flown, the status
    # reported, the cases not handled.
    @property
    def run(self) -> PlanRun | None:
        return self.agreement.run

    @property
    def last_run(self) -> PlanRun | None:
        return self.agreement.last_run

    @property
    def status(self) -> Status:
        return self.reporter.status

    @property
    def errors(self) -> Counter[str]:
        return self.reporter.errors

    @property
    def _taking_part(self) -> bool:
        """Whether it takes part in the swarm's plans: not dropped, and its vehicle under swarm control."""
        return not (self.left or self.handed_over)

    # ------------------------------------------------------------------ inputs
    def on_vehicle(self, data: bytes, now_s: float) -> None:
        self.reporter.guarded("vehicle", self.link.receive, data, now_s)
        self.reporter.guarded("control", self._follow_control, now_s)

    def on_bus(self, env: Envelope, now_s: float) -> None:
        self.reporter.guarded(f"bus.{type(env.message).__name__}", self._on_bus, env, now_s)

    def _on_bus(self, env: Envelope, now_s: float) -> None:
        msg = env.message
        if isinstance(msg, Beacon):
            if msg.aircraft_id == env.sender_id and msg.aircraft_id != self.id:
                self._on_beacon(msg, now_s)
        elif isinstance(msg, Command) and env.sender_id == GCS_ID:
            self._on_command(msg, now_s)
        elif isinstance(msg, Plan) and msg.aircraft_id == env.sender_id != self.id and self._taking_part:
            self.agreement.on_plan(msg, now_s)

    def _on_beacon(self, beacon: Beacon, now_s: float) -> None:
        i = beacon.aircraft_id
        if i in self.agreement.dropped:
            return
        self.liveness.on_beacon(beacon, now_s)
        last = self._peer_alts.get(i)
        if last is not None and beacon.time_s > last[0]:
            self._peer_climbs[i] = abs(beacon.alt_m - last[1]) / (beacon.time_s - last[0])
        self._peer_alts[i] = (beacon.time_s, beacon.alt_m)
        if beacon.plan_id == 0:
            self.planless.add(i)  # e.g. its companion restarted: it needs a slot again
        else:
            self.planless.discard(i)

    def _on_command(self, cmd: Command, now_s: float) -> None:
        agreement = self.agreement
        if cmd.command_id in agreement.seen_commands or self.left:
            self._outbox.append(Ack(self.id, cmd.command_id))  # a repeat: the sender wants to know
            return
        try:
            order = order_of(cmd)
        except CommandError as exc:  # refused: the ground station fails the command with why
            self._outbox.append(Ack(self.id, cmd.command_id, ok=False, detail=str(exc)[:200]))
            return
        off_clock = issued_off_clock(order.issued_s, now_s)
        if off_clock:  # its schedule would start from the wrong instant: refused, not flown
            self._outbox.append(Ack(self.id, cmd.command_id, ok=False, detail=off_clock))
            return
        agreement.seen_commands.add(cmd.command_id)
        self._outbox.append(Ack(self.id, cmd.command_id))
        self._send_fence(order, now_s)
        t0 = order.issued_s + self.schedule.command_lead_s
        spec = order.spec
        if isinstance(spec, Drop):
            if self.id in spec.aircraft:
                self._leave(cmd.command_id, now_s)
                return
            agreement.dropped |= set(spec.aircraft)
            for i in spec.aircraft:
                self.liveness.forget(i)
            if not self.handed_over and self.layer_hold is None:  # holding: it stays on its circle
                agreement.reform(order, t0, spec.formation, self._members_of(order, now_s), now_s)
        elif isinstance(spec, Faults):
            error = self.apply_faults(spec, order.issued_s) if self.apply_faults is not None else None
            self._outbox.append(
                self.reporter.report(
                    cmd.command_id, "failed" if error else "done", 0, now_s, detail=error or ""
                )
            )
        else:
            members = self._members_of(order, now_s)
            # A command for a swarm we are not in is not ours to fly; nor one that comes while
            # the swarm does not control our vehicle (the ground station plans it without us).
            if self.id not in members or self.handed_over:
                return
            if isinstance(spec, Rtl | Hold):
                self._hold_on_layer(order.command_id, goal_of(spec), now_s)
                return
            self._end_layer_hold(now_s)
            agreement.start(order, order.command_id, spec.final_formation, t0, members, now_s)

    def _send_fence(self, order: Order, now_s: float) -> None:
        """A command's geofence goes to the vehicle the first time it differs from the last sent
        (the scenario's: with the first command), so the vehicle enforces what the plan kept to."""
        fence = None if order.setup is None else order.setup.geofence
        if fence is None or fence == self._fence_sent or not self.link.commanding:
            return
        self.link.upload_fence(fence_items(fence, self.frame.to_geodetic), fence_params(fence), now_s)
        self._fence_sent = fence

    def _hold_on_layer(self, command_id: int, mode: Mode, now_s: float) -> None:
        """`rtl` or `hold`: drop every plan and circle on the aircraft's own layer."""
        self.agreement.run = None
        self.agreement.last_run = None  # beacons say it flies no plan
        self.pilot.stop()
        self.layer_hold = LayerHold(command_id, mode)
        self.layer_hold.start(self.link, now_s)
        self._outbox.append(self.reporter.report(command_id, "executing", 0, now_s))

    def _end_layer_hold(self, now_s: float) -> None:
        if self.layer_hold is not None:
            self.layer_hold = None
            self.link.watch_nav(False, now_s)

    def _check_layer_hold(self, now_s: float) -> None:
        hold = self.layer_hold
        if hold is None:
            return
        arrival_s = hold.arrival_s(self.link, now_s)
        if arrival_s is not None:
            plan = PlanFacts(arrival_s, complete=True)
            self._outbox.append(self.reporter.report(hold.command_id, "executing", 0, now_s, plan=plan))
        outcome = hold.step(self.link, now_s, self._peers_on_layers(now_s))
        if outcome is None:
            return
        done = outcome == "done"
        detail = "" if done else outcome
        self._outbox.append(
            self.reporter.report(hold.command_id, "done" if done else "failed", 0, now_s, detail=detail)
        )

    def _peers_on_layers(self, now_s: float) -> bool:
        """Every live peer's altitude has stopped changing, as its last two beacons say."""
        climbs = self._peer_climbs
        return all(climbs.get(i, math.inf) < STEADY_MPS for i in self.live_members(now_s) - {self.id})

    def _members_of(self, order: Order, now_s: float) -> tuple[int, ...]:
        """Who a command is for: its members, or (a command that names none) the swarm alive."""
        return order.members or tuple(sorted(self.live_members(now_s)))

    def _leave(self, command_id: int, now_s: float) -> None:
        """Dropped from the swarm: stop taking part and send the aircraft home."""
        self.left = True
        self.agreement.run = None
        self.pilot.stop()
        self.link.set_mode(Mode.RTL, now_s)
        self._outbox.append(self.reporter.report(command_id, "done", 0, now_s))

    # ------------------------------------------------------------------ step
    def step(self, now_s: float) -> tuple[bytes, list[Message]]:
        """Advance to now_s; returns (bytes for the vehicle, messages for the bus)."""
        if not self.left:
            for name, part in (
                ("beacon", self._beacon),
                ("members", self._check_members),
                ("run", self.agreement.advance),
                ("flight", self._control),
                ("layer hold", self._check_layer_hold),
                ("progress", self._repeat_progress),
            ):
                self.reporter.guarded(name, part, now_s)
        out, self._outbox[:] = list(self._outbox), []
        return self.link.poll(now_s), out

    def own_pose(self, t_s: float) -> Pose | None:
        s = self.link.state
        if s.time_s < 0:
            return None
        x, y = self.frame.to_local(s.lat_deg, s.lon_deg)
        dt = t_s - s.time_s
        return Pose(x + s.ve_mps * dt, y + s.vn_mps * dt, s.heading_deg, self.alt_offset_at(t_s))

    def alt_offset_at(self, t_s: float) -> float:
        """Own altitude above the formation altitude at t_s: from telemetry, flown on toward the
        altitude the autopilot is tracking now (`altitude_profile`, already under way: no lag),
        snapped to a layer within `ALT_SNAP_M` so metres of noise plan like the layer itself."""
        s = self.link.state
        alt = s.alt_rel_m - self.config.altitude_m
        target = self.pilot.altitude_target_m()
        if target is not None and t_s > s.time_s:
            alt = float(altitude_profile(t_s - s.time_s, alt, target, lag_s=0.0))
        return snap_altitude_m(alt)

    def predicted_pose(self, t_s: float, cruise_mps: float) -> Pose | None:
        """Own pose at t_s flying on along the track at the cruise airspeed the autopilot returns
        to: today's ground speed less the airspeed's excess over cruise (the along-track wind
        stays in, a transient does not carry into the plan)."""
        s = self.link.state
        ground_mps = math.hypot(s.ve_mps, s.vn_mps)
        if s.time_s < 0 or ground_mps < 1.0 or s.airspeed_mps < 1.0:
            return self.own_pose(t_s)
        x, y = self.frame.to_local(s.lat_deg, s.lon_deg)
        scale = (ground_mps - (s.airspeed_mps - cruise_mps)) / ground_mps * (t_s - s.time_s)
        return Pose(x + s.ve_mps * scale, y + s.vn_mps * scale, s.heading_deg, self.alt_offset_at(t_s))

    def _planning_pose(self, run: PlanRun, now_s: float) -> Pose | None:
        """Where this aircraft starts the run's plan (see `Pilot.planning_pose`)."""
        return self.pilot.planning_pose(
            now_s, run.plan_at_s, lambda t: self.predicted_pose(t, run.kin.speed_mps)
        )

    def live_members(self, now_s: float) -> set[int]:
        """The swarm alive as this companion knows it: itself and every peer someone heard lately
        whose newest beacon says the swarm controls it (`Liveness.available`)."""
        return ({self.id} | self.liveness.available(now_s)) - self.agreement.dropped

    def _vehicle_answers(self, now_s: float) -> bool:
        heard_s = self.link.state.time_s
        return heard_s >= 0 and now_s - heard_s <= self.schedule.vehicle_timeout_s

    def _plan_members(self, now_s: float) -> set[int]:
        """Whom a run this companion joins should include: the swarm alive, less itself while its
        vehicle does not answer (it is silent on the bus then, and the others plan without it) or
        is not under swarm control."""
        live = self.live_members(now_s)
        return live if self._vehicle_answers(now_s) and not self.handed_over else live - {self.id}

    def _follow_control(self, now_s: float) -> None:
        """Hand the aircraft over as soon as its vehicle says the swarm does not control it: no
        plan run, no route, no command (the link withholds any); take part again once it does."""
        handed_over = not self.link.commanding
        if handed_over and not self.handed_over:
            self.agreement.run = None
            self.agreement.last_run = None  # beacons say it flies no plan: a slot for it is stale
            self.pilot.stop()
            self._end_layer_hold(now_s)
        self.handed_over = handed_over

    def _beacon(self, now_s: float) -> None:
        if now_s < self._next_beacon_s:
            return
        pose = self.own_pose(now_s)
        if pose is None or not self._vehicle_answers(now_s):
            return  # no vehicle, or it stopped answering: fall silent so the others re-form
        # Beacons come further apart above 51 aircraft (`Schedule.beacon_period_for`), counted by the
        # peers this companion hears itself, and the Progress repeats with them.
        period = self.schedule.beacon_period_for(1 + self.liveness.heard_directly(now_s))
        self._next_beacon_s = now_s + period
        self.reporter.repeat_s = PROGRESS_REPEAT_PERIODS * period
        s = self.link.state
        flying = self.run or self.last_run  # a run being agreed counts: no restart to detect
        plan_id = flying.plan_id if flying else 0
        heard = self.liveness.relay(now_s)
        self._outbox.append(
            Beacon(
                self.id,
                now_s,
                pose.x_m,
                pose.y_m,
                s.alt_rel_m,
                s.ve_mps,
                s.vn_mps,
                pose.heading_deg,
                plan_id,
                PERIODIC_ROUND,
                heard,
                self.link.control,
            )
        )

    def _check_members(self, now_s: float) -> None:
        """Re-plan when the swarm alive is not the formation flown (a peer lost, back, or left out)."""
        if now_s < self._next_liveness_s:
            return
        self._next_liveness_s = now_s + LIVENESS_CHECK_S
        last, agreement = self.last_run, self.agreement
        if (
            self.handed_over
            or self.run is not None
            or last is None
            or last.estimate is None
            or now_s < agreement.reform_not_before_s
            or launching(last, now_s)  # the swarm alive is compared again once every aircraft is up
        ):
            return
        live = self.live_members(now_s)
        flown = set(last.estimate.slots)
        if live == flown and not (self.planless & flown):
            return
        self.planless.clear()
        agreement.reform(last.order, self._grid_start(now_s), None, tuple(sorted(live)), now_s)

    def _grid_start(self, now_s: float) -> float:
        """A start time every member that notices the same event picks alike: the next grid point."""
        period = self.schedule.round_period_s
        return math.ceil((now_s + period) / (2.0 * period)) * 2.0 * period

    def _control(self, now_s: float) -> None:
        event = self.pilot.control(now_s, self.own_pose)
        if event is None:
            return
        status = self.status
        if event.failed:
            self._outbox.append(
                self.reporter.report(
                    status.command_id, "failed", status.comm_rounds, now_s, detail=event.error
                )
            )
            return
        if event.arrived_s is not None:
            status.metrics["arrival_s"] = event.arrived_s
        if event.settled_error_m is not None and status.status == "executing":
            status.metrics["slot_error_m"] = event.settled_error_m
            self._outbox.append(self.reporter.report(status.command_id, "done", status.comm_rounds, now_s))

    def _repeat_progress(self, now_s: float) -> None:
        """The latest Progress again now and then: a lossy link must not hide a command's end."""
        progress = self.reporter.repeat(now_s)
        if progress is not None:
            self._outbox.append(progress)
