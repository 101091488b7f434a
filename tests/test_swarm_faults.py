"""The whole formation protocol under random faults, fast: the lockstep runtime on the kinematic
airframe (no JSBSim), 4-6 aircraft, one or two commands and a preempting one, with random channel
faults (loss, bursts, delay and jitter, duplicates, a one-way link, a partition that heals) and
process faults (an aircraft lost, a companion restarted, a vehicle gone silent).

Whatever the faults, every run must keep the invariants the protocol promises (docs/companion.md):
no companion error, every command terminal by the director's deadlines, no two aircraft closer
than 30 m, and members that fly a plan for a command that ended done all fly the same plan."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import pytest
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from companion.net.commands import Formation, Switch
from companion.net.kinds import TERMINAL_STATES
from companion.net.schedule import Schedule
from station.director import Timing, Tracked
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

SPACING_M = 250.0  # the line abreast the swarm starts in, flying east
MIN_SEPARATION_M = 30.0
FLIGHT_BOUND_S = 250.0  # planned arrival after a command's issue, generous (an avoid: about 205 s)
V = {"shape": "v", "spacing_m": 100.0}
LINE = {"shape": "line_abreast", "spacing_m": 120.0}


@dataclass(frozen=True)
class Case:
    """One random run: the swarm, its timeline and everything that goes wrong."""

    count: int = 5
    first: str = "switch"  # "switch" (into a V) or "avoid" (two obstacles ahead, reform a V)
    second: str | None = None  # "switch" (into line abreast) or "drop" (one aircraft, re-form)
    drop_id: int = 1
    preempt_at_s: float | None = None  # a switch submitted with preempt while the first command runs
    network: dict[str, Any] = field(default_factory=dict)
    process_faults: tuple[dict[str, Any], ...] = ()
    hold_s: float = 10.0
    seed: int = 0

    def timeline(self) -> list[dict[str, Any]]:
        y = SPACING_M * (self.count - 1) / 2.0  # the swarm's middle
        if self.first == "avoid":
            obstacles = [
                {"center": [1900.0, y + 120.0], "radius_m": 150.0},
                {"center": [2100.0, y - 600.0], "radius_m": 120.0},
            ]
            area = {"center": [1900.0, y], "length_m": 1400.0, "width_m": 2400.0}
            first: dict[str, Any] = {"command": "avoid", "area": area, "obstacles": obstacles, "reform": V}
        else:
            first = {"command": "switch", "formation": V}
        out = [first]
        if self.second == "switch":
            out.append({"command": "switch", "formation": LINE})
        elif self.second == "drop":
            out.append({"command": "drop", "aircraft": [self.drop_id]})
        return out

    def max_time_s(self, timing: Timing) -> float:
        """Long enough that the director's deadlines end every command: each command's latest
        deadline (re-plans included) for the longest planned flight, plus the hold after it, after
        the last fault."""
        commands = len(self.timeline()) + (self.preempt_at_s is not None)
        per_command = timing.deadline_cap_s(0.0, timing.flight_deadline_s(0.0, FLIGHT_BOUND_S)) + self.hold_s
        last_fault = max([f["at_s"] + f.get("restart_after_s", 0.0) for f in self.process_faults], default=0)
        ends = [p["end_s"] for p in self.network.get("partitions", [])]
        return max([last_fault, self.preempt_at_s or 0.0, *ends]) + commands * per_command


class ProbedRun(LockstepRun):
    """A lockstep run that notes, the moment a command ends done, which plan each member flies."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.flown_at_done: dict[int, dict[int, tuple[int, dict[str, Any]]]] = {}

    def on_command_changed(self, tracked: Tracked) -> None:
        if tracked.state == "done" and tracked.command_id not in self.flown_at_done:
            self.flown_at_done[tracked.command_id] = flown_plans(self, tracked.command_id)


def flown_plans(run: LockstepRun, command_id: int) -> dict[int, tuple[int, dict[str, Any]]]:
    """aircraft -> (plan id, estimate) of every surviving member flying a plan for the command
    (and not agreeing on a newer one right now: a re-plan under way is not a disagreement)."""
    out = {}
    for node in run.nodes:
        last = node.agent.last_run
        settled = node.agent.run is None and not node.agent.left
        flying = node.alive and node.companion_alive and node.vehicle_alive and settled
        est = last.estimate if last is not None and last.command_id == command_id else None
        if flying and last is not None and est is not None and node.id in est.slots:
            out[node.id] = (last.plan_id, est.to_body())
    return out


