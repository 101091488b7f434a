"""Folding each member's latest Progress into one command status (pure, no I/O).

Each companion reports its own view of a command. The command is `failed` as soon as one
aircraft reports failed (its reason is the command's), `done` once every expected aircraft
reports done, otherwise the least advanced status any expected aircraft reports. comm_rounds
is the largest count reported, the planned arrival the latest any member planned (the
deadline follows it), the plan complete only when every reporting member planned from every
pose; each shown metric is the worst (largest) value any aircraft reported, since the
metrics are errors, spreads and times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from companion.net.kinds import PROGRESS_ORDER, ProgressStatus
from companion.net.messages import Progress


@dataclass(slots=True, frozen=True)
class Summary:
    status: ProgressStatus
    comm_rounds: int
    metrics: dict[str, float]
    reason: str = ""
    planned_arrival_s: float | None = None
    plan_complete: bool = False


def summarise(reports: Mapping[int, Progress], expected: frozenset[int]) -> Summary:
    """The command's status from each aircraft's latest report."""
    rounds = max((r.comm_rounds for r in reports.values()), default=0)
    metrics: dict[str, float] = {}
    for report in reports.values():
        for name, value in report.metrics.items():
            metrics[name] = max(value, metrics.get(name, value))
    metrics["reporting_aircraft"] = float(len(reports))
    arrivals = [r.planned_arrival_s for r in reports.values() if r.planned_arrival_s is not None]
    planned = [r for r in reports.values() if r.planned_arrival_s is not None]
    arrival = max(arrivals, default=None)
    complete = bool(planned) and all(r.plan_complete for r in planned)
    failed = sorted(i for i, r in reports.items() if r.status == ProgressStatus.FAILED)
    if failed:
        why = reports[failed[0]].detail or "reported failed"
        return Summary(
            ProgressStatus.FAILED, rounds, metrics, f"aircraft {failed[0]}: {why}", arrival, complete
        )
    mine = [
        ProgressStatus(reports[i].status)
        for i in sorted(expected)
        if i in reports and reports[i].status in PROGRESS_ORDER
    ]
    waiting_for = expected - reports.keys()
    if not waiting_for and mine and all(s == ProgressStatus.DONE for s in mine):
        return Summary(ProgressStatus.DONE, rounds, metrics, "", arrival, complete)
    least = min(mine, key=PROGRESS_ORDER.index, default=ProgressStatus.ACCEPTED)
    if least == ProgressStatus.DONE:  # done where reported, but some expected aircraft have not reported yet
        least = ProgressStatus.EXECUTING
    return Summary(least, rounds, metrics, "", arrival, complete)
