"""What a companion tells the ground station: its progress on a command, and what went wrong.

`report` records a status change and returns the Progress to send; `repeat` gives the latest
again every `repeat_s`, so a lossy link cannot hide a command's end; `guarded` runs a handler
and counts anything it raises by where and what (`errors`, carried in every Progress as
`errors.<where>: <exception>`), never letting it escape: the aircraft flies on.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable

from companion.agent_config import Status
from companion.net.messages import Progress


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
    ) -> Progress:
        """Record a command's new status (metrics are added to what it reported before)."""
        if command_id != self.status.command_id:
            self.status = Status(command_id)
        self.status.status = status
        self.status.comm_rounds = rounds
        self.status.detail = detail[:200]
        if metrics:
            self.status.metrics.update(metrics)
        self._next_repeat_s = now_s + self.repeat_s
        return self.progress()

    def progress(self) -> Progress:
        s = self.status
        errors = {f"errors.{reason}": float(n) for reason, n in sorted(self.errors.items())}
        return Progress(
            self.aircraft_id, s.command_id, s.status, s.comm_rounds, {**s.metrics, **errors}, s.detail
        )

    def repeat(self, now_s: float) -> Progress | None:
        """The latest Progress again, when it is due."""
        if not self.status.status or now_s < self._next_repeat_s:
            return None
        self._next_repeat_s = now_s + self.repeat_s
        return self.progress()

    def count(self, reason: str, exc: BaseException | None = None) -> None:
        self.errors[reason] += 1
        self.last_error = reason if exc is None else f"{reason}: {exc!r}"

    def guarded(self, where: str, handler: Callable[..., None], *args: object) -> None:
        """Run one handler; anything it raises is counted, never propagated."""
        try:
            handler(*args)
        except Exception as exc:
            self.count(f"{where}: {type(exc).__name__}", exc)
