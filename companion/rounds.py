"""Communication events (rounds) of one plan, as one companion sees them (pure bookkeeping).

A plan run agrees on a formation plan in rounds k = 0, 1, ... at `t0_s + k * period_s`:
- round 0: every member broadcasts its pose predicted to the planning instant; each member
  plans from what it holds (fresh round-0 poses, else peers' last beacons, dead-reckoned to
  the planning instant when enabled, or used stale when not). A member that heard every
  other member fresh is `complete`: its plan is exact and final at once.
- round k >= 1: every member still deciding broadcasts its estimate (reference point, common
  length, slots, and whether it is complete). A member adopts any complete estimate it
  hears; otherwise it averages the references it holds (the self-inclusive consensus of
  eq. 5-6), takes the longest common length, and becomes final when every member's estimate
  arrived and agrees within tolerance, or at the last round. A member that has become final
  answers one more round so the others can adopt its estimate.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from companion.net.commands import Formation, Order
from companion.planning.formations import FormationSpec
from companion.planning.types import FloatArray, Pose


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


@dataclass(slots=True)
class PlanRun:
    """One plan being agreed: schedule, members, what was heard in each round, the outcome."""

    order: Order  # the command (a re-plan after a lost or returning peer: a switch to the last formation)
    formation: Formation  # the formation to end in
    spec: FormationSpec  # its slot geometry
    plan_id: int
    t0_s: float  # round 0 starts here
    plan_at_s: float  # the planning instant every route starts from
    members: tuple[int, ...]
    period_s: float
    collect_s: float
    max_rounds: int
    poses0: dict[int, Pose] = field(default_factory=dict)  # fresh round-0 poses heard
    heard: dict[int, dict[int, Estimate]] = field(default_factory=dict)  # round -> member -> estimate
    sent: set[int] = field(default_factory=set)
    evaluated: set[int] = field(default_factory=set)
    estimate: Estimate | None = None
    final_round: int | None = None
    planning_ms: float = 0.0

    @property
    def command_id(self) -> int:
        return self.order.command_id

    @property
    def kind(self) -> str:
        return self.order.kind

    def round_start_s(self, k: int) -> float:
        return self.t0_s + k * self.period_s

    @property
    def final(self) -> bool:
        return self.final_round is not None

    def courtesy_done(self) -> bool:
        """Final, and the one round answered after becoming final has gone out (or cannot)."""
        if self.final_round is None:
            return False
        k = self.final_round + 1
        return k in self.sent or k > self.max_rounds

    def rounds_used(self) -> int:
        return 0 if self.final_round is None else self.final_round + 1

    def due_to_send(self, now_s: float) -> int | None:
        """The round whose message should go out now, if any."""
        k = 0 if not self.sent else max(self.sent) + 1
        if self.final_round is not None and k > self.final_round + 1:
            return None
        if k > self.max_rounds:
            return None
        if k >= 1 and self.estimate is None:
            return None  # round k - 1 not evaluated yet: nothing to say
        return k if now_s >= self.round_start_s(k) else None

    def due_to_evaluate(self, now_s: float) -> int | None:
        """The round whose collection window has closed and that has not been evaluated."""
        if self.final:
            return None
        k = 0 if not self.evaluated else max(self.evaluated) + 1
        if k not in self.sent:
            return None
        return k if now_s >= self.round_start_s(k) + self.collect_s else None

    def hear(self, k: int, sender: int, estimate: Estimate) -> None:
        self.heard.setdefault(k, {})[sender] = estimate

    def combine(self, k: int, own_id: int, agree_tol_m: float) -> bool:
        """Fold round k's estimates into ours (k >= 1); True when ours is now final."""
        assert self.estimate is not None
        heard = {i: e for i, e in self.heard.get(k, {}).items() if i in self.members and i != own_id}
        complete = [heard[i] for i in sorted(heard) if heard[i].complete]
        if complete:
            self.estimate = complete[0]
            return True
        own = self.estimate
        refs = np.array([own.reference_xy, *(e.reference_xy for e in heard.values())])
        mean = refs.mean(axis=0)
        spread = float(np.max(np.hypot(*(refs - mean).T)))
        own.reference_xy = mean
        own.common_length_m = max([own.common_length_m, *(e.common_length_m for e in heard.values())])
        # Slots must not clash: on any disagreement everyone converges on the lowest id's.
        same_slots = all(e.slots == own.slots and e.layers == own.layers for e in heard.values())
        if not same_slots:
            lowest = min(heard)
            if lowest < own_id:
                own.slots = dict(heard[lowest].slots)
                own.layers = dict(heard[lowest].layers)
                own.sides = dict(heard[lowest].sides)
        everyone = len(heard) == len(self.members) - 1
        return (everyone and same_slots and spread <= agree_tol_m) or k >= self.max_rounds
