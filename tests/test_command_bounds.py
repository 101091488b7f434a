"""Commands and plans a companion refuses before it spends any time on them: a command stamped
far from its swarm clock (its rounds and planning instant would start hours away: the
aircraft would be predicted 50 000 km off), and a plan whose poses and targets span more than
the planner plans (its time grows with the routes' length: a pose 2 500 km away once blocked
every companion's event loop for 28 s, and their vehicles declared them lost)."""

from __future__ import annotations

import math

import pytest
from test_companion_control import Rig

from companion.agent import COMMAND_MAX_AGE_S, COMMAND_MAX_AHEAD_S, issued_off_clock
from companion.net.commands import Area, Avoid, Formation, Order, Setup, Switch
from companion.net.messages import GCS_ID
from companion.net.wire import Envelope
from companion.planning.types import Kinematics, Pose
from companion.swarm_plan import MAX_PLAN_SPAN_M, Task, plan_swarm

NOW_S = 1_798_000_000.0  # a live swarm clock reads Unix-like seconds


@pytest.mark.parametrize(
    ("offset_s", "refused"),
    [
        (0.0, False),
        (-(COMMAND_MAX_AGE_S - 1.0), False),  # a retransmission reaching a member cut off for minutes
        (COMMAND_MAX_AHEAD_S - 1.0, False),
        (-(COMMAND_MAX_AGE_S + 1.0), True),
        (COMMAND_MAX_AHEAD_S + 1.0, True),
        (-NOW_S, True),  # issued_s 0: a command built without its issue time
    ],
)
def test_a_command_is_refused_when_issued_far_from_the_swarm_clock(offset_s: float, refused: bool) -> None:
    why = issued_off_clock(NOW_S + offset_s, NOW_S)
    assert bool(why) is refused
    if refused:
        assert "issued_s" in why and "swarm clock" in why


def test_the_agent_acks_an_off_clock_command_as_refused_and_flies_nothing() -> None:
    rig = Rig()
    rig.run_until(700.0)
    stale = Order(1, Switch(formation=Formation(shape="v")), 700.0 - COMMAND_MAX_AGE_S - 50.0, (1,), Setup())
    rig.agent.on_bus(Envelope(GCS_ID, 1, 1, 700.0, stale.to_message()), 700.0)  # stamped on another clock
    rig.run_until(710.0)
    (ack,) = rig.acks_of(1)
    assert not ack.ok and "swarm clock" in ack.detail
    assert rig.progress_of(1) == [] and rig.agent.run is None
    assert not [c for c in rig.commanded if c[1].startswith("MISSION_")]
    rig.command(2, 710.0)  # the next, on the right clock, is flown
    rig.run_until(720.0)
    assert rig.acks_of(2)[0].ok and rig.progress_of(2)


KIN = Kinematics()
TASK = Task(formation=Formation(shape="v", spacing_m=100.0), kin=KIN)


def _poses(*xs: float) -> dict[int, Pose]:
    return {i + 1: Pose(x, 150.0 * i, 90.0) for i, x in enumerate(xs)}


def test_a_plan_within_the_span_is_planned() -> None:
    plan = plan_swarm(TASK, _poses(0.0, 100.0, 200.0))
    assert plan.routes.ids == [1, 2, 3]


@pytest.mark.parametrize(
    "poses",
    [
        _poses(0.0, 100.0, MAX_PLAN_SPAN_M + 1000.0),
        _poses(-2.5e6, 0.0, 100.0),
        _poses(0.0, math.nan, 100.0),
        _poses(0.0, math.inf, 100.0),
    ],
)
def test_a_plan_spanning_more_than_the_planner_plans_is_refused(poses: dict[int, Pose]) -> None:
    with pytest.raises(ValueError, match=r"span|finite"):
        plan_swarm(TASK, poses)


@pytest.mark.parametrize(
    "task",
    [
        Task(formation=TASK.formation, kin=KIN, reference_xy=(1e12, 0.0)),
        Task(
            formation=TASK.formation,
            kin=KIN,
            avoid=Avoid(area=Area(center=(40e3, 0.0), length_m=49e3, width_m=500.0), reform=TASK.formation),
        ),
    ],
    ids=["assembly point", "avoidance area"],
)
def test_a_target_beyond_the_span_is_refused(task: Task) -> None:
    with pytest.raises(ValueError, match="span"):
        plan_swarm(task, _poses(0.0, 100.0, 200.0))


def test_guidance_as_fresh_as_a_slow_stream_counts() -> None:
    """A live vehicle streams at wall-clock rates: at --speedup 10 its 2 Hz guidance comes every
    5 swarm seconds, which must still count as fresh (else a hold never ends done)."""
    from companion.layer_hold import NAV_FRESH_S, _nav_fresh
    from companion.vehicle_link import OwnState

    s = OwnState()
    assert not _nav_fresh(s, 10.0)  # never heard
    s.nav_s, s.nav_period_s = 100.0, 0.5  # lockstep: 2 Hz of swarm time
    assert _nav_fresh(s, 100.0 + NAV_FRESH_S) and not _nav_fresh(s, 100.1 + NAV_FRESH_S)
    s.nav_period_s = 5.0  # live at 10x
    assert _nav_fresh(s, 112.0) and not _nav_fresh(s, 113.0)  # 2.5 periods, no more
