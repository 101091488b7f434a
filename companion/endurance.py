"""Whether this aircraft's battery can fly a route: the energy estimate and the refusal it gives.

A route of `length_m` flown at `airspeed_mps` takes length / airspeed seconds at the uav25's
level-flight electrical power for that airspeed (`LEVEL_POWER_W`: the trimmed throttle of
docs/airframe.md x the 3 kW motor), plus `POWER_MARGIN` for the turns, climbs and speed
corrections of a real route, drawn at the pack's mean voltage (`vehicle.battery`). What the pack
has for it is the charge left above the reserve: the larger of the vehicle's BATT_LOW_MAH and
BATT_CRT_MAH, so the route ends before a battery failsafe would take the aircraft out of the swarm.

`VehicleEnergy` is what a plan run asks: it has the vehicle send its battery (BATTERY_STATUS on
MAV_CMD_REQUEST_MESSAGE) and those parameters (PARAM_REQUEST_READ) when a run starts, and checks a
route against what it heard. Nothing heard yet (a vehicle that does not answer): no refusal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.vehicle_link import VehicleLink
from vehicle.battery import BATTERY_MEAN_V

# Level flight at 300 m MSL, from the trim table of docs/airframe.md: airspeed m/s -> throttle x 3 kW
_TRIM_AIRSPEED_MPS = (18.0, 20.0, 25.0, 30.0, 35.0, 40.0)
LEVEL_POWER_W = (381.0, 420.0, 606.0, 921.0, 1392.0, 2028.0)
POWER_MARGIN = 0.15  # turns (up to 30 deg of bank), climbs to the layers, speed changes
_J_PER_MAH = 3.6 * BATTERY_MEAN_V


@dataclass(frozen=True, slots=True)
class EnergyLeft:
    """What the vehicle says of its pack: charge left and the reserve a route must leave in it."""

    left_mah: float  # BATT_CAPACITY - consumed
    reserve_mah: float  # max(BATT_LOW_MAH, BATT_CRT_MAH)


def level_power_w(airspeed_mps: float) -> float:
    """Electrical power of level flight at `airspeed_mps` (interpolated, held at the table's ends)."""
    return float(np.interp(airspeed_mps, _TRIM_AIRSPEED_MPS, LEVEL_POWER_W))


def route_energy_mah(length_m: float, airspeed_mps: float) -> float:
    """The charge a route of `length_m` flown at `airspeed_mps` is estimated to draw (mAh)."""
    seconds = max(length_m, 0.0) / max(airspeed_mps, 1.0)
    return seconds * level_power_w(airspeed_mps) * (1.0 + POWER_MARGIN) / _J_PER_MAH


def energy_refusal(length_m: float, airspeed_mps: float, energy: EnergyLeft | None) -> str:
    """'' when the route fits in what the pack has above its reserve (or nothing is known), else why
    not (the ground station puts "aircraft N: " before it)."""
    if energy is None:
        return ""
    need = route_energy_mah(length_m, airspeed_mps)
    usable = energy.left_mah - energy.reserve_mah
    if need <= usable:
        return ""
    return (
        f"needs {need:.0f} mAh for its route ({length_m / 1000.0:.1f} km), "
        f"has {max(usable, 0.0):.0f} mAh left above its {energy.reserve_mah:.0f} mAh reserve"
    )


class VehicleEnergy:
    """The energy checks of a plan run, over the companion's link to its vehicle."""

    def __init__(self, link: VehicleLink) -> None:
        self.link = link

    def refresh(self, now_s: float) -> None:
        """Ask the vehicle for its battery and battery parameters (answered within a poll or two)."""
        self.link.request_battery(now_s)

    def left(self) -> EnergyLeft | None:
        """The pack as last heard, None until BATTERY_STATUS and the parameters have all been heard."""
        battery, params = self.link.state.battery_consumed_mah, self.link.battery_params
        if battery is None or "BATT_CAPACITY" not in params:
            return None
        reserve = max(params.get("BATT_LOW_MAH", 0.0), params.get("BATT_CRT_MAH", 0.0))
        return EnergyLeft(params["BATT_CAPACITY"] - battery, reserve)

    def refusal(self, length_m: float, airspeed_mps: float) -> str:
        return energy_refusal(length_m, airspeed_mps, self.left())
