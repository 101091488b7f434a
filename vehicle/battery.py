"""The aircraft's battery: charge, voltage and the low / critical levels of ArduPlane's battery failsafe.

The pack is 12S Li-ion of `BATT_CAPACITY` mAh; its resting voltage falls linearly with the charge
left, from 50.4 V full to 42.0 V empty (4.2 .. 3.5 V a cell), with no sag under load. The
airframes count the energy their motor draws (throttle x 3 kW); `read_battery` turns
that into what a battery monitor measures: the charge drawn (mAh, what ArduPilot's `consumed_mah`
counts and BATTERY_STATUS reports), the share left and the voltage. The energy of a full pack is
capacity x the mean voltage (46.2 V), so 32 000 mAh hold 1478 Wh.

`battery_level` is ArduPilot's failsafe rule (AP_BattMonitor): a level is reached when the charge
left is at or below its mAh threshold or the voltage at or below its voltage threshold; a threshold
of 0 disables that check; critical outranks low. `BatteryMonitor` latches the highest level
reached, so each failsafe triggers once (ArduPilot keeps a battery's failsafe until reboot).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

CELLS = 12
BATTERY_FULL_V = 4.2 * CELLS  # 50.4 V
BATTERY_EMPTY_V = 3.5 * CELLS  # 42.0 V
BATTERY_MEAN_V = 0.5 * (BATTERY_FULL_V + BATTERY_EMPTY_V)  # 46.2 V: full-pack energy / charge
_J_PER_MAH_V = 3.6  # one mAh at one volt, in joules


@dataclass(frozen=True, slots=True)
class BatteryReading:
    """What the battery monitor measures after `energy_j` were drawn from a `capacity_mah` pack."""

    consumed_mah: float
    energy_j: float
    remaining: float  # 0..1 of the capacity (ArduPilot: (capacity - consumed) / capacity)
    voltage_v: float  # resting voltage of the pack


def pack_energy_j(capacity_mah: float) -> float:
    """The energy a full pack of `capacity_mah` holds (J)."""
    return capacity_mah * _J_PER_MAH_V * BATTERY_MEAN_V


def read_battery(energy_j: float, capacity_mah: float) -> BatteryReading:
    """The charge drawn, share left and voltage after `energy_j` (J) from a full `capacity_mah` pack.

    With the voltage linear in the share left r, V(r) = Ve + (Vf - Ve) r, the energy of drawing a
    share u = 1 - r is C (Vf u - (Vf - Ve) u^2 / 2), C the capacity in coulombs: solved for u.
    Energy drawn past empty (the airframes cut the motor there) counts at the empty voltage."""
    coulombs = capacity_mah * 3.6
    full_j = pack_energy_j(capacity_mah)
    span_v = BATTERY_FULL_V - BATTERY_EMPTY_V
    if energy_j >= full_j:
        used = 1.0 + (energy_j - full_j) / (coulombs * BATTERY_EMPTY_V)
    else:
        disc = BATTERY_FULL_V * BATTERY_FULL_V - 2.0 * span_v * max(energy_j, 0.0) / coulombs
        used = (BATTERY_FULL_V - math.sqrt(max(disc, 0.0))) / span_v
    remaining = max(1.0 - used, 0.0)
    return BatteryReading(used * capacity_mah, energy_j, remaining, BATTERY_EMPTY_V + span_v * remaining)


class BatteryLevel(IntEnum):
    """A battery failsafe level, ordered as ArduPilot's (None < Low < Critical)."""

    OK = 0
    LOW = 1
    CRITICAL = 2


@dataclass(frozen=True, slots=True)
class BatteryThresholds:
    """The failsafe thresholds (BATT_LOW_MAH, BATT_CRT_MAH, BATT_LOW_VOLT, BATT_CRT_VOLT); 0 disables one."""

    low_mah: float = 0.0
    critical_mah: float = 0.0
    low_v: float = 0.0
    critical_v: float = 0.0


def battery_level(left_mah: float, voltage_v: float, limits: BatteryThresholds) -> BatteryLevel:
    """The level a pack with `left_mah` left at `voltage_v` is at: critical, low or ok (ArduPilot
    checks critical first)."""

    def reached(mah: float, volt: float) -> bool:
        return (mah > 0.0 and left_mah <= mah) or (volt > 0.0 and voltage_v <= volt)

    if reached(limits.critical_mah, limits.critical_v):
        return BatteryLevel.CRITICAL
    if reached(limits.low_mah, limits.low_v):
        return BatteryLevel.LOW
    return BatteryLevel.OK


class BatteryMonitor:
    """The highest failsafe level reached so far; `update` answers a level only the first time."""

    def __init__(self) -> None:
        self.level = BatteryLevel.OK

    def update(self, level: BatteryLevel) -> BatteryLevel | None:
        """A new, higher level (once; a critical reached first skips low), else None."""
        if level <= self.level:
            return None
        self.level = level
        return level


def failsafe_text(level: BatteryLevel, voltage_v: float, consumed_mah: float) -> str:
    """ArduPilot's STATUSTEXT for a battery failsafe (severity WARNING)."""
    return f"Battery 1 is {level.name.lower()} {voltage_v:.2f}V used {consumed_mah:.0f} mAh"
