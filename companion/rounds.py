"""Communication events (rounds) of one plan, as one companion sees them (pure bookkeeping).

A plan run agrees on a formation plan in rounds k = 0, 1, ... at `t0_s + k * period_s`. Every
member broadcasts, each round, every round-0 pose it holds (its own pose predicted to the
planning instant, and the others' it has heard, directly or relayed) and, once it has one,
its estimate of the plan. So a pose lost on one link still arrives by another a round later.

- A member that holds the round-0 pose of every candidate is *complete*: it plans the swarm
  from exactly those poses (the full-connectivity consensus of eq. 5-6, which every complete
  member computes alike) and is final at once. Under full connectivity that is round 0, the
  single communication event the paper claims.
- A member that hears a complete estimate adopts it (the best one: most members, then the
  lowest sender) and is final.
- At round `max_rounds` a member still without either decides with the poses it holds, if it
  holds a majority of the candidates (a candidate whose pose nobody relayed is left out, and
  re-joins later when it is heard); else the run fails and the formation flown stays.
- A final member still sends `courtesy_rounds` rounds so the others can adopt its plan, and a
  decided member that then hears a better complete estimate adopts it (a repair).
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from companion.net.commands import Formation, Order
from companion.planning.formations import FormationSpec
from companion.planning.types import FloatArray, Kinematics, Pose


@dataclass(slots=True)
class Estimate:
    """A member's view of the plan: enough for another member to adopt it."""

    reference_xy: FloatArray
    heading_deg: float
    forward_m: float
    common_length_m: float
    slots: dict[int, int]  # member id -> slot index
    complete: bool
    layers: dict[int, int] = field(default_factory=dict)  # member id -> altitude layer
    sides: dict[int, float] = field(default_factory=dict)  # member id -> excursion side (+1 right)

    def to_body(self) -> dict[str, Any]:
        return {
            "ref": [float(self.reference_xy[0]), float(self.reference_xy[1])],
            "h": self.heading_deg,
            "d": self.forward_m,
            "c": self.common_length_m,
            "slots": [[i, k] for i, k in sorted(self.slots.items())],
            "layers": [[i, k] for i, k in sorted(self.layers.items())],
            "sides": [[i, v] for i, v in sorted(self.sides.items())],
            "complete": self.complete,
        }

    @staticmethod
    def from_body(body: Mapping[str, Any]) -> Estimate | None:
        """The estimate in a Plan body, or None if the body does not hold one."""
        try:
            ref = body["ref"]
            return Estimate(
                reference_xy=np.array([float(ref[0]), float(ref[1])]),
                heading_deg=float(body["h"]),
                forward_m=float(body["d"]),
                common_length_m=float(body["c"]),
                slots={int(i): int(k) for i, k in body["slots"]},
                complete=bool(body["complete"]),
                layers={int(i): int(k) for i, k in body.get("layers", [])},
                sides={int(i): float(v) for i, v in body.get("sides", [])},
            )
        except (KeyError, TypeError, ValueError, IndexError):
            return None

    def same_plan(self, other: Estimate) -> bool:
        return self.to_body() == other.to_body()


def poses_body(poses: Mapping[int, Pose]) -> list[list[float]]:
    """[[id, x, y, heading, altitude offset], ...] (docs/swarm-bus.md)."""
    return [[i, p.x_m, p.y_m, p.heading_deg, p.alt_offset_m] for i, p in sorted(poses.items())]


def poses_from_body(body: Any) -> dict[int, Pose] | None:
    """The round-0 poses in a Plan body ([[id, x, y, heading, altitude offset], ...]; a member of
    an older build sends no altitude offset: 0, the formation altitude), or None if malformed."""
    try:
        out = {}
        for entry in body:
            if len(entry) not in (4, 5):
                return None
            i, *values = entry
            numbers = [float(v) for v in values]
            if not all(map(math.isfinite, numbers)):  # per pose, every member, every round: no numpy
                return None
            out[int(i)] = Pose(*numbers)
        return out
    except (TypeError, ValueError):
        return None


