"""What a companion tells the ground station: its progress on a command, and what went wrong.

`report` records a status change and returns the Progress to send; `repeat` gives the latest
again every `repeat_s`, so a lossy link cannot hide a command's end; `guarded` runs a handler
and counts anything it raises by where and what (`errors`, carried in every Progress's
`errors` field as `<where>: <exception>` -> count), never letting it escape: the aircraft flies on.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

from companion.agent_config import Status
from companion.net.messages import MAX_COUNTED_REASONS, MAX_ROUTE_POINTS, MAX_TEXT_CHARS, Progress
from vehicle.strict import strict


@dataclass(frozen=True, slots=True)
class PlanFacts:
    """What the ground station's deadline rests on: when the plan arrives, and whether it was
    planned from every member's pose; and what its map draws: the route and where it ends."""

    planned_arrival_s: float
    complete: bool
    route: tuple[tuple[float, float], ...] = ()
    slot: tuple[float, float] | None = None


class Reporter:
    """The progress reports and error counts of companion `aircraft_id`."""

    def __init__(self, aircraft_id: int, repeat_s: float) -> None:
        self.aircraft_id = aircraft_id
        self.repeat_s = repeat_s
        self.status = Status()
        self.errors: Counter[str] = Counter()  # cases not handled, by reason
        self.last_error = ""
        self._next_repeat_s = math.inf

    def report(
        self,
        command_id: int,
        status: str,
        rounds: int,
        now_s: float,
        metrics: dict[str, float] | None = None,
        detail: str = "",
        plan: PlanFacts | None = None,
    ) -> Progress:
        """Record a command's new status (metrics are added to what it reported before; the
        plan's facts, once given, stay until the next command)."""
        if command_id != self.status.command_id:
            self.status = Status(command_id)
        self.status.status = status
        self.status.comm_rounds = rounds
        self.status.detail = detail[:200]
        if metrics:
            self.status.metrics.update(metrics)
        if plan is not None:
            self.status.planned_arrival_s = plan.planned_arrival_s
            self.status.plan_complete = plan.complete
            # a route too long to carry is not shown rather than shown cut short
            self.status.route = list(plan.route) if len(plan.route) <= MAX_ROUTE_POINTS else []
            self.status.slot = plan.slot
        self._next_repeat_s = now_s + self.repeat_s
        return self.progress()

    def progress(self) -> Progress:
        s = self.status
        errors = dict(sorted(self.errors.items())[:MAX_COUNTED_REASONS])
        return Progress(
            self.aircraft_id,
            s.command_id,
            s.status,
            s.comm_rounds,
            dict(s.metrics),
            s.detail,
            s.planned_arrival_s,
            s.plan_complete,
            errors,
            s.route,
            s.slot,
        )

    def repeat(self, now_s: float) -> Progress | None:
        """The latest Progress again, when it is due."""
        if not self.status.status or now_s < self._next_repeat_s:
            return None
        self._next_repeat_s = now_s + self.repeat_s
        return self.progress()

    def count(self, reason: str, exc: BaseException | None = None) -> None:
        self.errors[reason[:MAX_TEXT_CHARS]] += 1
        self.last_error = reason if exc is None else f"{reason}: {exc!r}"

    def guarded(self, where: str, handler: Callable[..., None], *args: object) -> None:
        """Run one handler; anything it raises is counted, never propagated (raised in strict mode)."""
        try:
            handler(*args)
        except Exception as exc:
            if strict():
                raise
            self.count(f"{where}: {type(exc).__name__}", exc)
