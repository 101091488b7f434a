"""A short formation switch in moderate JSBSim turbulence, flown in lockstep: the slot is held.

Four aircraft already airborne switch to an echelon and hold it 30 s; seeded, so the
gusts are the same every run. Before the speed-rate fix in TECS and the slot loop's bias
correction the same flights held 6.6 and 8.2 m RMS and 14 and 16 m at worst (spread 0.60 and 0.16 s);
now 2.2 and 1.6 m, 6.4 and 3.8 m (0.14 and 0.16 s).
"""

from __future__ import annotations

from typing import Any

import pytest

from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

SCENARIO: dict[str, Any] = {
    "name": "switch-in-moderate-turbulence",
    "aircraft": {
        "count": 4,
        "initial": {"positions": [[0, 0], [-100, 100], [-100, -100], [-200, 200]], "heading_deg": 90},
    },
    "environment": {"turbulence": {"severity": "moderate"}},
    "timeline": [{"command": "switch", "formation": {"shape": "echelon_left", "spacing_m": 100}}],
}


@pytest.mark.parametrize("seed", [1, 3])
def test_a_switch_in_moderate_turbulence_arrives_together_and_holds_its_slots(seed: int) -> None:
    run = LockstepRun(parse_scenario(SCENARIO), RunOptions(seed=seed, hold_s=30.0, max_time_s=400.0))
    run.run()
    report = build_report(run, SCENARIO["name"], 0.0)
    (switch,) = report["commands"]
    assert switch["status"] == "done"
    assert switch["arrival_spread_s"] <= 0.5
    assert switch["hold_formation_error_rms_m"] <= 5.0
    assert switch["hold_formation_error_max_m"] <= 10.0
    assert report["separation"]["violations"] == 0
