"""The swarm's `rtl` and `hold` in lockstep, through the ground-station object REST uses: each
preempts what runs and cancels what is queued, and ends done once every member circles on its
own layer (home for rtl, where it was for hold), every pair a layer or a ring apart."""

from __future__ import annotations

import itertools
import math
from typing import Any

from companion.net.commands import Formation, Hold, Rtl, Switch
from companion.net.kinds import CommandState
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from vehicle.model import Mode

SCENARIO: dict[str, Any] = {
    "name": "lockstep-rtl-hold",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}
LAYER_M = 30.0  # the vehicles' FS_LAYER_M default


def flight(event_at_s: float, command: Rtl | Hold) -> tuple[LockstepRun, dict[str, int]]:
    run = LockstepRun(
        parse_scenario(SCENARIO), RunOptions(airframe="kinematic", hold_s=5.0, max_time_s=900.0)
    )
    ids: dict[str, int] = {}

    def post(r: LockstepRun) -> None:
        ids["queued"] = r.station.submit(Switch(formation=Formation(shape="column")), r.now_s)
        ids["safety"] = r.station.submit(command, r.now_s)

    run.schedule(event_at_s, post)
    run.run()
    return run, ids


def test_rtl_preempts_cancels_the_queue_and_brings_every_member_home_on_its_layer() -> None:
    run, ids = flight(20.0, Rtl())
    commands = run.director.commands
    (switch,) = [t for t in commands.values() if t.timeline is not None]
    assert switch.state == CommandState.SUPERSEDED
    assert commands[ids["queued"]].state == CommandState.CANCELLED
    rtl = commands[ids["safety"]]
    assert rtl.state == CommandState.DONE, rtl.reason
    states = [n.aircraft.state() for n in run.nodes]
    assert all(s.mode == Mode.RTL for s in states)
    homes = [(n.aircraft.home.lat_deg, n.aircraft.home.lon_deg) for n in run.nodes]
    for node, s, home in zip(run.nodes, states, homes, strict=True):
        x, y = run.frame.to_local(s.lat_deg, s.lon_deg)
        hx, hy = run.frame.to_local(*home)
        assert 175.0 < math.hypot(x - hx, y - hy) < 225.0, node.id  # on its LOITER_RADIUS circle round home
    alts = sorted(s.alt_rel_m for s in states)
    assert all(b - a > LAYER_M - 5.0 for a, b in itertools.pairwise(alts)), alts
    assert run.close_pairs == set()


def test_hold_circles_where_the_swarm_is() -> None:
    run, ids = flight(20.0, Hold())
    hold = run.director.commands[ids["safety"]]
    assert hold.state == CommandState.DONE, hold.reason
    assert all(n.aircraft.state().mode == Mode.LOITER for n in run.nodes)
    assert run.close_pairs == set()
