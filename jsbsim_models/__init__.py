"""JSBSim data of this project's UAV (aircraft/, engine/, systems/), loaded from the installed package.

`ROOT` is the explicit JSBSim root directory; never rely on the working directory.
"""

from __future__ import annotations

from pathlib import Path

ROOT: Path = Path(__file__).resolve().parent
AIRCRAFT_DIR: Path = ROOT / "aircraft"
ENGINE_DIR: Path = ROOT / "engine"
SYSTEMS_DIR: Path = ROOT / "systems"

# The project's airframe (aircraft/uav25/uav25.xml, see docs/airframe.md).
MODEL_NAME: str = "uav25"
# FDM integration rate: the inner loops of systems/uav25-inner-loops.xml run at this rate.
FDM_RATE_HZ: float = 100.0
