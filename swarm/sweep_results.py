"""The figures of a sweep from its rows (pure): flat records, groups by the axes, Wilson intervals.

Rows are grouped by scenario and the axes' values (seeds pooled). A group's success rate has
a 95 % Wilson score interval, which stays inside [0, 1] and is honest at a handful of runs
and at rates of 0 or 1, where the normal approximation claims a zero-width interval.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from swarm.sweep_row import Outcome, RunRow, Scalar
from swarm.sweep_spec import Point, Success

Z95 = 1.959963984540054  # two-sided 95 % normal quantile
SUCCESS_RULE = (
    "success = every judged command done, 0 collisions, 0 separation violations, "
    "formation_error_max_m <= {tol:g} m{spread}{which}; "
    "a run that raised, timed out or crashed is not a success"
)


def wilson(successes: int, runs: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a binomial proportion ((0, 1) when there are no runs)."""
    if runs == 0:
        return (0.0, 1.0)
    p = successes / runs
    denom = 1 + z * z / runs
    centre = (p + z * z / (2 * runs)) / denom
    half = z * math.sqrt(p * (1 - p) / runs + z * z / (4 * runs * runs)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def axis_value(value: Any) -> Scalar:
    """An axis value as one column cell: scalars as they are, mappings and lists as JSON."""
    return value if value is None or isinstance(value, bool | int | float | str) else json.dumps(value)


def record(row: RunRow) -> dict[str, Scalar]:
    """One runs.parquet row: point, state, judged figures, exception, wall time, the report."""
    out: dict[str, Scalar] = {"scenario": row.point.scenario, "seed": row.point.seed}
    out.update({path: axis_value(v) for path, v in row.point.overrides})
    out["state"] = row.state
    for f in Outcome.model_fields:
        out[f] = getattr(row.outcome, f) if row.outcome is not None else (False if f == "success" else None)
    exc = row.exception
    out["exception_type"] = exc.type if exc else None
    out["exception_message"] = exc.message if exc else None
    out["exception_last_lines"] = exc.last_lines if exc else None
    out["wall_s"] = row.wall_s
    out.update({f"report.{k}": v for k, v in row.figures.items()})
    return out


def columns(records: list[dict[str, Scalar]]) -> dict[str, list[Scalar]]:
    """Records as columns, in first-seen order; a key a record lacks is None there."""
    names = list(dict.fromkeys(k for r in records for k in r))
    return {n: [r.get(n) for r in records] for n in names}


def _quantile(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q)) if values else None


@dataclass(frozen=True, slots=True)
class GroupSummary:
    """One line of summary.csv and the printed table."""

    scenario: str
    axes: tuple[tuple[str, Scalar], ...]
    runs: int
    successes: int
    success_rate: float
    success_lo: float
    success_hi: float
    errors: int  # raised, timed out or crashed
    formation_error_median_m: float | None
    formation_error_p95_m: float | None
    arrival_spread_median_s: float | None
    arrival_spread_p95_s: float | None
    rounds_median: float | None
    rounds_p95: float | None
    min_separation_median_m: float | None
    min_separation_p5_m: float | None  # the low tail is the dangerous one
    violation_runs: int  # runs with a separation violation (the rule: horizontal or vertical)

    def as_record(self) -> dict[str, Scalar]:
        out: dict[str, Scalar] = {"scenario": self.scenario, **dict(self.axes)}
        out.update(
            {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("scenario", "axes")}
        )
        return out


def group_key(point: Point) -> tuple[str, tuple[tuple[str, Scalar], ...]]:
    return point.scenario, tuple((p, axis_value(v)) for p, v in point.overrides)


def summarise(rows: list[RunRow]) -> list[GroupSummary]:
    """One summary per (scenario, axes' values), in the order the rows come (grid order)."""
    groups: dict[tuple[str, tuple[tuple[str, Scalar], ...]], list[RunRow]] = {}
    for row in rows:
        groups.setdefault(group_key(row.point), []).append(row)
    out = []
    for (scenario, axes), members in groups.items():
        outcomes = [r.outcome for r in members if r.outcome is not None]

        def figure(name: str, outcomes: list[Outcome] = outcomes) -> list[float]:
            return [float(v) for o in outcomes if (v := getattr(o, name)) is not None]

        ok = sum(o.success for o in outcomes)
        lo, hi = wilson(ok, len(members))
        err, spread, rounds, sep = (
            figure(n) for n in ("formation_error_m", "arrival_spread_s", "comm_rounds", "min_separation_m")
        )
        out.append(
            GroupSummary(
                scenario=scenario,
                axes=axes,
                runs=len(members),
                successes=ok,
                success_rate=ok / len(members),
                success_lo=lo,
                success_hi=hi,
                errors=sum(r.state in ("error", "timeout", "crashed") for r in members),
                formation_error_median_m=_quantile(err, 50),
                formation_error_p95_m=_quantile(err, 95),
                arrival_spread_median_s=_quantile(spread, 50),
                arrival_spread_p95_s=_quantile(spread, 95),
                rounds_median=_quantile(rounds, 50),
                rounds_p95=_quantile(rounds, 95),
                min_separation_median_m=_quantile(sep, 50),
                min_separation_p5_m=_quantile(sep, 5),
                violation_runs=sum(o.separation_violations > 0 for o in outcomes),
            )
        )
    return out


def success_rule(success: Success) -> str:
    """The success definition, as printed with the table."""
    s, c = success.arrival_spread_s, success.command
    spread = f", arrival_spread_s <= {s:g} s" if s is not None else ""
    which = f" (judged: timeline command {c}, 0-based)" if c is not None else ""
    return SUCCESS_RULE.format(tol=success.formation_error_m, spread=spread, which=which)
