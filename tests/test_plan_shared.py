"""Work shared by the companions given one `SharedWork`: one plan per distinct input, each caller
with its own copy; and agents given none share nothing.

Inputs are telemetry-like (a few metres and a fraction of a degree off a line abreast), as the
round-0 poses of a flying swarm are.
"""

from __future__ import annotations

import random
import sys
from dataclasses import replace

import numpy as np
import pytest

from companion import plan_runs, shared_work
from companion.agent import CompanionAgent
from companion.agent_config import AgentConfig
from companion.net.commands import Formation, Order, Switch
from companion.net.messages import Beacon
from companion.net.once import Once
from companion.planning.routes import RouteInfeasible
from companion.planning.types import Kinematics, Pose
from companion.rounds import poses_body
from companion.shared_work import SharedWork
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
    """The calls that reach the planner itself, shared or not."""
    calls: list[int] = []
    real = plan_runs.plan_swarm

    def counting(task: Task, poses: dict[int, Pose], complete: bool = True):  # type: ignore[no-untyped-def]
        calls.append(len(poses))
        return real(task, poses, complete)

    monkeypatch.setattr(plan_runs, "plan_swarm", counting)
    monkeypatch.setattr(shared_work, "plan_swarm", counting)
    return calls


def test_the_same_inputs_are_planned_once_and_every_caller_gets_its_own_equal_copy(
    counted: list[int],
) -> None:
    shared = SharedWork()
    poses = noisy_line(8, seed=3)
    ticks = iter(range(100))
    first, first_s = shared.plan_swarm(TASK, poses, True, lambda: float(next(ticks)))
    second, second_s = shared.plan_swarm(TASK, dict(poses), True, lambda: 0.0)
    assert counted == [8] and (shared.plans_computed, shared.plans_reused) == (1, 1)
    assert first_s == second_s == 1.0  # the computing time, reported by every caller
    assert first is not second and first.estimate is not second.estimate
    assert first.estimate.same_plan(second.estimate)
    for a, b in zip(first.routes.routes, second.routes.routes, strict=True):
        assert np.array_equal(a.waypoints, b.waypoints)
    first.estimate.slots.clear()  # one caller changing its copy leaves the others' alone
    third, _ = shared.plan_swarm(TASK, poses, True, lambda: 0.0)
    assert third.estimate.same_plan(second.estimate) and counted == [8]


def test_inputs_that_differ_at_all_are_planned_again(counted: list[int]) -> None:
    shared = SharedWork()
    poses = noisy_line(6, seed=5)
    shared.plan_swarm(TASK, poses, True, lambda: 0.0)
    moved = {**poses, 4: replace(poses[4], x_m=poses[4].x_m + 1e-9)}
    shared.plan_swarm(TASK, moved, True, lambda: 0.0)
    shared.plan_swarm(TASK, poses, False, lambda: 0.0)
    shared.plan_swarm(replace(TASK, safe_distance_m=60.0), poses, True, lambda: 0.0)
    assert counted == [6, 6, 6, 6] and shared.plans_reused == 0


def test_a_failing_plan_is_not_kept(counted: list[int], monkeypatch: pytest.MonkeyPatch) -> None:
    def infeasible(task: Task, poses: dict[int, Pose], complete: bool = True):  # type: ignore[no-untyped-def]
        counted.append(-1)
        raise RouteInfeasible(0, "no route")

    monkeypatch.setattr(shared_work, "plan_swarm", infeasible)
    shared = SharedWork()
    for _ in range(2):
        with pytest.raises(RouteInfeasible):
            shared.plan_swarm(TASK, noisy_line(4, seed=1), True, lambda: 0.0)
    assert counted == [-1, -1]


def module_state() -> dict[str, int]:
    """The size of every container (and `Once` reading) held at module level by the companion."""
    sizes = {}
    for name, module in list(sys.modules.items()):
        if name == "companion" or name.startswith("companion."):
            for attr, value in vars(module).items():
                if attr.startswith("__"):
                    continue
                if isinstance(value, Once):
                    value = value._seen
                if isinstance(value, dict | list | set):
                    sizes[f"{name}.{attr}"] = len(value)
    return sizes


def plan_alike(agents: list[CompanionAgent]) -> tuple[list[dict[int, float]], list[dict[int, Pose] | None]]:
    """Every agent hears one beacon and one Plan's poses (the same decoded objects, as lockstep
    delivers them) and plans the swarm from the same poses: what each read, per part."""
    poses = noisy_line(4, seed=7)
    beacon = Beacon(4, 1.0, 0.0, 0.0, 300.0, 25.0, 0.0, 90.0, 0, 0, [(1, 0.5), (2, 0.25)])
    part = poses_body(poses)
    formation = Formation(shape="v", spacing_m=100.0)
    order = Order(1, Switch(formation=formation), 0.0, tuple(poses))
    ages: list[dict[int, float]] = []
    read: list[dict[int, Pose] | None] = []
    for agent in agents:
        agent.liveness.on_beacon(beacon, 1.0)
        ages.append(agent.liveness.relayed[4].ages)
        read.append(agent.agreement.read_poses(part))
        executor = agent.agreement.executor
        run = executor.new_run(
            order=order,
            formation=formation,
            plan_id=1,
            t0_s=2.0,
            plan_at_s=6.0,
            members=tuple(poses),
            period_s=1.0,
            collect_s=0.8,
            max_rounds=4,
            courtesy_rounds=2,
        )
        assert executor.first_estimate(run, poses, agent.id, True) == ""
    return ages, read


def agents(shared: SharedWork | None) -> list[CompanionAgent]:
    return [
        CompanionAgent(AgentConfig(aircraft_id=i, origin_lat_deg=47.0, origin_lon_deg=8.0), shared=shared)
        for i in (1, 2)
    ]


def test_agents_built_without_a_shared_object_share_nothing(counted: list[int]) -> None:
    before = module_state()
    ages, read = plan_alike(agents(None))
    assert counted == [4, 4]  # each planned the swarm itself
    assert ages[0] == ages[1] and ages[0] is not ages[1]
    assert read[0] == read[1] and read[0] is not read[1]
    assert module_state() == before  # nothing was kept at module level


def test_agents_built_with_one_shared_object_plan_once_and_read_each_part_once(counted: list[int]) -> None:
    shared = SharedWork()
    ages, read = plan_alike(agents(shared))
    assert counted == [4] and (shared.plans_computed, shared.plans_reused) == (1, 1)
    assert ages[0] is ages[1] and read[0] is read[1]
