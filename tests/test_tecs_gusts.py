"""TECS in gusts: the speed rate it damps with is the aircraft's, not the gust's.

A gust changes the airspeed at once and the speed over ground not at all. Differentiating the
airspeed read every tail gust as a deceleration and the throttle and pitch damping pushed the
aircraft into it: in moderate turbulence the autopilot flew 0.3-0.5 m/s faster than demanded on
average, and the ground speed followed the gusts (docs/turbulence.md).
"""

from __future__ import annotations

import math
import statistics

import pytest

from station.environment import SEVERITIES
from vehicle.air import Turbulence
from vehicle.aircraft import Aircraft
from vehicle.autopilot.tecs import Tecs, TecsConfig
from vehicle.model import InitialState


def _throttle_after_gust(ground_known: bool) -> float:
    """Throttle one step after a 1 m/s tail gust hits a trimmed aircraft at 30 m/s."""
    tecs, cfg = Tecs(0.02, 0.3), TecsConfig()
    for _ in range(50):  # steady: on speed, on height
        tecs.update(cfg, 0.1, 300.0, 30.0, 300.0, 0.0, 30.0, 30.0 if ground_known else None)
    _, throttle = tecs.update(cfg, 0.1, 300.0, 30.0, 300.0, 0.0, 29.0, 30.0 if ground_known else None)
    return throttle


def test_a_gust_is_not_read_as_a_deceleration() -> None:
    # The same 1 m/s airspeed error either way; only the damping on the rate differs. With the
    # ground speed unchanged the throttle answers the speed error (0.4 m/s^2 asked for); read
    # from the airspeed, the gust was a 10 m/s^2 deceleration and the throttle went to full.
    assert _throttle_after_gust(True) < 0.6
    assert _throttle_after_gust(False) == pytest.approx(1.0)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_in_moderate_turbulence_the_demanded_airspeed_is_flown_on_average(seed: int) -> None:
    start = InitialState(47.0, 8.0, 0.0, heading_deg=90.0, airborne_alt_rel_m=300.0, speed_mps=30.0)
    ac = Aircraft(start)
    index, wind_20ft = SEVERITIES["moderate"]
    ac.set_turbulence(Turbulence("milspec", index, wind_20ft, seed))
    airspeed, height = [], []
    for k in range(1, 1201):  # 120 s, the first 20 s left out
        ac.step(0.1 * k)
        s = ac.state()
        if k > 200:
            airspeed.append(s.airspeed_mps)
            height.append(s.alt_rel_m)
    # before: 30.26-30.48 m/s on average, height deviation 1.5-2.7 m
    assert statistics.fmean(airspeed) == pytest.approx(30.0, abs=0.12)
    assert statistics.pstdev(height) < 1.8
    assert all(math.isfinite(h) for h in height)
