"""One row of a sweep: what a point's run gave (pure).

A worker turns report.json (swarm/report.py's document) into a RunRow once: the judged
figures the summary needs as typed fields (`Outcome`), and every figure of the report
flattened to dotted columns for runs.parquet. Nothing downstream reads the report again.
"""

from __future__ import annotations

import traceback
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from swarm.sweep_spec import Point, Success

Scalar = float | int | str | bool | None
State = Literal["done", "failed", "error", "timeout", "crashed"]
# done: every command done (`swarm run` exits 0); failed: one was not (exit 1); error: the
# run raised; timeout: it ran past the SPEC's timeout_s and was cancelled; crashed: its worker died.
LAST_LINES = 6  # traceback lines kept in a row
UNMEASURED = ("wall_time_s",)  # report keys not copied: the row has its own wall time
WALL_CLOCK = ("planning_ms",)  # figures measured on the wall clock: they differ run to run


class Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class ExceptionInfo(Frozen):
    """Why a run has no report: the exception's type, message and the last traceback lines."""

    type: str
    message: str
    last_lines: str

    @classmethod
    def of(cls, exc: BaseException) -> ExceptionInfo:
        lines = "".join(traceback.format_exception(exc)).rstrip().splitlines()
        return cls(type=type(exc).__name__, message=str(exc)[:500], last_lines="\n".join(lines[-LAST_LINES:]))


class Outcome(Frozen):
    """A run judged against the SPEC's success rule, over its judged commands."""

    success: bool
    commands_done: int
    commands: int
    collisions: int
    formation_error_m: float | None  # the largest formation_error_max_m of the judged commands
    arrival_spread_s: float | None  # the largest arrival_spread_s
    comm_rounds: int | None  # the most rounds
    min_separation_m: float | None
    # the separation rule over the whole run (report.json's `separation`, docs/swarm-run.md)
    separation_violations: int = 0  # violation episodes: any is not a success
    closest_pair: tuple[int, int] | None = None  # by the rule's ratio
    closest_horizontal_m: float | None = None
    closest_vertical_m: float | None = None


class RunRow(Frozen):
    """One line of the journal and one row of runs.parquet."""

    point: Point
    state: State
    outcome: Outcome | None = None
    figures: dict[str, Scalar] = {}
    exception: ExceptionInfo | None = None
    wall_s: float

    def comparable(self) -> tuple[Point, State, Outcome | None, dict[str, Scalar]]:
        """The row without what the wall clock measured: equal for the same point, whatever
        the worker, the worker count or the order (the sweep's determinism)."""
        return self.point, self.state, self.outcome, without_wall_clock(self.figures)


def without_wall_clock(figures: dict[str, Scalar]) -> dict[str, Scalar]:
    return {k: v for k, v in figures.items() if not k.endswith(WALL_CLOCK + UNMEASURED)}


def _max(values: list[Any]) -> Any:
    present = [v for v in values if v is not None]
    return max(present) if present else None


def judge(report: dict[str, Any], success: Success) -> Outcome:
    """Success: every judged command done, 0 collisions, 0 separation violations (the whole
    run's, as collisions), formation error (and arrival spread, if the SPEC bounds it) within
    tolerance; a figure never measured is not within tolerance."""
    commands = report["commands"]
    if success.command is not None:
        commands = commands[success.command : success.command + 1]
    error = _max([c["formation_error_max_m"] for c in commands])
    spread = _max([c["arrival_spread_s"] for c in commands])
    done = sum(c["status"] == "done" for c in commands)

    def within(c: dict[str, Any]) -> bool:
        e, s = c["formation_error_max_m"], c["arrival_spread_s"]
        ok_spread = success.arrival_spread_s is None or (s is not None and s <= success.arrival_spread_s)
        return e is not None and e <= success.formation_error_m and ok_spread

    separation = report["separation"]
    violations = separation["violations"]
    safe = report["collisions"] == 0 and violations == 0
    ok = bool(commands) and done == len(commands) and safe and all(map(within, commands))
    pair = separation["closest_pair"]
    return Outcome(
        success=ok,
        commands_done=done,
        commands=len(commands),
        collisions=report["collisions"],
        formation_error_m=error,
        arrival_spread_s=spread,
        comm_rounds=_max([c["comm_rounds"] for c in commands]),
        min_separation_m=report["min_separation_m"],
        separation_violations=violations,
        closest_pair=None if pair is None else (pair[0], pair[1]),
        closest_horizontal_m=separation["horizontal_m"],
        closest_vertical_m=separation["vertical_m"],
    )


def flatten(value: Any, prefix: str = "") -> dict[str, Scalar]:
    """Nested mappings and lists as dotted keys (lists 0-based, as scenario paths are)."""
    if isinstance(value, dict):
        items = [(str(k), v) for k, v in value.items()]
    elif isinstance(value, list | tuple):
        items = [(str(i), v) for i, v in enumerate(value)]
    else:
        return {prefix: value}
    out: dict[str, Scalar] = {}
    for key, sub in items:
        out.update(flatten(sub, f"{prefix}.{key}" if prefix else key))
    return out


def report_row(point: Point, report: dict[str, Any], success: Success, wall_s: float) -> RunRow:
    """The row of a run that finished (whatever its commands did)."""
    outcome = judge(report, success)
    figures = flatten({k: v for k, v in report.items() if k not in UNMEASURED})
    state: State = "done" if all(c["status"] == "done" for c in report["commands"]) else "failed"
    return RunRow(point=point, state=state, outcome=outcome, figures=figures, wall_s=wall_s)


def exception_row(point: Point, state: State, exc: BaseException, wall_s: float) -> RunRow:
    """The row of a run that raised, timed out or lost its worker."""
    return RunRow(point=point, state=state, exception=ExceptionInfo.of(exc), wall_s=wall_s)
