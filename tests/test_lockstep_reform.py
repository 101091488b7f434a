"""Planning from a flying swarm's poses in the lockstep runtime: a heading a fraction of a degree
past perpendicular to the formation must not cost a route hundreds of kilometres long."""

from __future__ import annotations

import numpy as np
import pytest

from companion.planning.formations import FormationSpec
from station.figures import formation_errors
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions


@pytest.mark.slow
def test_a_column_flying_just_past_south_switches_into_an_eastbound_v() -> None:
    """The slow live re-form after a kill (docs/companion.md, known limits) in its simplest form:
    the survivors re-planned on the switch's southbound excursion leg, headed 180.1-180.7 deg, into
    a V heading east. The route planner took, for its turn count, a template with a 0.3-degree turn
    whose legs ran 130 km south and back (C 267 km): executing, never done. The lead's 5-turn route
    instead turns back through its start: its first fix, behind the start, was matched to the last
    leg, and it arrived 11.5 s late, 315 m short of its slot."""
    initial = {"positions": [[0, 0], [0, 250], [0, 500]], "heading_deg": 180.3}  # a column flying south
    switch = {"command": "switch", "formation": {"shape": "v", "spacing_m": 100, "heading_deg": 90}}
    scenario = parse_scenario(
        {"name": "column-south", "aircraft": {"count": 3, "initial": initial}, "timeline": [switch]}
    )
    run = LockstepRun(scenario, RunOptions(hold_s=10.0, max_time_s=400.0))
    run.run()
    agents = [n.agent for n in run.nodes]
    runs = [a.last_run for a in agents if a.last_run is not None]
    lengths = {round(r.estimate.common_length_m) for r in runs if r.estimate is not None}
    assert len(runs) == 3 and len(lengths) == 1 and max(lengths) < 5000, lengths
    assert all(a.status.status == "done" for a in agents), [a.status.status for a in agents]
    states = [n.aircraft.state() for n in run.nodes]
    xy = np.array([run.frame.to_local(s.lat_deg, s.lon_deg) for s in states])
    assert float(formation_errors(xy, FormationSpec("v", 100.0, 45.0), 90.0).max()) <= 10.0
