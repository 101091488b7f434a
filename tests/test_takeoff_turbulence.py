"""The catapult climb-out in moderate JSBSim turbulence: no launch ends on the ground.

The catapult leaves the aircraft 3 m up at 22 m/s; near the ground the Dryden gusts are short
and strong, and with the old 5 deg pitch floor 8 of 600 seeded launches came down within two
seconds. These are those eight seeds: with the 10 deg floor below 20 m every one climbs away.
"""

from __future__ import annotations

import pytest

from station.environment import SEVERITIES
from vehicle.air import Turbulence
from vehicle.aircraft import Aircraft
from vehicle.model import InitialState

# seeds whose launch hit the ground with a 5 deg floor (found over seeds 0..599)
GROUNDED_BEFORE = (94, 175, 219, 410, 483, 538, 575, 577)


def _lowest_height_m(seed: int) -> float | None:
    """Lowest height over the first 10 s after the launch; None if it came down."""
    ac = Aircraft(InitialState(lat_deg=47.0, lon_deg=8.0, alt_msl_m=0.0, heading_deg=90.0))
    index, wind_20ft = SEVERITIES["moderate"]
    ac.set_turbulence(Turbulence("milspec", index, wind_20ft, seed))
    assert ac.arm(True).accepted and ac.takeoff(30.0).accepted
    lowest = float("inf")
    for k in range(1, 101):
        ac.step(0.1 * k)
        s = ac.state()
        if not s.in_air:
            return None
        lowest = min(lowest, s.alt_rel_m)
    assert s.alt_rel_m > 20.0  # climbing away, not just still up
    return lowest


@pytest.mark.parametrize("seed", GROUNDED_BEFORE)
def test_a_launch_into_moderate_turbulence_climbs_away(seed: int) -> None:
    lowest = _lowest_height_m(seed)
    assert lowest is not None, f"seed {seed}: ground contact after the catapult"
    assert lowest > 0.5
