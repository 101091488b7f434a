"""Commands posted into a lockstep flight go through the same ground-station object REST uses:
queued behind the running one, cancelled while queued, preempting, and ended by a deadline
when the swarm cannot answer. Kinematic airframes, four aircraft already airborne."""

from __future__ import annotations

from typing import Any

from companion.net.commands import Formation, Switch
from companion.net.kinds import CommandState
from station.director import Tracked
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions

SCENARIO: dict[str, Any] = {
    "name": "lockstep-commands",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}
LINE = Switch(formation=Formation(shape="line_abreast", spacing_m=120))
COLUMN = Switch(formation=Formation(shape="column", spacing_m=120))


class Watched(LockstepRun):
    """Records each command's states in the order the station reported them."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.states: dict[int, list[str]] = {}

    def on_command_changed(self, tracked: Tracked) -> None:
        seen = self.states.setdefault(tracked.command_id, [])
        if not seen or seen[-1] != tracked.state:
            seen.append(tracked.state)


def flight(max_time_s: float = 900.0) -> Watched:
    options = RunOptions(airframe="kinematic", hold_s=5.0, max_time_s=max_time_s)
    return Watched(parse_scenario(SCENARIO), options)


def test_queued_cancelled_and_preempting_commands_in_flight() -> None:
    run = flight()
    ids: dict[str, int] = {}

    def post(r: LockstepRun) -> None:
        ids["queued"] = r.station.submit(LINE, r.now_s)
        ids["cancelled"] = r.station.submit(COLUMN, r.now_s)
        assert r.station.cancel(ids["cancelled"], r.now_s) is None

    def preempt(r: LockstepRun) -> None:
        ids["preempting"] = r.station.submit(COLUMN, r.now_s, preempt=True)

    run.schedule(2.0, post)
    run.schedule(4.0, preempt)
    run.run()
    (first,) = [t.command_id for t in run.director.commands.values() if t.timeline is not None]
    assert run.states[first][-1] == CommandState.SUPERSEDED
    cancelled = run.director.commands[ids["cancelled"]]
    assert run.states[ids["cancelled"]] == [CommandState.CANCELLED]  # within the tick it was posted
    assert cancelled.issued_s is None
    assert run.states[ids["preempting"]][0] == CommandState.QUEUED
    assert run.states[ids["preempting"]][-1] == CommandState.DONE
    queued = run.director.commands[ids["queued"]]
    assert run.states[ids["queued"]][0] == CommandState.QUEUED and queued.state == CommandState.DONE
    preempting = run.director.commands[ids["preempting"]]
    assert preempting.issued_s is not None and queued.issued_s is not None
    assert preempting.issued_s < queued.issued_s  # it jumped the queue
    assert [r.command for r in run.records] == ["switch", "switch", "switch"]  # the cancelled one never flew


def test_a_swarm_that_cannot_answer_ends_the_command_at_its_deadline() -> None:
    run = flight(max_time_s=400.0)

    def silence(r: LockstepRun) -> None:
        for node in r.nodes:
            r.stop_companion(node.id)
        r.station.submit(LINE, r.now_s)

    run.schedule(0.05, silence)  # before the timeline's switch is answered
    run.run()
    ended = [t for t in run.director.commands.values() if t.terminal]
    assert len(ended) == 2 and all(t.state == CommandState.FAILED for t in ended)
    assert all(t.reason.startswith("deadline passed") for t in ended), [t.reason for t in ended]
    assert run.director.idle