def fly(case: Case) -> tuple[ProbedRun, dict[str, Any]]:
    """Fly the case to its end; the run and its report.json."""
    scenario = parse_scenario(
        {
            "name": "faults",
            "aircraft": {
                "count": case.count,
                "initial": {"positions": [[0.0, SPACING_M * k] for k in range(case.count)]},
            },
            "network": case.network,
            "timeline": case.timeline(),
            "process_faults": list(case.process_faults),
        }
    )
    timing = Timing(Schedule(), dwell_s=case.hold_s)
    options = RunOptions(
        seed=case.seed, airframe="kinematic", hold_s=case.hold_s, max_time_s=case.max_time_s(timing)
    )
    run = ProbedRun(scenario, options)
    assert run.director.timing == timing  # the bound above is computed from the director's own
    if case.preempt_at_s is not None:
        switch = Switch(formation=Formation.model_validate(LINE))

        def preempt(r: LockstepRun) -> None:
            r.station.submit(switch, r.now_s, preempt=True)

        run.schedule(case.preempt_at_s, preempt)
    run.run()
    return run, build_report(run, scenario.name, 0.0)


def violations(run: ProbedRun, report: dict[str, Any]) -> list[str]:
    """Every invariant the run broke, one line each (empty: all kept)."""
    out = []
    if report["companion_errors"]:
        out.append(f"companion errors: {report['companion_errors']}")
    for cid, t in sorted(run.director.commands.items()):
        if t.state not in TERMINAL_STATES:
            out.append(f"command {cid} {t.spec.command} ended {t.state} (deadline {t.deadline_s})")
        elif t.state == "failed" and not t.reason:
            out.append(f"command {cid} failed without a reason")
    if report["collisions"]:
        out.append(f"collisions: {sorted(run.close_pairs)}")
    sep = report["min_separation_m"]
    if sep is not None and sep < MIN_SEPARATION_M:
        out.append(f"min separation {sep:.1f} m")
    for cid, t in sorted(run.director.commands.items()):
        if t.state != "done":
            continue
        for when, flown in (("at done", run.flown_at_done.get(cid, {})), ("at end", flown_plans(run, cid))):
            plans = {(plan_id, repr(est)) for plan_id, est in flown.values()}
            if len(plans) > 1:
                ids = {i: plan_id for i, (plan_id, _) in flown.items()}
                out.append(f"command {cid} done, members fly different plans {when}: {ids}")
    return out


