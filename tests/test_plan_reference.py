"""`swarm plan` of every paper scenario and command equals its stored reference plan.

The references in tests/data/plans/ were printed by `swarm plan --json --command K` before the
planner was made to scale (without planning_ms); a faster planner must plan the same routes
(to 1e-6 m), lengths, slots, altitude layers, separation figures and notes. paper-6.1-scene2's
were printed again when the assembly's climb-out was planned (docs/planning.md, "Climb-out"):
its launch order changed.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest

from station.scenario import load_scenario
from swarm.plan_cmd import plan_command

ROOT = Path(__file__).resolve().parent.parent
PLANS = ROOT / "tests" / "data" / "plans"
SCENARIOS = ROOT / "scenarios" / "paper"
TOL_M = 1e-6 + 1e-9  # the plan JSON rounds waypoints to 1e-6 m: one rounding step apart at most


def differences(new: object, ref: object, where: str = "") -> list[str]:
    """Where two plan documents differ: numbers by more than TOL_M, anything else at all."""
    if isinstance(ref, dict) and isinstance(new, dict):
        out = [f"{where}: keys {sorted(set(new) ^ set(ref))}"] if set(new) != set(ref) else []
        return out + [d for k in ref if k in new for d in differences(new[k], ref[k], f"{where}.{k}")]
    if isinstance(ref, list) and isinstance(new, list):
        if len(new) != len(ref):
            return [f"{where}: {len(new)} entries, reference {len(ref)}"]
        return [
            d
            for i, (a, b) in enumerate(zip(new, ref, strict=True))
            for d in differences(a, b, f"{where}[{i}]")
        ]
    numbers = (int, float)
    if isinstance(ref, numbers) and isinstance(new, numbers) and not isinstance(ref, bool):
        return [] if math.isclose(new, ref, rel_tol=0.0, abs_tol=TOL_M) else [f"{where}: {new} != {ref}"]
    return [] if new == ref else [f"{where}: {new!r} != {ref!r}"]


def _cases() -> list[tuple[str, int]]:
    found = (re.fullmatch(r"(.+)-command(\d+)\.json", p.name) for p in sorted(PLANS.glob("*.json")))
    return [(m.group(1), int(m.group(2))) for m in found if m]


def test_every_paper_command_has_a_reference() -> None:
    timelines = {p.stem: len(load_scenario(p).timeline) for p in SCENARIOS.glob("*.yaml")}
    assert sorted(_cases()) == sorted((name, k) for name, n in timelines.items() for k in range(1, n + 1))


@pytest.mark.parametrize(("scenario", "command"), _cases())
def test_plan_equals_the_reference(scenario: str, command: int) -> None:
    ref = json.loads((PLANS / f"{scenario}-command{command}.json").read_text())
    new = plan_command(load_scenario(SCENARIOS / f"{scenario}.yaml"), command)
    new.pop("planning_ms")
    assert differences(new, ref) == []


def test_a_moved_waypoint_is_a_difference() -> None:
    ref = {"aircraft": [{"waypoints": [[0.0, 1.0]], "altitude_layer": 1}], "notes": ["a"]}
    moved = {"aircraft": [{"waypoints": [[0.0, 1.0 + 3e-6]], "altitude_layer": 1}], "notes": ["a"]}
    relayered = {"aircraft": [{"waypoints": [[0.0, 1.0]], "altitude_layer": 2}], "notes": ["a"]}
    assert differences(ref, ref) == []
    assert differences(moved, ref) == [".aircraft[0].waypoints[0][1]: 1.000003 != 1.0"]
    assert differences(relayered, ref) == [".aircraft[0].altitude_layer: 2 != 1"]
