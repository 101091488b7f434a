"""The companion's energy check: the estimate, the refusal, the battery read from the vehicle, and a
lockstep command that one aircraft's battery cannot fly (it fails with why, before that aircraft
flies any of it)."""

from __future__ import annotations

from typing import Any

import pytest

from companion.endurance import (
    LEVEL_POWER_W,
    POWER_MARGIN,
    EnergyLeft,
    VehicleEnergy,
    energy_refusal,
    level_power_w,
    route_energy_mah,
)
from companion.net.kinds import CommandState
from companion.vehicle_link import TransferStatus, VehicleLink
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from vehicle.kinematic import KinematicAircraft
from vehicle.mavlink.endpoint import MavlinkEndpoint
from vehicle.model import InitialState


def test_the_estimate_is_time_at_level_power_plus_the_margin_at_the_mean_voltage() -> None:
    # 27 km at 30 m/s: 900 s at 921 W, +15 %, over 46.2 V
    assert route_energy_mah(27_000.0, 30.0) == pytest.approx(900.0 * 921.0 * 1.15 / (3.6 * 46.2))
    assert route_energy_mah(27_000.0, 30.0) == pytest.approx(5731.0, abs=1.0)
    assert route_energy_mah(54_000.0, 30.0) == pytest.approx(2.0 * route_energy_mah(27_000.0, 30.0))
    assert route_energy_mah(0.0, 30.0) == 0.0 and route_energy_mah(-5.0, 30.0) == 0.0
    # faster costs more per metre (drag), slower less
    e22, e30, e36 = (route_energy_mah(10_000.0, v) for v in (22.0, 30.0, 36.0))
    assert e22 < e30 < e36
    assert level_power_w(27.5) == pytest.approx((606.0 + 921.0) / 2.0)
    assert level_power_w(10.0) == LEVEL_POWER_W[0] and level_power_w(50.0) == LEVEL_POWER_W[-1]
    assert POWER_MARGIN == 0.15


def test_the_refusal_counts_the_reserve_and_says_the_numbers() -> None:
    need = route_energy_mah(12_000.0, 30.0)  # about 2545 mAh
    assert energy_refusal(12_000.0, 30.0, None) == ""  # nothing known: no refusal
    assert energy_refusal(12_000.0, 30.0, EnergyLeft(need + 3200.0, 3200.0)) == ""
    why = energy_refusal(12_000.0, 30.0, EnergyLeft(4000.0, 3200.0))
    assert why == f"needs {need:.0f} mAh for its route (12.0 km), has 800 mAh left above its 3200 mAh reserve"
    below = energy_refusal(12_000.0, 30.0, EnergyLeft(1000.0, 3200.0))
    assert below.endswith("has 0 mAh left above its 3200 mAh reserve")


def _link_to_a_vehicle(capacity: float, seconds: float) -> tuple[VehicleLink, KinematicAircraft]:
    aircraft = KinematicAircraft(InitialState(47.0, 8.0, 400.0, 90.0, airborne_alt_rel_m=300.0))
    assert aircraft.param_store.set("BATT_CAPACITY", capacity)
    endpoint = MavlinkEndpoint(aircraft, 1)
    link = VehicleLink(1)
    t = 0.0
    while t < seconds:
        t = round(t + 0.1, 6)
        aircraft.step(t)
        for _, data in endpoint.poll(t):
            link.receive(data, t)
        endpoint.receive("companion", link.poll(t), t)
        if t == 5.0:
            VehicleEnergy(link).refresh(t)
    return link, aircraft


def test_the_battery_is_read_from_the_vehicle_when_asked_and_only_then() -> None:
    quiet, _ = _link_to_a_vehicle(20_000.0, 4.0)
    assert VehicleEnergy(quiet).left() is None  # no BATTERY_STATUS stream: nothing heard unasked
    link, aircraft = _link_to_a_vehicle(20_000.0, 6.0)
    left = VehicleEnergy(link).left()
    assert left is not None and left.reserve_mah == 6400.0  # max(BATT_LOW_MAH, BATT_CRT_MAH)
    consumed = link.state.battery_consumed_mah
    assert consumed is not None and 20.0 < consumed < aircraft.state().battery_consumed_mah + 1.0
    assert left.left_mah == 20_000.0 - consumed
    assert link.battery_params == {"BATT_CAPACITY": 20_000.0, "BATT_LOW_MAH": 6400.0, "BATT_CRT_MAH": 3200.0}
    assert VehicleEnergy(link).refusal(100_000.0, 30.0).startswith("needs 21")
    assert VehicleEnergy(link).refusal(10_000.0, 30.0) == ""


SCENARIO: dict[str, Any] = {
    "name": "one-battery-short",
    "aircraft": {"count": 3, "initial": {"positions": [[0, 0], [0, 300], [0, 600]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
}


@pytest.mark.parametrize("short", [True, False])
def test_lockstep_a_member_that_cannot_fly_its_route_fails_the_command_before_flying(short: bool) -> None:
    options = RunOptions(airframe="kinematic", hold_s=5.0, max_time_s=300.0)
    run = LockstepRun(parse_scenario(SCENARIO), options)
    if short:  # aircraft 3: 150 mAh above a 100 mAh reserve, far less than any route here
        params = run.nodes[2].aircraft.param_store
        assert params.set("BATT_CRT_MAH", 0.0) and params.set("BATT_LOW_MAH", 100.0)
        assert params.set("BATT_CAPACITY", 250.0)
    run.run()
    (tracked,) = run.director.commands.values()
    progress = {i: run.nodes[i - 1].agent.status for i in (1, 2, 3)}
    if not short:
        assert tracked.state == CommandState.DONE, tracked.reason
        return
    assert tracked.state == CommandState.FAILED
    assert tracked.reason.startswith("aircraft 3: needs "), tracked.reason
    assert "mAh for its route" in tracked.reason and "above its 100 mAh reserve" in tracked.reason
    # its own report says so (each re-plan it is asked into fails the same way, with less left)
    assert progress[3].status == "failed" and progress[3].detail.startswith("needs ")
    # aircraft 3 flew none of it: no mission went to its vehicle
    assert run.nodes[2].agent.link.mission_status is TransferStatus.IDLE
    assert run.nodes[2].aircraft.mission() == []
    assert all(run.nodes[i].agent.link.mission_status is TransferStatus.ACCEPTED for i in (0, 1))
