"""A sweep's figures from its rows (pure): the success rule, flattening, Wilson intervals, groups."""

from __future__ import annotations

from typing import Any

import pytest

from swarm.sweep_results import summarise, wilson
from swarm.sweep_row import exception_row, flatten, judge, report_row
from swarm.sweep_spec import Point, Success


def _command(status: str = "done", error: float | None = 2.0, spread: float | None = 0.1) -> dict[str, Any]:
    return {
        "command": "switch",
        "status": status,
        "comm_rounds": 2,
        "formation_error_max_m": error,
        "arrival_spread_s": spread,
    }


def _report(*commands: dict[str, Any], collisions: int = 0, violations: int = 0) -> dict[str, Any]:
    separation = {"closest_pair": [1, 2], "horizontal_m": 40.0, "vertical_m": 45.0, "violations": violations}
    return {
        "collisions": collisions,
        "min_separation_m": 80.0,
        "separation": separation,
        "commands": list(commands),
        "wall_time_s": 3.0,
    }


@pytest.mark.parametrize(
    ("successes", "runs", "lo", "hi"),
    [(0, 10, 0.0, 0.2775), (5, 10, 0.2366, 0.7634), (10, 10, 0.7225, 1.0), (1, 1, 0.2065, 1.0)],
)
def test_wilson_interval_matches_the_textbook(successes: int, runs: int, lo: float, hi: float) -> None:
    got = wilson(successes, runs)
    assert got == pytest.approx((lo, hi), abs=1e-4)


def test_success_needs_every_command_done_no_collision_and_errors_within_tolerance() -> None:
    rule = Success(formation_error_m=10.0)
    assert judge(_report(_command(), _command()), rule).success
    assert not judge(_report(_command(), _command("failed")), rule).success
    assert not judge(_report(_command(), collisions=1), rule).success
    assert not judge(_report(_command(), violations=1), rule).success  # the separation rule broken
    assert not judge(_report(_command(error=10.5)), rule).success
    assert not judge(_report(_command(error=None)), rule).success  # never measured
    assert judge(_report(_command(spread=0.5)), rule).success
    assert not judge(_report(_command(spread=0.5)), Success(arrival_spread_s=0.3)).success
    # judging one command: the other one's figures neither count nor are reported
    only = Success(command=1)
    outcome = judge(_report(_command(error=30.0), _command(error=4.0)), only)
    assert outcome.success and outcome.formation_error_m == 4.0 and outcome.commands == 1


def test_flatten_names_every_figure_by_its_path() -> None:
    flat = flatten({"a": 1, "commands": [{"status": "done", "members": [1, 2]}], "n": {"sent": 3}})
    assert flat == {
        "a": 1,
        "commands.0.status": "done",
        "commands.0.members.0": 1,
        "commands.0.members.1": 2,
        "n.sent": 3,
    }


def test_rows_group_by_scenario_and_axes_pooling_seeds() -> None:
    rule = Success()

    def row(seed: int, loss: float, error: float) -> Any:
        point = Point(scenario="s.yaml", seed=seed, overrides=(("network.loss", loss),))
        return report_row(point, _report(_command(error=error)), rule, 1.0)

    crashed = exception_row(
        Point(scenario="s.yaml", seed=3, overrides=(("network.loss", 0.2),)),
        "crashed",
        RuntimeError("gone"),
        2.0,
    )
    rows = [row(1, 0.0, 1.0), row(2, 0.0, 3.0), row(1, 0.2, 2.0), row(2, 0.2, 12.0), crashed]
    assert rows[0].state == "done" and "wall_time_s" not in rows[0].figures
    unfinished = report_row(rows[0].point, _report(_command(), _command("executing")), rule, 1.0)
    assert unfinished.state == "failed" and unfinished.outcome is not None and not unfinished.outcome.success
    assert crashed.exception is not None and crashed.exception.type == "RuntimeError"
    groups = summarise(rows)
    assert [(g.axes, g.runs, g.successes, g.errors) for g in groups] == [
        ((("network.loss", 0.0),), 2, 2, 0),
        ((("network.loss", 0.2),), 3, 1, 1),
    ]
    assert groups[0].formation_error_median_m == 2.0
    assert groups[1].formation_error_p95_m == pytest.approx(2.0 + 0.95 * 10.0)
    assert (groups[1].success_lo, groups[1].success_hi) == wilson(1, 3)
