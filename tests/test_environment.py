"""A scenario's environment: steady wind and JSBSim turbulence, seeded per run and aircraft.

The schema's two wind forms and their errors; named severities and indices; the seeds (the
same run seed and id give the same gusts, another id or seed other gusts); JSBSim flying them
(gusts present, repeatable, kept through a catapult launch); the flags `swarm up` and compose
hand to `python -m vehicle`; the kinematic airframe refusing turbulence.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest
from pydantic import ValidationError

from station.environment import SEVERITIES, Environment, TurbulenceSpec, Wind
from station.scenario import parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.up_plan import vehicle_args
from vehicle.air import Turbulence
from vehicle.aircraft import Aircraft
from vehicle.model import InitialState

BASE = {
    "name": "air",
    "aircraft": {"count": 2, "initial": {"positions": [[0, 0], [0, 200]]}},
    "timeline": [{"command": "switch", "formation": {"shape": "column"}}],
}


def test_wind_in_either_form() -> None:
    assert Wind(speed_mps=10.0, from_deg=270.0).ned_mps() == pytest.approx((0.0, 10.0, 0.0), abs=1e-9)
    assert Wind(speed_mps=4.0, from_deg=0.0).ned_mps() == pytest.approx((-4.0, 0.0, 0.0), abs=1e-9)
    assert Wind(north_mps=2.0).ned_mps() == (2.0, 0.0, 0.0)
    for bad in (
        {},
        {"north_mps": 1.0, "speed_mps": 3.0, "from_deg": 10.0},
        {"speed_mps": 3.0},
        {"east_mps": 41.0},
    ):
        with pytest.raises(ValidationError):
            Wind(**bad)
    assert Environment().wind_ned_mps() == (0.0, 0.0, 0.0)


def test_severities_and_seeds() -> None:
    moderate = TurbulenceSpec().for_aircraft(3, run_seed=7)
    assert (moderate.model, moderate.severity) == ("milspec", 4)
    assert (
        moderate.wind_20ft_mps == pytest.approx(SEVERITIES["moderate"][1]) == pytest.approx(15.43, abs=0.01)
    )
    assert TurbulenceSpec(severity="severe").for_aircraft(3, 7).severity == 6
    index = TurbulenceSpec(model="tustin", severity=2, wind_20ft_mps=5.0).for_aircraft(1, 0)
    assert (index.turb_type, index.severity, index.wind_20ft_mps) == (4, 2, 5.0)
    assert TurbulenceSpec().for_aircraft(3, 7) == moderate  # a run replays
    others = {TurbulenceSpec().for_aircraft(i, 7).seed for i in range(1, 251)}
    assert len(others) == 250  # no two aircraft of a swarm meet the same gusts
    assert TurbulenceSpec().for_aircraft(3, 8).seed != moderate.seed
    assert TurbulenceSpec(seed=5).for_aircraft(3, 7) == TurbulenceSpec(seed=5).for_aircraft(3, 99)
    for bad in ({"severity": 8}, {"severity": "extreme"}, {"wind_20ft_mps": -1.0}, {"model": "vonkarman"}):
        with pytest.raises(ValidationError):
            TurbulenceSpec(**bad)


def _gusts(turbulence: Turbulence | None, seconds: float = 20.0) -> np.ndarray:
    aircraft = Aircraft(
        InitialState(lat_deg=47.0, lon_deg=8.0, alt_msl_m=0.0, heading_deg=90.0, airborne_alt_rel_m=300.0)
    )
    if turbulence is not None:
        aircraft.set_turbulence(turbulence)
    out = []
    for k in range(1, int(seconds * 10) + 1):
        aircraft.step(k * 0.1)
        out.append(aircraft.fdm.total_wind_ned_mps())
    return np.array(out)


def test_jsbsim_flies_the_gusts_and_repeats_them() -> None:
    calm = _gusts(None)
    assert np.abs(calm).max() < 1e-9
    moderate = Turbulence("milspec", 4, 15.4, seed=11)
    gusts = _gusts(moderate)
    assert 0.5 < gusts[:, 1].std() < 5.0  # moderate: about 1.5 m/s at 300 m
    assert np.array_equal(gusts, _gusts(moderate))
    assert not np.array_equal(gusts, _gusts(Turbulence("milspec", 4, 15.4, seed=12)))


def test_gusts_survive_a_catapult_launch() -> None:
    aircraft = Aircraft(InitialState(lat_deg=47.0, lon_deg=8.0, alt_msl_m=0.0, heading_deg=90.0))
    aircraft.set_turbulence(Turbulence("milspec", 6, 23.0, seed=3))
    assert aircraft.arm(True).accepted and aircraft.takeoff(100.0).accepted
    winds = []
    for k in range(1, 301):
        aircraft.step(k * 0.1)
        winds.append(aircraft.fdm.total_wind_ned_mps())
    assert np.array(winds)[100:].std(axis=0).max() > 0.5


def test_the_vehicle_flags_from_a_scenario() -> None:
    scenario = parse_scenario(
        {
            **BASE,
            "environment": {
                "wind": {"speed_mps": 5, "from_deg": 90},
                "turbulence": {"severity": "light", "seed": 4},
            },
        }
    )
    args = vehicle_args(scenario, 2)
    flag = {name: args[args.index(name) + 1] for name in args if name.startswith("--")}
    assert float(flag["--wind-east"]) == pytest.approx(-5.0) and abs(float(flag["--wind-north"])) < 1e-9
    expected = scenario.environment.turbulence.for_aircraft(2, run_seed=0)  # type: ignore[union-attr]
    assert (flag["--turbulence"], flag["--turbulence-severity"]) == ("milspec", "3")
    assert int(flag["--turbulence-seed"]) == expected.seed and float(
        flag["--turbulence-wind20"]
    ) == pytest.approx(7.72, abs=0.01)
    assert "--turbulence" not in vehicle_args(parse_scenario(BASE), 2)


def test_the_vehicle_refuses_bad_turbulence_flags_in_one_line() -> None:
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "vehicle",
            "--id",
            "3",
            "--turbulence",
            "milspec",
            "--turbulence-severity",
            "9",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and "severity 9" in result.stderr and "Traceback" not in result.stderr


def test_the_kinematic_airframe_refuses_turbulence() -> None:
    scenario = parse_scenario({**BASE, "environment": {"turbulence": {}}})
    with pytest.raises(ValueError, match="JSBSim airframe"):
        LockstepRun(scenario, RunOptions(airframe="kinematic"))
    calm = LockstepRun(
        parse_scenario({**BASE, "environment": {"wind": {"east_mps": 3}}}), RunOptions(airframe="kinematic")
    )
    assert calm.wind_ned_mps == (0.0, 3.0, 0.0)
    override = RunOptions(airframe="kinematic", wind_ned_mps=(1.0, 0.0, 0.0))
    assert LockstepRun(
        parse_scenario({**BASE, "environment": {"wind": {"east_mps": 3}}}), override
    ).wind_ned_mps == (
        1.0,
        0.0,
        0.0,
    )
    assert math.isfinite(calm.now_s)
