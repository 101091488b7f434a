"""Takeovers, lost companions, rtl and hold mixed at random with loss: the safety net's promises.

Each drawn case flies five kinematic aircraft through a switch on a lossy bus while, at random
times, a console takes one aircraft over, another's companion dies for good, and an rtl or a
hold is posted. Whatever the draw: every command ends in a terminal state, no two aircraft come
within the collision distance, the console's aircraft stays in the console's mode and is never
commanded by its companion again, a vehicle whose companion died is in RTL or LOITER under its
failsafe within 30 swarm seconds, and no companion hits a case it could not handle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st

from companion.net.commands import Hold, Rtl
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report
from vehicle.control import Control
from vehicle.model import Mode

COUNT = 5
FAILSAFE_WITHIN_S = 30.0


@dataclass(frozen=True)
class Case:
    loss: float
    takeover: tuple[int, float] | None  # (aircraft, at_s)
    lost_companion: tuple[int, float] | None
    safety: tuple[str, float] | None  # ("rtl" | "hold", at_s)
    seed: int


@st.composite
def cases(draw: st.DrawFn) -> Case:
    ids = draw(st.permutations(range(1, COUNT + 1)))
    takeover = draw(st.none() | st.tuples(st.just(ids[0]), st.floats(5.0, 120.0)))
    lost = draw(st.none() | st.tuples(st.just(ids[1]), st.floats(5.0, 120.0)))
    safety = draw(st.none() | st.tuples(st.sampled_from(["rtl", "hold"]), st.floats(10.0, 150.0)))
    return Case(draw(st.sampled_from([0.0, 0.1, 0.2])), takeover, lost, safety, draw(st.integers(0, 2**16)))


def fly(case: Case) -> tuple[LockstepRun, dict[str, Any]]:
    faults = []
    if case.takeover is not None:
        faults.append({"fault": "console_takeover", "aircraft": case.takeover[0], "at_s": case.takeover[1]})
    if case.lost_companion is not None:
        aircraft, at_s = case.lost_companion
        faults.append({"fault": "companion_lost", "aircraft": aircraft, "at_s": at_s})
    scenario = parse_scenario(
        {
            "name": "safety-properties",
            "aircraft": {"count": COUNT, "initial": {"positions": [[0, 200 * k] for k in range(COUNT)]}},
            "network": {"loss": case.loss},
            "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
            "process_faults": faults,
        }
    )
    run = LockstepRun(
        scenario, RunOptions(seed=case.seed, airframe="kinematic", hold_s=10.0, max_time_s=1500.0)
    )
    if case.safety is not None:
        kind, at_s = case.safety
        spec = Rtl() if kind == "rtl" else Hold()
        run.schedule(at_s, lambda r: r.station.submit(spec, r.now_s))
    failsafe_seen: dict[str, float] = {}
    if case.lost_companion is not None:
        aircraft, lost_s = case.lost_companion

        def watch(r: LockstepRun) -> None:
            node = r.nodes[aircraft - 1]
            if "at_s" not in failsafe_seen and node.endpoint.authority.control == Control.FAILSAFE:
                failsafe_seen["at_s"] = r.now_s
            if r.now_s < lost_s + FAILSAFE_WITHIN_S + 1.0:
                r.schedule(r.now_s + 0.5, watch)

        run.schedule(lost_s, watch)
    run.run()
    report = build_report(run, "safety-properties", 0.0)
    report["failsafe_seen_s"] = failsafe_seen.get("at_s")
    return run, report


def violations(case: Case, run: LockstepRun, report: dict[str, Any]) -> list[str]:
    out = [
        f"command {t.command_id} ended {t.state}" for t in run.director.commands.values() if not t.terminal
    ]
    if run.close_pairs:
        out.append(f"collisions {sorted(run.close_pairs)}")
    if report["companion_errors"]:
        out.append(f"companion errors {report['companion_errors']}")
    if case.takeover is not None:
        node = run.nodes[case.takeover[0] - 1]
        if node.endpoint.authority.control != Control.CONSOLE or node.aircraft.state().mode != Mode.LOITER:
            out.append(f"aircraft {node.id} not kept by the console: {node.aircraft.state().mode}")
        if node.agent.link.withheld and node.agent.link.commanding:
            out.append(f"aircraft {node.id}'s companion commands it")
    if case.lost_companion is not None:
        aircraft, lost_s = case.lost_companion
        node = run.nodes[aircraft - 1]
        seen = report["failsafe_seen_s"]
        taken = case.takeover is not None and case.takeover[0] == aircraft
        if not taken and run.now_s > lost_s + FAILSAFE_WITHIN_S:
            if seen is None or seen > lost_s + FAILSAFE_WITHIN_S:
                out.append(f"aircraft {aircraft} not in its failsafe within {FAILSAFE_WITHIN_S:g} s ({seen})")
            elif node.aircraft.state().mode not in (Mode.RTL, Mode.LOITER):
                out.append(f"aircraft {aircraft} in its failsafe flies {node.aircraft.state().mode}")
    return out


@settings(
    max_examples=12,
    derandomize=True,  # the same flights in every run and on CI
    deadline=None,
    database=None,
    phases=[Phase.explicit, Phase.generate],  # no shrinking: a failure prints its Case; fly(case) re-flies it
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(cases())
def test_the_safety_net_holds_whatever_happens_when(case: Case) -> None:
    run, report = fly(case)
    assert violations(case, run, report) == [], (case, report["commands"])
