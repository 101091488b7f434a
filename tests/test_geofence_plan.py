"""The scenario's geofence: its schema, and the planner refusing routes that leave it.

`swarm plan` and every complete companion plan through `companion.swarm_plan.plan_swarm`, which
refuses a plan whose route (turn arcs and settling leg included) leaves the fence or whose
altitude is outside its band; the lockstep run shows a refused command failing with the reason
before anything flies, and one inside the fence flying as without it.
"""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest
from gcs_support import ServedApp

from companion.net.commands import Geofence, Order, Switch, order_of
from companion.net.kinds import CommandState
from companion.planning.fence import FenceZone
from station.scenario import ScenarioError, parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from tests.test_gcs_api import AUTH, peers, served  # noqa: F401 (fixtures)

ROOT = Path(__file__).resolve().parents[1]
BIG = [[-2000, -3000], [9000, -3000], [9000, 4000], [-2000, 4000]]
SMALL = [[-500, -500], [1500, -500], [1500, 1100], [-500, 1100]]
SCENARIO: dict[str, Any] = {
    "name": "geofence",
    "aircraft": {"count": 4, "initial": {"positions": [[0, 0], [0, 150], [0, 300], [0, 450]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
    "geofence": {"polygon": BIG, "min_alt_m": 100, "max_alt_m": 600},
}


def scenario(**fence: Any) -> dict[str, Any]:
    data = copy.deepcopy(SCENARIO)
    data["geofence"] = {**data["geofence"], **fence}
    return data


@pytest.mark.parametrize(
    ("fence", "message"),
    [
        ({"polygon": [[0, 0], [100, 0]]}, "geofence.polygon: needs at least 3 vertices, got 2"),
        ({"polygon": [[0, 0], [100, 100], [100, 0], [0, 100]]}, "geofence.polygon: not a simple polygon"),
        ({"polygon": [[0, 0], [50, 0], [100, 0]]}, "geofence.polygon: "),
        ({"min_alt_m": 600}, "geofence: min_alt_m 600 must be below max_alt_m 600"),
        ({"circle": {"center": [0, 0], "radius_m": 5000}}, "geofence: give exactly one of polygon or circle"),
        ({"polygon": None}, "geofence: give exactly one of polygon or circle"),
        ({"action": "land"}, "geofence.action: Input should be 'report' or 'rtl'"),
        ({"max_alt_m": float("nan")}, "geofence.max_alt_m: Input should be a finite number"),
        ({"ceiling_m": 5}, "geofence.ceiling_m: Extra inputs are not permitted"),
    ],
)
def test_bad_fences_are_refused_naming_the_field(fence: dict[str, Any], message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_scenario(scenario(**fence), "x.yaml")
    assert str(err.value).startswith(f"x.yaml: {message}"), str(err.value)


def test_the_fence_rides_in_the_setup_and_a_setup_without_one_is_unchanged_on_the_wire() -> None:
    scn = parse_scenario(scenario())
    setup = scn.setup()
    assert setup.geofence == scn.geofence and setup.altitude_m == scn.aircraft.altitude_m
    switch = scn.timeline[0]
    assert isinstance(switch, Switch)
    order = Order(7, switch, 1.0, (1, 2, 3, 4), setup)
    assert order_of(order.to_message()).setup == setup  # decoded back whole
    bare = parse_scenario({k: v for k, v in SCENARIO.items() if k != "geofence"}).setup()
    body = Order(7, order.spec, 1.0, (1,), bare).to_message().setup
    assert "geofence" not in body and "altitude_m" not in body


def test_circle_zone_and_margin() -> None:
    fence = Geofence.model_validate({"circle": {"center": [0, 0], "radius_m": 1000}, "margin_m": 100})
    zone = FenceZone.of(None, ((0.0, 0.0), 1000.0), 100.0, 600.0, fence.margin_m)
    assert zone.first_outside(np.array([[0.0, 0.0], [850.0, 0.0]]), 300.0) is None
    out = zone.first_outside(np.array([[0.0, 0.0], [950.0, 0.0]]), 300.0)
    assert out is not None and 899.0 < out[0] <= 910.0
    assert zone.altitude_problem(650.0) == "650 m is above the fence ceiling 600 m"
    assert zone.altitude_problem(50.0) == "50 m is below the fence floor 100 m"


def _plan(data: dict[str, Any], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    path = tmp_path / "s.json"
    path.write_text(json.dumps(data))
    return subprocess.run(
        [sys.executable, "-m", "swarm", "plan", str(path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )


def test_swarm_plan_refuses_a_route_leaving_the_fence_and_plans_one_inside(tmp_path: Path) -> None:
    refused = _plan(scenario(polygon=SMALL), tmp_path)
    assert refused.returncode == 1
    assert "command 1 (switch): route of aircraft " in refused.stderr + refused.stdout
    assert "leaves the geofence at (" in refused.stderr + refused.stdout
    high = _plan(scenario(max_alt_m=250), tmp_path)  # the formation altitude is 300 m
    assert high.returncode == 1 and "above the fence ceiling 250 m" in high.stderr + high.stdout
    assert _plan(scenario(), tmp_path).returncode == 0


def test_lockstep_refused_switch_fails_with_the_reason_before_anything_flies() -> None:
    run = LockstepRun(
        parse_scenario(scenario(polygon=SMALL)), RunOptions(airframe="kinematic", max_time_s=120.0)
    )
    run.run()
    (switch,) = run.director.commands.values()
    assert switch.state == CommandState.FAILED
    assert "route of aircraft" in switch.reason and "leaves the geofence at (" in switch.reason
    assert all(n.agent.pilot.flight is None for n in run.nodes)  # no member flies a route


def test_rest_refuses_a_bad_fence_with_422_naming_the_field(served: ServedApp) -> None:  # noqa: F811
    url, body = f"{served.url}/api/scenarios", scenario(polygon=[[0, 0], [100, 100], [100, 0], [0, 100]])
    response = httpx.post(url, json=body, headers=AUTH)
    assert response.status_code == 422
    assert response.json()["detail"][0]["loc"] == ["body", "geofence", "polygon"]
    response = httpx.post(url, json=scenario(min_alt_m=700), headers=AUTH)
    assert (
        response.status_code == 422 and "min_alt_m 700 must be below" in response.json()["detail"][0]["msg"]
    )
    assert httpx.post(url, json=scenario(), headers=AUTH).status_code == 201
