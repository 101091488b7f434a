"""A scenario's `environment`: the steady wind and the turbulence every vehicle flies in.

Wind is given as the direction the air moves toward (`north_mps`, `east_mps`), or as a speed
and the direction it blows FROM (`speed_mps`, `from_deg`: the meteorological convention, 270 =
a west wind blowing east). Turbulence is JSBSim's (vehicle/air.py): a named severity sets the
usual pair of severity index and 20 ft wind of MIL-HDBK-1797 (light 3 and 15 kt, moderate 4
and 30 kt, severe 6 and 45 kt); an index 0-7 and an explicit `wind_20ft_mps` may be given
instead. Each vehicle's gusts are seeded from the run's seed (or the block's own `seed`) and
its aircraft id, so a run replays exactly and no two aircraft meet the same gust.
"""

from __future__ import annotations

import math
import zlib
from typing import Literal

from pydantic import Field, model_validator

from companion.net.commands import Model
from vehicle.air import MAX_SEED, MAX_SEVERITY, MAX_WIND_20FT_MPS, Turbulence

KT_MPS = 0.514444
MAX_WIND_MPS = 40.0  # what the vehicles accept (vehicle/aircraft.py)
# name -> (JSBSim severity index, wind 20 ft above ground, m/s)
SEVERITIES: dict[str, tuple[int, float]] = {
    "light": (3, 15.0 * KT_MPS),
    "moderate": (4, 30.0 * KT_MPS),
    "severe": (6, 45.0 * KT_MPS),
}


class Wind(Model):
    """Steady wind: `north_mps`/`east_mps` (toward), or `speed_mps` with `from_deg`."""

    north_mps: float | None = Field(default=None, ge=-MAX_WIND_MPS, le=MAX_WIND_MPS)
    east_mps: float | None = Field(default=None, ge=-MAX_WIND_MPS, le=MAX_WIND_MPS)
    speed_mps: float | None = Field(default=None, ge=0, le=MAX_WIND_MPS)
    from_deg: float | None = Field(default=None, ge=0, le=360, description="where it blows from")

    @model_validator(mode="after")
    def _one_form(self) -> Wind:
        components = self.north_mps is not None or self.east_mps is not None
        polar = self.speed_mps is not None or self.from_deg is not None
        if components == polar:
            raise ValueError("give north_mps/east_mps, or speed_mps with from_deg (one of the two)")
        if polar and (self.speed_mps is None or self.from_deg is None):
            raise ValueError("speed_mps and from_deg go together")
        return self

    def ned_mps(self) -> tuple[float, float, float]:
        """(north, east, down) m/s the air moves toward."""
        if self.speed_mps is not None and self.from_deg is not None:
            toward = math.radians(self.from_deg + 180.0)
            return self.speed_mps * math.cos(toward), self.speed_mps * math.sin(toward), 0.0
        return self.north_mps or 0.0, self.east_mps or 0.0, 0.0


class TurbulenceSpec(Model):
    """JSBSim turbulence for every vehicle of the run (module docstring)."""

    model: Literal["milspec", "tustin"] = "milspec"
    severity: Literal["light", "moderate", "severe"] | int = Field(
        default="moderate", description=f"a name, or the severity index 0..{MAX_SEVERITY}"
    )
    wind_20ft_mps: float | None = Field(
        default=None,
        ge=0,
        le=MAX_WIND_20FT_MPS,
        description="default: the named severity's (moderate's for an index)",
    )
    seed: int | None = Field(default=None, ge=0, le=MAX_SEED, description="default: the run's seed")

    @model_validator(mode="after")
    def _index_in_range(self) -> TurbulenceSpec:
        if isinstance(self.severity, int) and not 0 <= self.severity <= MAX_SEVERITY:
            raise ValueError(f"severity {self.severity}: an index is 0..{MAX_SEVERITY}")
        return self

    def for_aircraft(self, aircraft_id: int, run_seed: int) -> Turbulence:
        """What vehicle `aircraft_id` flies in, its gusts seeded from the seed and its id."""
        named = self.severity if isinstance(self.severity, str) else "moderate"
        index, wind_20ft = SEVERITIES[named]
        if isinstance(self.severity, int):
            index = self.severity
        base = self.seed if self.seed is not None else run_seed
        seed = zlib.crc32(f"{base}:{aircraft_id}".encode()) % (MAX_SEED + 1)
        chosen = self.wind_20ft_mps if self.wind_20ft_mps is not None else wind_20ft
        return Turbulence(self.model, index, chosen, seed)


class Environment(Model):
    """The air of the whole run; none of it by default (still air)."""

    wind: Wind | None = None
    turbulence: TurbulenceSpec | None = None

    def wind_ned_mps(self) -> tuple[float, float, float]:
        return (0.0, 0.0, 0.0) if self.wind is None else self.wind.ned_mps()
