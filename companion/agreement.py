"""Agreeing on a plan and flying it: the plan runs of one companion (docs/companion.md).

`Agreement` starts a run for a command (or a re-plan), takes what the members say in each
round (`on_plan`: the round-0 poses they hold, their estimates, requests for a run's plan),
decides as soon as it can (every member's pose held, or a complete plan heard, or at the last
round with the poses held), has the pilot fly this aircraft's part, and repairs a decided plan
when a better complete one is heard. It sends through `send` and reports through the
companion's `Reporter`; no sockets, no clock reads. With a `VehicleEnergy` a run asks the vehicle
for its battery when it starts, and a route this aircraft's battery cannot fly (above its reserve)
fails the run before the pilot flies any of it (companion/endurance.py).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from companion.endurance import VehicleEnergy
from companion.net.commands import Formation, Order, Switch
from companion.net.messages import Message, Plan
from companion.net.schedule import Schedule
from companion.pilot import Pilot
from companion.plan_runs import PlanExecutor, launch_at_s, launch_pose
from companion.planning.types import Pose
from companion.reporter import PlanFacts, Reporter
from companion.rounds import Estimate, PlanRun, poses_body, poses_from_body
from vehicle.strict import strict

REQUEST_ROUND = 65534  # a plan message asking the members for a run's agreed plan
REFORM_BACKOFF_ROUNDS = 5  # round periods before a failed re-plan is tried again


class Agreement:
    """The plan runs of companion `own_id`: the one being agreed (`run`) and the one flown (`last_run`)."""

    def __init__(
        self,
        own_id: int,
        schedule: Schedule,
        executor: PlanExecutor,
        pilot: Pilot,
        reporter: Reporter,
        planning_pose: Callable[[PlanRun, float], Pose | None],
        alive: Callable[[float], set[int]],
        send: Callable[[Message], None],
        read_poses: Callable[[object], dict[int, Pose] | None] = poses_from_body,
        energy: VehicleEnergy | None = None,
    ) -> None:
        self.id = own_id
        self.schedule = schedule
        self.executor = executor
        self.pilot = pilot
        self.reporter = reporter
        self.planning_pose = planning_pose  # where this aircraft starts a run's plan
        self.alive = alive  # the swarm alive as this companion knows it (itself, if its vehicle answers)
        self.send = send
        # The round-0 poses every member's Plan carries; the result is read, never changed (in
        # lockstep all nodes read the same one, see companion/shared_work.py).
        self.read_poses = read_poses
        self.energy = energy  # this aircraft's battery against its routes (None: not checked)
        self.run: PlanRun | None = None
        self.last_run: PlanRun | None = None  # the plan being flown
        self.dropped: set[int] = set()
        self.seen_commands: set[int] = set()
        self.reform_not_before_s = -math.inf
        self._answered_s: dict[int, float] = {}  # plan id -> when we last answered a request for it

    # ------------------------------------------------------------------ starting runs
    def start(
        self,
        order: Order,
        plan_id: int,
        formation: Formation,
        t0: float,
        members: tuple[int, ...],
        now_s: float,
    ) -> PlanRun:
        s = self.schedule
        run = self.executor.new_run(
            order=order,
            formation=formation,
            plan_id=plan_id,
            t0_s=t0,
            plan_at_s=t0 + s.plan_lead_s,
            members=tuple(sorted(set(members) - self.dropped)),
            period_s=s.round_period_s,
            collect_s=s.collect_s,
            max_rounds=s.max_rounds,
            courtesy_rounds=s.courtesy_rounds,
        )
        if run.decision_due(now_s):  # every round is over: ask the members for their plan, then decide
            run.decide_not_before_s = now_s + 2.0 * run.period_s
            self.send(Plan(self.id, order.command_id, plan_id, REQUEST_ROUND, {}))
        self.run = run
        if self.energy is not None:
            self.energy.refresh(now_s)
        self._report(order.command_id, "planning", 0, now_s)
        return run

    def reform(
        self, cause: Order, t0: float, formation: Formation | None, members: tuple[int, ...], now_s: float
    ) -> None:
        """Re-plan the last formation (or `formation`) with `members`, under the command that caused
        it (a drop, or the one being flown when the swarm alive changed)."""
        last = self.last_run
        if formation is None and last is not None:
            formation = last.formation
            if last.estimate is not None and last.kind != "avoid":
                # Keep flying the way the formation was planned, even if caught mid-turn.
                heading = formation.heading_deg or last.estimate.heading_deg
                formation = formation.model_copy(update={"heading_deg": heading})
        if formation is None:
            self._report(cause.command_id, "done", 0, now_s)
            return
        command_id = cause.command_id
        plan_id = ((command_id & 0xFFFF) << 16) | (round(t0) & 0xFFFF)  # same on every member
        order = Order(command_id, Switch(formation=formation), cause.issued_s, members, cause.setup)
        self.start(order, plan_id, formation, t0, members, now_s)

    # ------------------------------------------------------------------ what members say
    def on_plan(self, msg: Plan, now_s: float) -> None:
        if msg.round == REQUEST_ROUND:
            self._answer(msg.plan_id, now_s)
            return
        run = self._run_of(msg.plan_id) or self._adopt_run(msg, now_s)
        if run is None:
            return
        body = msg.body
        poses = self.read_poses(body.get("poses", []))
        if poses is None:
            self.reporter.count("plan: malformed poses")
        elif not run.final:
            run.members = tuple(sorted({*run.members, *self._candidates_in(body)} - self.dropped))
            run.hear_poses(poses)
        est = Estimate.from_body(body["est"]) if "est" in body else None
        if est is not None and run.hear_complete(msg.aircraft_id, est) and run.final:
            self._repair(run, now_s)

    def _run_of(self, plan_id: int) -> PlanRun | None:
        for run in (self.run, self.last_run):
            if run is not None and run.plan_id == plan_id:
                return run
        return None

    def _candidates_in(self, body: dict) -> set[int]:
        try:
            return {int(i) for i in body.get("members", [])}
        except (TypeError, ValueError):
            self.reporter.count("plan: malformed members")
            return set()

    def _adopt_run(self, msg: Plan, now_s: float) -> PlanRun | None:
        """Join a plan run another member started (we missed its command, or noticed later)."""
        b = msg.body
        try:
            t0 = float(b["t0"])
            order = Order.from_body(b["order"])
            formation = Formation.model_validate(b["formation"])
        except (KeyError, TypeError, ValueError):
            self.reporter.count("plan: cannot adopt")
            return None
        precedence = (order.issued_s, t0, msg.plan_id)
        if any(run is not None and run.precedence > precedence for run in (self.run, self.last_run)):
            return None  # older than what we agree on or fly
        # Whom we know alive takes part too: a member that started the run without a peer it
        # missed for a while on a lossy radio would otherwise make the swarm re-plan twice (once
        # without the peer, once more when it is heard outside the plan).
        members = self._candidates_in(b) | self.alive(now_s)
        if self.id not in members:
            return None  # our vehicle does not answer: the others plan without us
        self.seen_commands.add(msg.command_id)
        return self.start(order, msg.plan_id, formation, t0, tuple(sorted(members)), now_s)

    def _answer(self, plan_id: int, now_s: float) -> None:
        """A member asks for a run's plan: send our latest round of it (at most once a round period)."""
        run = self._run_of(plan_id)
        if run is None or not run.final or not run.sent:
            return
        if now_s - self._answered_s.get(plan_id, -math.inf) < run.period_s:
            return
        self._answered_s[plan_id] = now_s
        self.send(self._round_message(run, max(run.sent), now_s))

    # ------------------------------------------------------------------ rounds
    def advance(self, now_s: float) -> None:
        """Decide if we can, send the round due, and let the run go once its courtesy is done."""
        run = self.run
        if run is None:
            return
        try:
            self._decide(run, now_s)
        except Exception as exc:  # a plan that cannot be computed fails the run, not the companion
            if strict():
                raise
            self.reporter.count(f"planning: {type(exc).__name__}", exc)
            self._fail(run, f"internal error while planning ({type(exc).__name__}: {exc})", now_s)
            return
        k = run.due_to_send(now_s)
        if k is not None and self.run is run:
            run.sent.add(k)
            self.send(self._round_message(run, k, now_s))
        if run.courtesy_done():
            self.run = None

    def _decide(self, run: PlanRun, now_s: float) -> None:
        """As soon as we can: every candidate's pose held, or a complete plan heard, or (the last
        round over) with the poses held."""
        k = run.round_at(now_s)
        if run.final or k is None:
            return
        k = min(k, run.max_rounds)
        if run.kind == "assemble":
            self._plan_assembly(run, k, now_s)
        elif run.complete:
            self._plan_from(run, {i: run.poses0[i] for i in run.members}, True, k, now_s)
        elif run.best is not None:
            self._adopt(run, run.best[1], k, now_s)
        elif run.decision_due(now_s):
            held = {i: run.poses0[i] for i in run.members if i in run.poses0}
            if 2 * len(held) <= len(run.members):
                heard = f"{len(held)} of {len(run.members)}"
                self._fail(run, f"heard the round-0 pose of only {heard} members", now_s)
                return
            self._plan_from(run, held, False, k, now_s)

    def _plan_assembly(self, run: PlanRun, k: int, now_s: float) -> None:
        """Everyone starts from the catapult: the plan needs no one's telemetry."""
        try:
            pose = launch_pose(run)
        except ValueError as exc:
            self._fail(run, str(exc), now_s)
            return
        self._plan_from(run, {i: pose for i in run.members}, True, k, now_s, own=pose)

    def _plan_from(
        self,
        run: PlanRun,
        poses: dict[int, Pose],
        complete: bool,
        k: int,
        now_s: float,
        own: Pose | None = None,
    ) -> None:
        error = self.executor.first_estimate(run, poses, self.id, complete)
        if error:
            self._fail(run, error, now_s)
            return
        assert run.estimate is not None
        run.hear_complete(self.id, run.estimate)
        run.final_round = k
        self._fly(run, own or poses.get(self.id) or self.planning_pose(run, now_s), now_s)

    def _adopt(self, run: PlanRun, estimate: Estimate, k: int, now_s: float) -> None:
        run.estimate = estimate
        run.final_round = k
        if self.id not in estimate.slots:
            self.run = None  # the swarm agreed without us: we re-join when it sees us outside it
            return
        self._fly(run, run.poses0.get(self.id) or self.planning_pose(run, now_s), now_s)

    def _repair(self, run: PlanRun, now_s: float) -> None:
        """A decided member heard a better complete plan: fly that one instead."""
        assert run.best is not None
        best = run.best[1]
        if run.estimate is not None and run.estimate.same_plan(best):
            return
        run.repairs += 1
        run.estimate = best
        if self.id in best.slots:
            self._fly(run, run.poses0.get(self.id) or self.planning_pose(run, now_s), now_s)

    def _fly(self, run: PlanRun, own: Pose | None, now_s: float) -> None:
        if own is None:
            self._fail(run, "no telemetry from the own vehicle to plan from", now_s)
            return
        outcome = self.executor.own_route(run, own, self.id)
        if isinstance(outcome, str):
            self._fail(run, outcome, now_s)
            return
        energy = self.energy
        # what it flies until its planned arrival (the route goes on past its slot, flown on)
        to_arrival_m = max(0.0, outcome.arrival_s - now_s) * run.kin.speed_mps
        refusal = "" if energy is None else energy.refusal(to_arrival_m, run.kin.speed_mps)
        if refusal:
            self._fail(run, refusal, now_s)
            return
        self.pilot.fly(outcome, launch_at_s(run, self.id), now_s)
        self.last_run = run
        metrics = {"planning_ms": run.planning_ms, "plan_repairs": float(run.repairs)}
        complete = run.estimate is not None and run.estimate.complete
        waypoints = tuple((float(x), float(y)) for x, y in outcome.route.waypoints)
        slot = (float(outcome.slot_xy[0]), float(outcome.slot_xy[1]))
        plan = PlanFacts(outcome.arrival_s, complete, waypoints, slot)
        self._report(run.command_id, "executing", run.rounds_used(), now_s, metrics, plan=plan)

    def _fail(self, run: PlanRun, reason: str, now_s: float) -> None:
        """The run cannot give a plan: say why, and keep flying the last one."""
        self._report(run.command_id, "failed", run.rounds_used(), now_s, detail=reason)
        if self.run is run:
            self.run = None
        self.reform_not_before_s = now_s + REFORM_BACKOFF_ROUNDS * self.schedule.round_period_s

    def _round_message(self, run: PlanRun, k: int, now_s: float) -> Plan:
        if self.id not in run.poses0:
            pose = launch_pose(run) if run.kind == "assemble" else self.planning_pose(run, now_s)
            if pose is not None:
                run.poses0[self.id] = pose  # plan from exactly what the others heard
        body = {
            "t0": run.t0_s,
            "order": run.order.to_body(),
            "formation": run.formation.model_dump(mode="json"),
            "members": list(run.members),
            "poses": poses_body(run.poses0),
        }
        if run.estimate is not None:
            body["est"] = run.estimate.to_body()
        return Plan(self.id, run.command_id, run.plan_id, k, body)

    def _report(
        self,
        command_id: int,
        status: str,
        rounds: int,
        now_s: float,
        metrics: dict[str, float] | None = None,
        detail: str = "",
        plan: PlanFacts | None = None,
    ) -> None:
        self.send(self.reporter.report(command_id, status, rounds, now_s, metrics, detail, plan))
