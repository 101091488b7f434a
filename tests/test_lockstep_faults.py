"""Flight faults in the lockstep runtime: a vehicle that stops answering is treated as lost and
the rest re-form; a companion restarted mid-flight rejoins and gets a slot again."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import PAPER

from companion.planning.formations import FormationSpec
from station.figures import formation_errors
from station.scenario import load_scenario, parse_scenario
from swarm.lockstep import LockstepRun, RunOptions


def _four_in_line_abreast() -> LockstepRun:
    scenario = parse_scenario(
        {
            "name": "four",
            "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 250], [0, 500], [0, 750]]}},
            "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
        }
    )
    return LockstepRun(scenario, RunOptions(hold_s=200.0, max_time_s=400.0))


def _v_errors(run: LockstepRun, ids: list[int]) -> np.ndarray:
    states = [run.nodes[i - 1].aircraft.state() for i in ids]
    xy = np.array([run.frame.to_local(s.lat_deg, s.lon_deg) for s in states])
    return formation_errors(xy, FormationSpec("v", 100.0, 45.0), 90.0)


@pytest.mark.slow
def test_a_silent_vehicle_is_lost_and_the_others_reform() -> None:
    run = _four_in_line_abreast()
    run.schedule(30.0, lambda r: r.fail_vehicle(4))  # mid-switch
    run.run()
    survivors = [1, 2, 3]
    agents = [run.nodes[i - 1].agent for i in survivors]
    assert all(4 not in a.live_members(run.now_s) for a in agents)
    assert all(a.last_run is not None and a.last_run.estimate is not None for a in agents)
    assert all(set(a.last_run.estimate.slots) == {1, 2, 3} for a in agents)  # type: ignore[union-attr]
    plans = {a.last_run.plan_id for a in agents if a.last_run is not None}
    assert len(plans) == 1 and plans != {1}, plans  # one common re-plan, not the original
    assert all(a.status.status == "done" for a in agents)
    assert float(_v_errors(run, survivors).max()) <= 10.0


@pytest.mark.slow
def test_a_restarted_companion_rejoins_with_a_slot() -> None:
    run = _four_in_line_abreast()
    run.schedule(150.0, lambda r: r.restart_companion(2))  # after the switch, in formation hold
    run.run()
    agents = [n.agent for n in run.nodes]
    assert agents[1].last_run is not None, "the restarted companion never joined a plan"
    plans = {a.last_run.plan_id for a in agents if a.last_run is not None}
    assert len(plans) == 1 and plans != {1}, plans
    assert all(a.live_members(run.now_s) == {1, 2, 3, 4} for a in agents)
    assert all(set(a.last_run.estimate.slots) == {1, 2, 3, 4} for a in agents)  # type: ignore[union-attr]
    assert all(a.status.status == "done" for a in agents)
    assert float(_v_errors(run, [1, 2, 3, 4]).max()) <= 10.0


@pytest.mark.parametrize("seed", [1, 4])
def test_a_catapult_assembly_on_a_lossy_radio_launches_every_aircraft(seed: int) -> None:
    """At 30 % loss a peer briefly given up while most aircraft wait on the catapult must not
    re-plan the assembly as a switch: routes from the catapult without a launch time leave them
    there for good (the command then fails at its deadline with aircraft 2-12 not done)."""
    paper = load_scenario(PAPER / "paper-6.1-scene1.yaml")
    body = paper.model_dump(mode="json")
    body["network"] = {"topology": "full", "loss": 0.3}
    body["timeline"] = body["timeline"][:1]
    run = LockstepRun(parse_scenario(body), RunOptions(seed=seed, airframe="kinematic", hold_s=5.0))
    run.run()
    faults, assembly = run.director.commands.values()  # the scenario's network first, as a command
    assert faults.spec.command == "faults" and faults.state == "done"
    assert assembly.state == "done", assembly.reason
    assert all(node.aircraft.state().armed for node in run.nodes)