@dataclass(slots=True)
class PlanRun:
    """One plan being agreed: schedule, candidates, what was heard, the outcome."""

    order: Order  # the command (a re-plan after a lost or returning peer: a switch to the last formation)
    formation: Formation  # the formation to end in
    spec: FormationSpec  # its slot geometry
    plan_id: int
    t0_s: float  # round 0 starts here
    plan_at_s: float  # the planning instant every route starts from
    members: tuple[int, ...]  # the candidates: who should take part
    kin: Kinematics  # what the routes are planned with
    period_s: float
    collect_s: float
    max_rounds: int
    courtesy_rounds: int = 1
    poses0: dict[int, Pose] = field(default_factory=dict)  # round-0 poses held (own, heard, relayed)
    best: tuple[int, Estimate] | None = None  # the best complete estimate heard: (sender, estimate)
    sent: set[int] = field(default_factory=set)
    estimate: Estimate | None = None
    decide_not_before_s: float = -math.inf  # a member that started late first asks for the plan
    final_round: int | None = None
    planning_ms: float = 0.0
    repairs: int = 0  # decided plans replaced by a better complete one heard later

    @property
    def command_id(self) -> int:
        return self.order.command_id

    @property
    def kind(self) -> str:
        return self.order.kind

    @property
    def precedence(self) -> tuple[float, float, int]:
        """Which of two runs is newer: the later command (the director sends them in the order they
        run, so a preempting command with a high id still precedes the queued ones after it), then
        the later re-plan of it."""
        return (self.order.issued_s, self.t0_s, self.plan_id)

    def round_start_s(self, k: int) -> float:
        return self.t0_s + k * self.period_s

    @property
    def final(self) -> bool:
        return self.final_round is not None

    @property
    def last_round(self) -> int:
        """The last round this member sends in (its courtesy rounds after deciding)."""
        decided = self.max_rounds if self.final_round is None else self.final_round
        return decided + self.courtesy_rounds

    def courtesy_done(self) -> bool:
        """Final, and the rounds it still owed the others have gone out."""
        return self.final and (max(self.sent, default=-1) >= self.last_round)

    def rounds_used(self) -> int:
        return 0 if self.final_round is None else self.final_round + 1

    @property
    def complete(self) -> bool:
        """Holding the round-0 pose of every candidate."""
        return all(i in self.poses0 for i in self.members)

    def due_to_send(self, now_s: float) -> int | None:
        """The round whose message should go out now, if any (late: the latest one due)."""
        k = 0 if not self.sent else max(self.sent) + 1
        if k > self.last_round:
            return None
        while k < self.last_round and now_s >= self.round_start_s(k + 1):
            k += 1  # a member that started late catches up instead of sending stale rounds
        return k if now_s >= self.round_start_s(k) else None

    def round_at(self, now_s: float) -> int | None:
        """The round running at now_s (None before round 0)."""
        if now_s < self.t0_s:
            return None
        return int((now_s - self.t0_s) // self.period_s)

    def decision_due(self, now_s: float) -> bool:
        """The last round's window has closed (and a late member has waited for answers)."""
        return now_s >= max(self.round_start_s(self.max_rounds) + self.collect_s, self.decide_not_before_s)

    def hear_poses(self, poses: Mapping[int, Pose]) -> None:
        for i, pose in poses.items():
            self.poses0.setdefault(i, pose)  # a member's round-0 pose never changes: the first copy holds

    def hear_complete(self, sender: int, estimate: Estimate) -> bool:
        """A complete estimate heard; True when it is now the best one (most members, lowest sender)."""
        if not estimate.complete:
            return False
        if self.best is not None:
            best_sender, best = self.best
            if (-len(best.slots), best_sender) <= (-len(estimate.slots), sender):
                return False
        self.best = (sender, estimate)
        return True


def flood_rounds(n: int, losses: list[float], rng: random.Random, max_rounds: int) -> int:
    """How many rounds n members need until every one is final, when each round every member sends
    every round-0 pose it holds and a frame of round k is lost with `losses[k]` (the last value
    for later rounds): a member is final once it holds every pose or hears from one that does.
    A model of the protocol for the preview (`swarm plan`); the flight counts its own rounds.
    One draw of `rng` per frame, receiver by receiver, each in sender order (as sent)."""
    held = np.eye(n, dtype=bool)  # held[i, j]: member i holds member j's round-0 pose
    final = np.full(n, n == 1)
    others = ~np.eye(n, dtype=bool)
    for k in range(max_rounds + 1):
        p = losses[min(k, len(losses) - 1)] if losses else 0.0
        draws = np.zeros((n, n))
        draws[others] = [rng.random() for _ in range(n * (n - 1))]  # row by row: receiver, sender
        heard: NDArray[np.bool_] = others & (draws >= p)
        complete = np.asarray(held.all(axis=1))  # what each sent, complete or not, before
        held = held | (heard.astype(np.int64) @ held.astype(np.int64) > 0)
        final = final | (heard & complete[None, :]).any(axis=1) | held.all(axis=1)
        if final.all():
            return k + 1
    return max_rounds + 1
