"""Folding per-aircraft Progress into one command status (pure, no I/O).

Each companion reports its own view of a command. The command is `failed` as soon as one
aircraft reports failed (its reason is the command's), `done` once every expected aircraft
reports done, otherwise the least advanced status any expected aircraft reports. comm_rounds
is the largest count reported; each metric is the worst (largest) value any aircraft
reported, since the metrics are errors, spreads and times.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

ORDER = ("accepted", "planning", "executing", "done")


@dataclass(slots=True, frozen=True)
class Report:
    """One aircraft's latest progress on a command."""

    status: str
    comm_rounds: int = 0
    metrics: dict[str, float] = field(default_factory=dict)
    detail: str = ""  # why, when failed


@dataclass(slots=True, frozen=True)
class Summary:
    status: str
    comm_rounds: int
    metrics: dict[str, float]
    reason: str = ""


def summarise(reports: Mapping[int, Report], expected: frozenset[int]) -> Summary:
    """The command's status from each aircraft's latest report."""
    rounds = max((r.comm_rounds for r in reports.values()), default=0)
    metrics: dict[str, float] = {}
    for report in reports.values():
        for name, value in report.metrics.items():
            metrics[name] = max(value, metrics.get(name, value))
    metrics["reporting_aircraft"] = float(len(reports))
    failed = sorted(i for i, r in reports.items() if r.status == "failed")
    if failed:
        why = reports[failed[0]].detail or "reported failed"
        return Summary("failed", rounds, metrics, f"aircraft {failed[0]}: {why}")
    mine = [reports[i].status for i in sorted(expected) if i in reports and reports[i].status in ORDER]
    waiting_for = expected - reports.keys()
    if not waiting_for and mine and all(s == "done" for s in mine):
        return Summary("done", rounds, metrics)
    least = min(mine, key=ORDER.index, default="accepted")
    if least == "done":  # done where reported, but some expected aircraft have not reported yet
        least = "executing"
    return Summary(least, rounds, metrics)
