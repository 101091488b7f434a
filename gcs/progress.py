"""Folding per-aircraft Progress messages into one command status (pure, no I/O).

Each companion reports its own view of a command. The command is `failed` as soon as one
aircraft reports failed, `done` once every expected aircraft reports done, otherwise the
least advanced status any aircraft reports. comm_rounds is the largest count reported;
each metric is the worst (largest) value any aircraft reported, since the metrics are
errors, spreads and times.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ORDER = ("accepted", "planning", "executing", "done")


@dataclass(slots=True, frozen=True)
class CommandProgress:
    status: str
    comm_rounds: int
    metrics: dict[str, float]


@dataclass
class ProgressTracker:
    """Per-command, per-aircraft latest report; `expected` are the aircraft that must finish.

    `expect(command_id, aircraft)` names the aircraft one command waits for (the swarm's members
    when it was sent: fewer after a drop); other commands wait for `expected`.
    """

    expected: frozenset[int]
    reports: dict[int, dict[int, tuple[str, int, dict[str, float]]]] = field(default_factory=dict)
    expected_by_command: dict[int, frozenset[int]] = field(default_factory=dict)

    def expect(self, command_id: int, aircraft: frozenset[int]) -> None:
        self.expected_by_command[command_id] = aircraft

    def update(
        self, command_id: int, aircraft_id: int, status: str, comm_rounds: int, metrics: dict[str, float]
    ) -> CommandProgress:
        by_aircraft = self.reports.setdefault(command_id, {})
        by_aircraft[aircraft_id] = (status, comm_rounds, dict(metrics))
        return summarise(by_aircraft, self.expected_by_command.get(command_id, self.expected))


def summarise(
    by_aircraft: dict[int, tuple[str, int, dict[str, float]]], expected: frozenset[int]
) -> CommandProgress:
    """The command's status from each aircraft's latest (status, rounds, metrics)."""
    statuses = {aircraft: report[0] for aircraft, report in by_aircraft.items()}
    rounds = max((report[1] for report in by_aircraft.values()), default=0)
    metrics: dict[str, float] = {}
    for _status, _rounds, values in by_aircraft.values():
        for name, value in values.items():
            metrics[name] = max(value, metrics.get(name, value))
    metrics["reporting_aircraft"] = float(len(by_aircraft))
    if "failed" in statuses.values():
        return CommandProgress("failed", rounds, metrics)
    waiting_for = expected - statuses.keys()
    known = [s for s in statuses.values() if s in ORDER]
    if not waiting_for and known and all(s == "done" for s in known):
        return CommandProgress("done", rounds, metrics)
    least = min(known, key=ORDER.index, default="accepted")
    if least == "done":  # done where reported, but some expected aircraft have not reported yet
        least = "executing"
    return CommandProgress(least, rounds, metrics)
