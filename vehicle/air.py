"""The air an aircraft flies in: steady wind and JSBSim turbulence, as the vehicle takes them.

Turbulence is JSBSim's own (FGWinds): the MIL-F-8785C/MIL-HDBK-1797 Dryden model (`milspec`,
turb-type 3) or its Tustin discretisation (`tustin`, 4), with a severity index 0-7 (the
probability of exceeding the turbulence intensity: 3 = light 1e-2, 4 = moderate 1e-3, 6 =
severe 1e-5) and the wind speed 20 ft above ground that scales it at low altitude. The seed
makes a run replay exactly; aircraft with different seeds meet different gusts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

TURBULENCE_MODELS = {"milspec": 3, "tustin": 4}  # name -> JSBSim atmosphere/turb-type
MAX_SEVERITY = 7
MAX_WIND_20FT_MPS = 40.0
MAX_SEED = 2**31 - 1


@dataclass(frozen=True, slots=True)
class Turbulence:
    """JSBSim turbulence for one aircraft (see the module docstring)."""

    model: str = "milspec"
    severity: int = 4
    wind_20ft_mps: float = 15.4
    seed: int = 0

    def __post_init__(self) -> None:
        if self.model not in TURBULENCE_MODELS:
            raise ValueError(f"turbulence model {self.model!r}: expected one of {sorted(TURBULENCE_MODELS)}")
        if not 0 <= self.severity <= MAX_SEVERITY:
            raise ValueError(f"turbulence severity {self.severity}: expected 0..{MAX_SEVERITY}")
        if not (math.isfinite(self.wind_20ft_mps) and 0.0 <= self.wind_20ft_mps <= MAX_WIND_20FT_MPS):
            raise ValueError(f"wind at 20 ft {self.wind_20ft_mps} m/s: expected 0..{MAX_WIND_20FT_MPS}")
        if not 0 <= self.seed <= MAX_SEED:
            raise ValueError(f"turbulence seed {self.seed}: expected 0..{MAX_SEED}")

    @property
    def turb_type(self) -> int:
        return TURBULENCE_MODELS[self.model]
