"""A console takes one aircraft over in the middle of a switch (lockstep runtime, kinematic
airframes, four aircraft airborne): its companion stops commanding it, the others re-plan
without it and the switch ends done; released, it flies with the swarm again."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.net.kinds import CommandState
from companion.rounds import PlanRun
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from vehicle.control import RELEASE_COMMAND, Control
from vehicle.model import Mode

M = mavlink2
SCENARIO: dict[str, Any] = {
    "name": "console-takeover",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}
TAKEN = 3
TAKEOVER_S = 4.0  # the switch's round 0 is at 2 s: aircraft 3 was planned into a slot
RELEASE_S = 150.0  # after the switch has ended


class Console:
    """A ground-control console (system 255, component 190) on its own link to one vehicle."""

    def __init__(self, run: LockstepRun, aircraft_id: int) -> None:
        self.node = run.nodes[aircraft_id - 1]
        self.node.endpoint.open_link("console")
        self.mav = M.MAVLink(None, 255, 190)

    def command(self, run: LockstepRun, command: int, *params: float) -> None:
        p = [*params, *([0.0] * (7 - len(params)))]
        msg = self.mav.command_long_encode(self.node.id, 1, command, 0, *p)
        self.node.endpoint.receive("console", bytes(msg.pack(self.mav)), run.now_s)


def flight(hold_s: float) -> tuple[LockstepRun, Console]:
    """The switch, and the takeover of aircraft 3 during it; the run ends hold_s after the switch."""
    options = RunOptions(airframe="kinematic", hold_s=hold_s, max_time_s=900.0)
    run = LockstepRun(parse_scenario(SCENARIO), options)
    console = Console(run, TAKEN)
    run.schedule(TAKEOVER_S, lambda r: console.command(r, M.MAV_CMD_DO_SET_MODE, 1.0, float(Mode.LOITER)))
    return run, console


def test_a_console_takeover_mid_switch_leaves_the_aircraft_to_the_console() -> None:
    run, _ = flight(hold_s=5.0)
    first_plans: dict[int, PlanRun | None] = {}

    def planned(r: LockstepRun) -> None:
        first_plans.update({n.id: n.agent.last_run for n in r.nodes})

    run.schedule(TAKEOVER_S - 0.1, planned)
    run.run()
    before = first_plans[TAKEN]
    assert before is not None and before.estimate is not None
    assert TAKEN in before.estimate.slots  # it had a slot when it was taken over
    taken = run.nodes[TAKEN - 1]
    assert taken.agent.link.control is Control.CONSOLE and taken.agent.handed_over
    assert taken.aircraft.state().mode == Mode.LOITER  # the companion never took it back
    assert taken.agent.link.withheld == 0  # it did not even ask for a mission or a mode
    assert taken.agent.last_run is None and taken.agent.pilot.flight is None
    (record,) = run.records
    assert record.status == CommandState.DONE
    for node in run.nodes:
        if node.id != TAKEN:
            last = node.agent.last_run
            assert last is not None and last.estimate is not None
            assert set(last.estimate.slots) == {1, 2, 4}  # re-planned without it
            assert last is not first_plans[node.id]
            assert node.aircraft.state().mode == Mode.AUTO
    assert run.min_separation_m > 0.0 and not run.close_pairs


def test_released_it_flies_with_the_swarm_again() -> None:
    run, console = flight(hold_s=200.0)
    run.schedule(RELEASE_S, lambda r: console.command(r, RELEASE_COMMAND, 1.0))
    run.run()
    (record,) = run.records
    assert record.completed_at_s is not None and record.completed_at_s < RELEASE_S
    taken = run.nodes[TAKEN - 1]
    assert taken.agent.link.control is Control.SWARM and not taken.agent.handed_over
    last = taken.agent.last_run  # its peers re-planned with it once it beaconed swarm control
    assert last is not None and last.estimate is not None and set(last.estimate.slots) == {1, 2, 3, 4}
    assert taken.aircraft.state().mode == Mode.AUTO
