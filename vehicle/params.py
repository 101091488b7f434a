"""The autopilot's named parameters: specs with ranges, a store, JSON persistence.

Names follow ArduPlane where one exists (<= 16 characters, the MAVLink limit). `Params`
implements `vehicle.model.ParamStore`; `set()` refuses unknown names and out-of-range values.
When a path is given every accepted change is written atomically (temp file + rename), and
values found in that file are loaded at start (unknown or out-of-range entries are ignored).
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

from vehicle.model import ParamSpec

PARAM_SPECS: tuple[ParamSpec, ...] = (
    ParamSpec("AIRSPEED_CRUISE", 30.0, 18.0, 38.0, "cruise airspeed demand, m/s"),
    ParamSpec("AIRSPEED_MIN", 20.0, 18.0, 30.0, "lowest airspeed demand, m/s"),
    ParamSpec("AIRSPEED_MAX", 38.0, 25.0, 40.0, "highest airspeed demand, m/s"),
    ParamSpec("NAVL1_PERIOD", 17.0, 5.0, 40.0, "L1 guidance period, s"),
    ParamSpec("NAVL1_DAMPING", 0.75, 0.6, 1.0, "L1 guidance damping ratio"),
    ParamSpec("TURN_RADIUS", 300.0, 60.0, 2000.0, "corner arc radius of AUTO missions, m"),
    ParamSpec("ROLL_LIMIT_DEG", 30.0, 10.0, 45.0, "bank angle limit, deg"),
    ParamSpec("PTCH_LIM_MAX_DEG", 20.0, 5.0, 30.0, "pitch-up limit, deg"),
    ParamSpec("PTCH_LIM_MIN_DEG", -15.0, -30.0, -5.0, "pitch-down limit, deg"),
    ParamSpec("THR_MAX", 1.0, 0.3, 1.0, "throttle upper limit, 0..1"),
    ParamSpec("THR_MIN", 0.0, 0.0, 0.5, "throttle lower limit, 0..1"),
    ParamSpec("LOITER_RADIUS", 200.0, 60.0, 2000.0, "LOITER/GUIDED/RTL circle radius, m"),
    ParamSpec("RTL_ALTITUDE", 100.0, 20.0, 2000.0, "RTL altitude above home, m"),
    ParamSpec("TKOFF_ALT", 100.0, 10.0, 2000.0, "TAKEOFF target altitude above home, m"),
    ParamSpec("TKOFF_SPD", 22.0, 18.0, 35.0, "catapult exit airspeed, m/s"),
    ParamSpec("WP_RADIUS", 30.0, 1.0, 500.0, "waypoint acceptance radius, m"),
    ParamSpec("TECS_CLMB_MAX", 4.0, 0.5, 8.0, "maximum climb rate demand, m/s"),
    ParamSpec("TECS_SINK_MAX", 4.0, 0.5, 8.0, "maximum sink rate demand, m/s"),
    ParamSpec("TECS_TIME_CONST", 5.0, 2.0, 20.0, "altitude and airspeed time constant, s"),
    ParamSpec("TECS_THR_DAMP", 0.5, 0.0, 2.0, "throttle damping on energy rate error"),
    ParamSpec("TECS_PTCH_DAMP", 0.6, 0.0, 2.0, "pitch damping on energy balance rate error"),
    ParamSpec("TECS_INTEG_GAIN", 0.1, 0.0, 0.5, "energy integrator gain, 1/s"),
    # companion-loss failsafe (vehicle.mavlink.authority): FS_COMP_* as ArduPlane's FS_GCS_* / FS_LONG_*
    ParamSpec("FS_COMP_TIMEOUT", 15.0, 2.0, 120.0, "companion silent this long: failsafe, s"),
    ParamSpec("FS_COMP_ACTION", 1.0, 0.0, 2.0, "companion lost: 0 none, 1 RTL, 2 LOITER", integer=True),
    ParamSpec("FS_LAYER_M", 30.0, 0.0, 200.0, "failsafe altitude step between aircraft ids, m"),
    ParamSpec("FS_LAYERS", 10.0, 1.0, 50.0, "failsafe altitude layers before the ring grows", integer=True),
    ParamSpec("FS_RING_M", 100.0, 0.0, 1000.0, "failsafe circle radius step per full set of layers, m"),
    # geofence (vehicle.fence): ArduPlane's FENCE_* names; the zones arrive as MAV_MISSION_TYPE_FENCE
    ParamSpec("FENCE_ENABLE", 0.0, 0.0, 1.0, "geofence enforced: 0 off, 1 on", integer=True),
    ParamSpec("FENCE_ACTION", 1.0, 0.0, 1.0, "fence breach: 0 report only, 1 RTL", integer=True),
    ParamSpec("FENCE_ALT_MIN", 0.0, 0.0, 5000.0, "fence floor above home once climbed above it (0: none), m"),
    ParamSpec("FENCE_ALT_MAX", 1000.0, 10.0, 10000.0, "fence ceiling above home, m"),
    ParamSpec("FENCE_MARGIN", 0.0, 0.0, 1000.0, "distance planned routes keep inside the fence, m"),
    # battery and its failsafes (vehicle.battery, vehicle.mavlink.authority): ArduPlane's BATT_* names;
    # BATT_FS_*_ACT: 0 none, 1 RTL, 2 land (no landing here: RTL, as ArduPlane without a landing sequence)
    ParamSpec("BATT_CAPACITY", 32000.0, 10.0, 1_000_000.0, "battery capacity, mAh", integer=True),
    ParamSpec("BATT_LOW_MAH", 6400.0, 0.0, 1_000_000.0, "low battery: mAh left, 0 off", integer=True),
    ParamSpec("BATT_CRT_MAH", 3200.0, 0.0, 1_000_000.0, "critical battery: mAh left, 0 off", integer=True),
    ParamSpec("BATT_LOW_VOLT", 0.0, 0.0, 100.0, "low battery: pack voltage, V, 0 off"),
    ParamSpec("BATT_CRT_VOLT", 0.0, 0.0, 100.0, "critical battery: pack voltage, V, 0 off"),
    ParamSpec("BATT_FS_LOW_ACT", 1.0, 0.0, 2.0, "low battery: 0 none, 1 RTL, 2 land", integer=True),
    ParamSpec("BATT_FS_CRT_ACT", 1.0, 0.0, 2.0, "critical battery: 0 none, 1 RTL, 2 land", integer=True),
)


class ParamError(ValueError):
    """A parameter name or value was refused."""


class Params:
    """Range-checked parameter store, optionally persisted to a JSON file."""

    def __init__(self, specs: Sequence[ParamSpec] = PARAM_SPECS, path: Path | None = None) -> None:
        for spec in specs:
            if len(spec.name) > 16:
                raise ParamError(f"parameter name {spec.name!r} is longer than 16 characters")
        self._specs = tuple(specs)
        self._by_name = {s.name: s for s in self._specs}
        self._values = {s.name: float(s.default) for s in self._specs}
        self._path = path
        self.version = 0  # bumps on every accepted change, so users can cache derived values
        if path is not None and path.exists():
            self._load(path)

    def specs(self) -> Sequence[ParamSpec]:
        return self._specs

    def get(self, name: str) -> float:
        try:
            return self._values[name]
        except KeyError:
            raise ParamError(f"unknown parameter {name!r}") from None

    def check(self, name: str, value: float) -> str:
        """'' when `value` is acceptable for `name`, else the reason it is not."""
        spec = self._by_name.get(name)
        if spec is None:
            return f"unknown parameter {name!r}"
        if not math.isfinite(value):
            return f"{name}: value must be finite"
        if not spec.min <= value <= spec.max:
            return f"{name}: {value:g} outside [{spec.min:g}, {spec.max:g}]"
        if spec.integer and value != round(value):
            return f"{name}: must be an integer"
        return ""

    def set(self, name: str, value: float) -> bool:
        """Accept a value in range (and persist it); False for an unknown name or bad value."""
        if self.check(name, float(value)):
            return False
        self._values[name] = float(value)
        self.version += 1
        if self._path is not None:
            self._save(self._path)
        return True

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise ParamError(f"cannot read parameters from {path}: {exc}") from exc
        if not isinstance(data, dict):
            raise ParamError(f"{path}: expected a JSON object of name -> value")
        for name, value in data.items():
            if isinstance(value, int | float) and not self.check(name, float(value)):
                self._values[name] = float(value)

    def _save(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent)
        try:
            with os.fdopen(fd, "w") as fh:
                json.dump(self._values, fh, indent=1, sort_keys=True)
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