@st.composite
def cases(draw: st.DrawFn) -> Case:
    """A random run: a timeline of one or two commands, a preempt, channel and process faults."""
    count = draw(st.integers(4, 6))
    ids = st.integers(1, count)
    network: dict[str, Any] = {
        "loss": draw(st.floats(0.0, 0.3)),
        "delay_ms": draw(st.floats(0.0, 300.0)),
        "jitter_ms": draw(st.floats(0.0, 200.0)),
        "duplicate": draw(st.floats(0.0, 0.1)),
    }
    if draw(st.booleans()):
        network["bursts"] = {
            "mean_burst_frames": draw(st.floats(1.0, 5.0)),
            "bad_share": draw(st.floats(0.0, 0.3)),
        }
    if draw(st.booleans()):  # one asymmetric link, the ground station's (255) included
        a, b = draw(st.lists(st.one_of(ids, st.just(255)), min_size=2, max_size=2, unique=True))
        network["links"] = [{"from": a, "to": b, "loss": draw(st.floats(0.3, 1.0))}]
    if draw(st.booleans()):  # a partition that heals
        start = draw(st.floats(0.0, 60.0))
        cut = draw(st.lists(ids, min_size=1, max_size=max(1, count // 2 - 1), unique=True))
        network["partitions"] = [{"ids": cut, "start_s": start, "end_s": start + draw(st.floats(1.0, 20.0))}]
    faults: list[dict[str, Any]] = []
    kind = draw(st.sampled_from([None, "aircraft_lost", "companion_restart", "vehicle_silent"]))
    if kind is not None:
        fault: dict[str, Any] = {"fault": kind, "aircraft": draw(ids), "at_s": draw(st.floats(0.0, 100.0))}
        if kind == "companion_restart":
            fault["restart_after_s"] = draw(st.floats(0.0, 10.0))
        faults.append(fault)
    return Case(
        count=count,
        first=draw(st.sampled_from(["switch", "switch", "avoid"])),
        second=draw(st.sampled_from([None, "switch", "drop"])),
        drop_id=draw(ids),
        preempt_at_s=draw(st.none() | st.floats(3.0, 60.0)),
        network=network,
        process_faults=tuple(faults),
        hold_s=draw(st.floats(10.0, 20.0)),
        seed=draw(st.integers(0, 2**16)),
    )


@settings(
    max_examples=20,
    derandomize=True,  # the same 20 flights in every run and on CI
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure prints its Case, fly(Case) re-flies it
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(cases())
def test_every_fault_schedule_keeps_the_invariants(case: Case) -> None:
    """Random channel and process faults never break the protocol's promises."""
    run, report = fly(case)
    assert violations(run, report) == [], (case, report["commands"])


def test_a_perfect_network_takes_one_round_per_command() -> None:
    """With nothing lost every member holds every pose in round 0: each command in one round."""
    for case in (Case(first="avoid", second="switch"), Case(count=6, second="drop")):
        run, report = fly(case)
        assert violations(run, report) == [], case
        assert [c["status"] for c in report["commands"]] == ["done"] * len(case.timeline())
        assert [c["comm_rounds"] for c in report["commands"]] == [1] * len(case.timeline())


# Failures the random search found (seeds other than the derandomized ones), minimised by hand to
# a perfect network plus one fault, flying the same invariants.
def _lost_mid_switch(kind: str, aircraft: int, count: int) -> Case:
    fault: dict[str, Any] = {"fault": kind, "aircraft": aircraft, "at_s": 55.0}
    if kind == "companion_restart":
        fault["restart_after_s"] = 5.0
    return Case(count=count, process_faults=(fault,))


@pytest.mark.parametrize(
    "case",
    [
        _lost_mid_switch("aircraft_lost", 5, 5),
        _lost_mid_switch("companion_restart", 2, 6),
        _lost_mid_switch("vehicle_silent", 5, 5),
    ],
    ids=["aircraft-lost", "companion-restart", "vehicle-silent"],
)
def test_a_replan_from_head_on_excursion_legs_keeps_separation(case: Case) -> None:
    """A re-plan mid-switch must keep 30 m whatever the survivors were doing: a line abreast
    switching to a V flies its excursion legs head-on on one north-south line, and a member lost
    at 55 s has the survivors re-plan from there, two of them 570-660 m apart head-on, 10 s
    before they meet. Only altitude layers can part them, and only layers they can reach in
    time from where they are (companion.planning.separation.altitude_layers)."""
    run, report = fly(case)
    assert violations(run, report) == []


def test_bursty_loss_alone_lets_a_switch_end() -> None:
    """Bursts (a fifth of the time in a bad spell of 3 frames on average, every link) hide peers
    now and then: the swarm re-plans and still forms, each time."""
    for seed in range(3):
        bursts = {"mean_burst_frames": 3.0, "bad_share": 0.2}
        run, report = fly(Case(count=4, seed=seed, network={"bursts": bursts}))
        assert violations(run, report) == [], seed
        assert report["commands"][0]["status"] == "done", (seed, report["commands"][0])


def test_a_radio_too_bad_to_keep_the_swarm_together_fails_the_command_at_its_latest_deadline() -> None:
    """Every link dead 30 % of the time in spells of 5 frames: peers keep being given up and heard
    again, so the swarm keeps re-planning. The command must still end, failed with why, by the
    latest deadline re-plans can move it to (`Timing.deadline_cap_s`)."""
    run, report = fly(Case(count=4, network={"bursts": {"mean_burst_frames": 5.0, "bad_share": 0.3}}))
    assert violations(run, report) == []
    faults, tracked = run.director.commands.values()  # the scenario's network, then its one switch
    assert faults.spec.command == "faults" and faults.state == "done"
    assert tracked.state == "failed" and "re-plans may move it to" in tracked.reason
    assert tracked.ended_s is not None and tracked.deadline_cap_s is not None
    assert tracked.ended_s <= tracked.deadline_cap_s + 0.2  # one tick


def test_a_member_out_of_the_ground_stations_reach_joins_the_next_command() -> None:
    """A command relayed by peers reaches a member the ground station cannot (docs/companion.md),
    also after a preempting command with a higher id: runs are ordered by when their command was
    issued, not by id."""
    lost = {"fault": "aircraft_lost", "aircraft": 1, "at_s": 40.0}
    case = Case(
        count=4,
        second="switch",
        preempt_at_s=30.0,
        network={"links": [{"from": 255, "to": 4, "loss": 1.0}]},
        process_faults=(lost,),
    )
    run, report = fly(case)
    assert violations(run, report) == []
    # ids in the order submitted: the network's faults, the timeline's two switches, then the
    # preempting one, which is sent before the timeline's second
    faults, first, second, preempting = sorted(run.director.commands.values(), key=lambda t: t.command_id)
    assert [t.state for t in (faults, first, preempting, second)] == ["done", "superseded", "done", "done"]
    assert preempting.issued_s is not None and second.issued_s is not None
    assert preempting.issued_s < second.issued_s and preempting.command_id > second.command_id
    aircraft_4 = run.nodes[3].agent.last_run
    assert aircraft_4 is not None and aircraft_4.command_id == second.command_id
    assert aircraft_4.estimate is not None
    assert set(aircraft_4.estimate.slots) == {2, 3, 4}
