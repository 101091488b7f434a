"""The companion agent: one aircraft's share of the distributed formation algorithm.

A driven state machine (see docs/companion.md): `on_vehicle(data, now_s)` takes MAVLink bytes
from its own vehicle, `on_bus(envelope, now_s)` a verified swarm-bus message, and
`step(now_s)` returns what to send: MAVLink bytes for the vehicle and messages for the bus.
No sockets, no clock reads (a timer is injected only to measure planning time).

Phases: idle (no formation yet) -> planning (rounds of a PlanRun) -> flying (route to the
slot, time-of-arrival loop) -> holding (slot keeping) -> planning again on the next command,
a dropped member, or a lost peer.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

from companion.agent_config import AgentConfig, Peer, Status
from companion.net.commands import CommandError, Drop, Faults, Formation, Order, Switch, order_of
from companion.net.messages import GCS_ID, Ack, Beacon, Command, Message, Plan, Progress
from companion.net.wire import Envelope
from companion.pilot import Pilot
from companion.plan_runs import PlanExecutor, PlanOutcome, launch_at_s, launch_pose
from companion.planning.types import Pose
from companion.rounds import Estimate, PlanRun
from companion.vehicle_link import VehicleLink
from vehicle.geo import LocalFrame
from vehicle.model import Mode

PERIODIC_ROUND = 65535  # beacons outside any communication event
LIVENESS_CHECK_S = 0.5  # how often silent peers are looked for


class CompanionAgent:
    """The distributed formation algorithm for aircraft `config.aircraft_id`."""

    def __init__(self, config: AgentConfig, timer: Callable[[], float] = time.perf_counter) -> None:
        self.config = config
        # Where a "faults" command goes, `apply_faults(faults, sent_s)` -> None or why not: the live
        # shell sets it to change its transport's fault model. Unset (lockstep, whose medium the
        # runtime owns) the command is only acknowledged.
        self.apply_faults: Callable[[Faults, float], str | None] | None = None
        self.id = config.aircraft_id
        self.frame = LocalFrame(config.origin_lat_deg, config.origin_lon_deg)
        self.link = VehicleLink(self.id)
        self.executor = PlanExecutor(config.kin, timer)
        self.peers: dict[int, Peer] = {}
        self.members: set[int] = {self.id}
        self.dropped: set[int] = set()
        self.seen_commands: set[int] = set()
        self.run: PlanRun | None = None
        self.pilot = Pilot(config, self.link, self.frame)
        self.last_run: PlanRun | None = None
        self.left = False
        self.status = Status()
        self._outbox: list[Message] = []
        self._next_beacon_s = 0.0
        self._next_liveness_s = 0.0

    # ------------------------------------------------------------------ inputs
    def on_vehicle(self, data: bytes, now_s: float) -> None:
        self.link.receive(data, now_s)

    def on_bus(self, env: Envelope, now_s: float) -> None:
        msg = env.message
        if isinstance(msg, Beacon):
            if msg.aircraft_id == env.sender_id and msg.aircraft_id != self.id:
                self._on_beacon(msg, now_s)
        elif isinstance(msg, Command) and env.sender_id == GCS_ID:
            self._on_command(msg, env.sent_s, now_s)
        elif isinstance(msg, Plan) and msg.aircraft_id == env.sender_id and msg.aircraft_id != self.id:
            self._on_plan(msg, now_s)

    def _on_beacon(self, beacon: Beacon, now_s: float) -> None:
        i = beacon.aircraft_id
        self.peers[i] = Peer(beacon, now_s)
        if i in self.dropped:
            return
        if i in self.members:
            if beacon.plan_id == 0 and self.last_run is not None and self.run is None and not self.left:
                # A member flying no plan while we fly one: its companion restarted. Re-plan with it.
                self._start_reform(self.last_run.order, self._grid_start(now_s), None)
            return
        self.members.add(i)
        if self.last_run is not None and self.run is None and not self.left:
            # A peer (re)joined a flying formation, e.g. a restarted companion: give it a slot.
            self._start_reform(self.last_run.order, self._grid_start(now_s), None)

    def _grid_start(self, now_s: float) -> float:
        """A start time every member that notices the same event picks alike: the next grid point."""
        grid = 2.0 * self.config.round_period_s
        return math.ceil((now_s + self.config.round_period_s) / grid) * grid

    def _on_command(self, cmd: Command, sent_s: float, now_s: float) -> None:
        if cmd.command_id in self.seen_commands or self.left:
            self._outbox.append(Ack(self.id, cmd.command_id))
            return
        self.seen_commands.add(cmd.command_id)
        try:
            order = order_of(cmd)
        except CommandError as exc:  # refused: the ground station fails the command with why
            self._outbox.append(Ack(self.id, cmd.command_id, ok=False, detail=str(exc)[:200]))
            return
        self._outbox.append(Ack(self.id, cmd.command_id))
        t0 = order.issued_s + self.config.command_lead_s
        spec = order.spec
        if isinstance(spec, Drop):
            ids = set(spec.aircraft)
            if self.id in ids:
                self._leave(cmd.command_id, now_s)
                return
            self.dropped |= ids
            self.members -= ids
            self._start_reform(order, t0, spec.formation)
        elif isinstance(spec, Faults):
            if self.apply_faults is not None:  # the shell owns the transport
                error = self.apply_faults(spec, sent_s)
                self._report(cmd.command_id, "failed" if error else "done", 0, detail=error or "")
            else:  # in lockstep the runtime owns the medium; nothing to fly
                self._report(cmd.command_id, "done", 0)
        else:
            self._start_run(order, order.command_id, spec.final_formation, t0)

    def _on_plan(self, msg: Plan, now_s: float) -> None:
        run = self.run
        if run is None or run.plan_id != msg.plan_id:
            adopted = self._adopt_run(msg)
            if adopted is None:
                return
            run = adopted
        if msg.round == 0:
            b = msg.body
            try:
                run.poses0[msg.aircraft_id] = Pose(float(b["x"]), float(b["y"]), float(b["hd"]))
            except (KeyError, TypeError, ValueError):
                return
        else:
            est = Estimate.from_body(msg.body)
            if est is not None:
                run.hear(msg.round, msg.aircraft_id, est)

    def _adopt_run(self, msg: Plan) -> PlanRun | None:
        """Join a plan run another member started (we missed its trigger, or saw it later)."""
        b = msg.body
        if self.left or (msg.command_id not in self.seen_commands and "order" not in b):
            return None
        if self.run is not None and self.run.plan_id > msg.plan_id:
            return None
        if self.run is None and self.last_run is not None and self.last_run.plan_id == msg.plan_id:
            return None  # a late message of the run we have finished (e.g. a peer's courtesy round)
        try:
            t0 = float(b["t0"])
            order = Order.from_body(b["order"])
            formation = Formation.model_validate(b["formation"])
            members = {int(i) for i in b["members"]}
        except (KeyError, TypeError, ValueError):
            return None
        self.seen_commands.add(msg.command_id)
        self.members &= members | {self.id}
        return self._start_run(order, msg.plan_id, formation, t0)

    # ------------------------------------------------------------------ runs
    def _start_run(self, order: Order, plan_id: int, formation: Formation, t0: float) -> PlanRun:
        c = self.config
        run = self.executor.new_run(
            order=order,
            formation=formation,
            plan_id=plan_id,
            t0_s=t0,
            plan_at_s=t0 + c.plan_lead_s,
            members=tuple(sorted(self.members)),
            period_s=c.round_period_s,
            collect_s=c.collect_s,
            max_rounds=c.max_rounds,
        )
        self.run = run
        self._report(order.command_id, "planning", 0)
        return run

    def _start_reform(self, cause: Order, t0: float, formation: Formation | None) -> None:
        """Re-plan the last formation (or `formation`) with the members that remain, under the
        command that caused it (a drop, or the one being flown when a peer was lost or came back)."""
        last = self.last_run
        if formation is None and last is not None:
            formation = last.formation
            if last.estimate is not None and last.kind != "avoid":
                # Keep flying the way the formation was planned, even if caught mid-turn.
                heading = formation.heading_deg or last.estimate.heading_deg
                formation = formation.model_copy(update={"heading_deg": heading})
        if formation is None:
            self._report(cause.command_id, "done", 0)
            return
        command_id = cause.command_id
        plan_id = ((command_id & 0xFFFF) << 16) | (round(t0) & 0xFFFF)  # same on every member
        order = Order(command_id, Switch(formation=formation), cause.issued_s, cause.members, cause.setup)
        self._start_run(order, plan_id, formation, t0)

    def _leave(self, command_id: int, now_s: float) -> None:
        """Dropped from the swarm: stop taking part and send the aircraft home."""
        self.left = True
        self.run = None
        self.pilot.stop()
        self.link.set_mode(Mode.RTL, now_s)
        self._report(command_id, "done", 0)

    # ------------------------------------------------------------------ step
    def step(self, now_s: float) -> tuple[bytes, list[Message]]:
        """Advance to now_s; returns (bytes for the vehicle, messages for the bus)."""
        if not self.left:
            self._beacon(now_s)
            self._check_peers(now_s)
            self._advance_run(now_s)
            self._control(now_s)
        out, self._outbox = self._outbox, []
        return self.link.poll(now_s), out

    def own_pose(self, t_s: float) -> Pose | None:
        s = self.link.state
        if s.time_s < 0:
            return None
        x, y = self.frame.to_local(s.lat_deg, s.lon_deg)
        dt = t_s - s.time_s
        return Pose(x + s.ve_mps * dt, y + s.vn_mps * dt, s.heading_deg)

    def _beacon(self, now_s: float) -> None:
        if now_s < self._next_beacon_s:
            return
        pose = self.own_pose(now_s)
        if pose is None or now_s - self.link.state.time_s > self.config.vehicle_timeout_s:
            return  # no vehicle, or it stopped answering: fall silent so the others re-form
        self._next_beacon_s = now_s + self.config.beacon_period_s
        s = self.link.state
        flying = self.run or self.last_run  # a run being agreed counts: no restart to detect
        plan_id = flying.plan_id if flying else 0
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
            )
        )

    def _check_peers(self, now_s: float) -> None:
        if now_s < self._next_liveness_s:
            return
        self._next_liveness_s = now_s + LIVENESS_CHECK_S
        lost = {
            i
            for i in self.members
            if i != self.id
            and (p := self.peers.get(i)) is not None
            and now_s - p.heard_s > self.config.peer_timeout_s
        }
        if not lost:
            return
        self.members -= lost
        if self.run is None and self.last_run is not None:
            self._start_reform(self.last_run.order, self._grid_start(now_s), None)

    def _advance_run(self, now_s: float) -> None:
        run = self.run
        if run is None:
            return
        self._evaluate_round(run, now_s)
        k = run.due_to_send(now_s)
        if k is not None and self.run is run:
            run.sent.add(k)
            self._outbox.append(self._round_message(run, k, now_s))

    def _evaluate_round(self, run: PlanRun, now_s: float) -> None:
        k = run.due_to_evaluate(now_s)
        if k is None:
            return
        run.evaluated.add(k)
        run.members = tuple(i for i in run.members if i in self.members)
        own = run.poses0.get(self.id) or self.own_pose(run.plan_at_s)
        if own is None:
            return
        if k == 0 and run.kind == "assemble":
            # Everyone starts from the catapult; the plan needs no one's telemetry.
            try:
                pose = launch_pose(run)
            except ValueError as exc:
                self._report(run.command_id, "failed", 1, detail=str(exc))
                self.run = None
                return
            poses = {i: pose for i in run.members}
            error = self.executor.first_estimate(run, poses, self.id, True)
            if error:
                self._report(run.command_id, "failed", 1, detail=error)
                self.run = None
                return
            run.final_round = 0
            own = pose
        elif k == 0:
            poses = {self.id: own}
            for i in run.members:
                if i == self.id:
                    continue
                if i in run.poses0:
                    poses[i] = run.poses0[i]
                elif (peer := self.peers.get(i)) is not None:
                    poses[i] = peer.pose_at(run.plan_at_s, self.config.dead_reckoning)
            run.members = tuple(sorted(poses))
            complete = all(i in run.poses0 for i in run.members if i != self.id)
            error = self.executor.first_estimate(run, poses, self.id, complete)
            if error:
                self._report(run.command_id, "failed", 1, detail=error)
                self.run = None
                return
            if complete:
                run.final_round = 0
        elif run.combine(k, self.id, self.config.agree_tol_m):
            run.final_round = k
        if run.final:
            assert run.estimate is not None
            run.estimate.complete = True  # settled: members still deciding adopt it
            self._finish_run(run, own, now_s)

    def _round_message(self, run: PlanRun, k: int, now_s: float) -> Plan:
        head = {
            "t0": run.t0_s,
            "order": run.order.to_body(),
            "formation": run.formation.model_dump(mode="json"),
            "members": list(run.members),
        }
        if k == 0:
            pose = self.own_pose(run.plan_at_s) or Pose(0.0, 0.0, 0.0)
            run.poses0[self.id] = pose  # plan from exactly what the others heard
            body = {**head, "x": pose.x_m, "y": pose.y_m, "hd": pose.heading_deg}
        else:
            assert run.estimate is not None
            body = {**head, **run.estimate.to_body()}
        return Plan(self.id, run.command_id, run.plan_id, k, body)

    def _finish_run(self, run: PlanRun, own: Pose, now_s: float) -> None:
        outcome: PlanOutcome | str = self.executor.own_route(run, own, self.id)
        if isinstance(outcome, str):
            self._report(run.command_id, "failed", run.rounds_used(), detail=outcome)
            self.run = None
            return
        self.pilot.fly(outcome, launch_at_s(run, self.id), now_s)
        self.last_run = run
        self.run = None if run.courtesy_done() else run  # stays to answer one more round
        metrics = {"planning_ms": run.planning_ms, "planned_arrival_s": outcome.arrival_s}
        self._report(run.command_id, "executing", run.rounds_used(), metrics)

    def _control(self, now_s: float) -> None:
        if self.run is not None and self.run.courtesy_done():
            self.run = None  # the courtesy round after becoming final has gone out
        event = self.pilot.control(now_s, self.own_pose)
        if event is None:
            return
        if event.failed:
            self._report(self.status.command_id, "failed", self.status.comm_rounds, detail=event.error)
            return
        if event.arrived_s is not None:
            self.status.metrics["arrival_s"] = event.arrived_s
        if event.settled_error_m is not None and self.status.status == "executing":
            self.status.metrics["slot_error_m"] = event.settled_error_m
            self._report(self.status.command_id, "done", self.status.comm_rounds)

    def _report(
        self,
        command_id: int,
        status: str,
        rounds: int,
        metrics: dict[str, float] | None = None,
        detail: str = "",
    ) -> None:
        if command_id != self.status.command_id:
            self.status = Status(command_id)
        self.status.status = status
        self.status.comm_rounds = rounds
        if metrics:
            self.status.metrics.update(metrics)
        progress_status = "accepted" if status == "" else status
        metrics = dict(self.status.metrics)
        self._outbox.append(Progress(self.id, command_id, progress_status, rounds, metrics, detail[:200]))
