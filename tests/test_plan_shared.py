"""One plan per distinct input in a process (`plan_swarm_shared`): each caller gets its own copy.

Inputs are telemetry-like (a few metres and a fraction of a degree off a line abreast), as the
round-0 poses of a flying swarm are.
"""

from __future__ import annotations

import random
from dataclasses import replace

import numpy as np
import pytest

from companion import plan_runs
from companion.net.commands import Formation
from companion.plan_runs import plan_swarm_shared
from companion.planning.routes import RouteInfeasible
from companion.planning.types import Kinematics, Pose
from companion.swarm_plan import Task

KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)
TASK = Task(formation=Formation(shape="v", spacing_m=100.0), kin=KIN)


def noisy_line(n: int, seed: int) -> dict[int, Pose]:
    rng = random.Random(seed)
    return {
        i: Pose(
            round(rng.gauss(0.0, 3.0), 2), 100.0 * i + round(rng.gauss(0.0, 3.0), 2), 90.0 + rng.gauss(0, 0.3)
        )
        for i in range(1, n + 1)
    }


@pytest.fixture
def counted(monkeypatch: pytest.MonkeyPatch) -> list[int]:
    """The calls that reach the planner itself; the process-wide memo starts empty."""
    calls: list[int] = []
    real = plan_runs.plan_swarm

    def counting(task: Task, poses: dict[int, Pose], complete: bool = True):  # type: ignore[no-untyped-def]
        calls.append(len(poses))
        return real(task, poses, complete)

    monkeypatch.setattr(plan_runs, "plan_swarm", counting)
    monkeypatch.setattr(plan_runs, "_shared", {})
    return calls


def test_the_same_inputs_are_planned_once_and_every_caller_gets_its_own_equal_copy(
    counted: list[int],
) -> None:
    poses = noisy_line(8, seed=3)
    ticks = iter(range(100))
    first, first_s = plan_swarm_shared(TASK, poses, True, lambda: float(next(ticks)))
    second, second_s = plan_swarm_shared(TASK, dict(poses), True, lambda: 0.0)
    assert counted == [8]
    assert first_s == second_s == 1.0  # the computing time, reported by every caller
    assert first is not second and first.estimate is not second.estimate
    assert first.estimate.same_plan(second.estimate)
    for a, b in zip(first.routes.routes, second.routes.routes, strict=True):
        assert np.array_equal(a.waypoints, b.waypoints)
    first.estimate.slots.clear()  # one caller changing its copy leaves the others' alone
    third, _ = plan_swarm_shared(TASK, poses, True, lambda: 0.0)
    assert third.estimate.same_plan(second.estimate) and counted == [8]


def test_inputs_that_differ_at_all_are_planned_again(counted: list[int]) -> None:
    poses = noisy_line(6, seed=5)
    plan_swarm_shared(TASK, poses, True, lambda: 0.0)
    moved = {**poses, 4: replace(poses[4], x_m=poses[4].x_m + 1e-9)}
    plan_swarm_shared(TASK, moved, True, lambda: 0.0)
    plan_swarm_shared(TASK, poses, False, lambda: 0.0)
    plan_swarm_shared(replace(TASK, safe_distance_m=60.0), poses, True, lambda: 0.0)
    assert counted == [6, 6, 6, 6]


def test_a_failing_plan_is_not_kept(counted: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    def infeasible(task: Task, poses: dict[int, Pose], complete: bool = True):  # type: ignore[no-untyped-def]
        counted.append(-1)
        raise RouteInfeasible(0, "no route")

    monkeypatch.setattr(plan_runs, "plan_swarm", infeasible)
    for _ in range(2):
        with pytest.raises(RouteInfeasible):
            plan_swarm_shared(TASK, noisy_line(4, seed=1), True, lambda: 0.0)
    assert counted == [-1, -1]
