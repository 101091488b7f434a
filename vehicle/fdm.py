"""The JSBSim flight dynamics model of one aircraft: load, initial conditions, trim, stepping.

A thin shell around `jsbsim.FGFDMExec` loaded from the package's explicit root
(`jsbsim_models.ROOT`), quiet (debug level 0). It knows no autopilot logic: it sets initial
conditions, trims with JSBSim's own longitudinal trim, steps at `FDM_RATE_HZ` and exposes the
cached property nodes of `vehicle.properties`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import jsbsim

from jsbsim_models import FDM_RATE_HZ, MODEL_NAME, ROOT
from vehicle.air import Turbulence
from vehicle.properties import Prop, PropertyNodes

FT_PER_M = 1.0 / 0.3048
M_PER_FT = 0.3048
KTS_PER_MPS = 1.0 / 0.514444
# Steps spun with the motor at a throttle guess before trimming: JSBSim's trim cannot find the
# throttle of a propeller that is not turning near its trimmed speed yet; guesses are tried in
# order (deterministically) until the trim converges.
_WARMUP_STEPS = 20
_WARMUP_THROTTLES = (0.3, 0.15, 0.5, 0.1, 0.8)


class _LevelIC(NamedTuple):
    """Level, wings-level flight at a point, heading and airspeed."""

    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    terrain_m: float
    heading_deg: float
    airspeed_mps: float


class FdmError(RuntimeError):
    """The model could not be loaded or trimmed."""


@dataclass(slots=True, frozen=True)
class TrimResult:
    """JSBSim's longitudinal trim at the initial condition."""

    airspeed_mps: float
    alpha_deg: float
    pitch_deg: float
    elevator_rad: float
    pitch_trim_norm: float
    throttle: float


class Fdm:
    """One JSBSim instance of the project's UAV."""

    def __init__(self, rate_hz: float = FDM_RATE_HZ) -> None:
        if not rate_hz > 0:
            raise ValueError(f"FDM rate must be positive, got {rate_hz}")
        jsbsim.FGJSBBase().debug_lvl = 0  # silence the banner and load messages
        self.exec = jsbsim.FGFDMExec(str(ROOT))
        self.exec.set_debug_level(0)
        if not self.exec.load_model(MODEL_NAME):
            raise FdmError(f"JSBSim could not load model {MODEL_NAME!r} from {ROOT}")
        self.rate_hz = float(rate_hz)
        self.dt_s = 1.0 / self.rate_hz
        self.exec.set_dt(self.dt_s)
        self.nodes = PropertyNodes(self.exec)
        self.run = self.exec.run  # bound once: the hot loop calls it directly
        self._wind_ned_mps = (0.0, 0.0, 0.0)
        self._turbulence: Turbulence | None = None

    def _set_ic(self, ic: _LevelIC) -> None:
        n = self.nodes
        n.set(Prop.IC_LAT_DEG, ic.lat_deg)
        n.set(Prop.IC_LON_DEG, ic.lon_deg)
        n.set(Prop.IC_TERRAIN_FT, ic.terrain_m * FT_PER_M)
        n.set(Prop.IC_ALT_MSL_FT, ic.alt_msl_m * FT_PER_M)
        n.set(Prop.IC_PSI_DEG, ic.heading_deg % 360.0)
        n.set(Prop.IC_VT_KTS, ic.airspeed_mps * KTS_PER_MPS)
        for prop in (
            Prop.IC_PHI_DEG,
            Prop.IC_THETA_DEG,
            Prop.IC_GAMMA_DEG,
            Prop.IC_P_RADPS,
            Prop.IC_Q_RADPS,
            Prop.IC_R_RADPS,
        ):
            n.set(prop, 0.0)

    def start(
        self,
        lat_deg: float,
        lon_deg: float,
        alt_msl_m: float,
        terrain_m: float,
        heading_deg: float,
        airspeed_mps: float,
    ) -> TrimResult:
        """Place the aircraft in level flight and trim it there (JSBSim longitudinal trim).

        Deterministic: the same arguments give bit-identical FDM state.
        """
        if not 18.0 <= airspeed_mps <= 40.0:
            raise FdmError(
                f"cannot trim at {airspeed_mps} m/s (the trim range of the airframe is 18..40 m/s)"
            )
        n = self.nodes
        n.set(Prop.AP_ATTITUDE_HOLD, 0.0)
        for prop in (
            Prop.AILERON_CMD,
            Prop.ELEVATOR_CMD,
            Prop.RUDDER_CMD,
            Prop.PITCH_TRIM_CMD,
            Prop.ROLL_TRIM_CMD,
            Prop.YAW_TRIM_CMD,
        ):
            n.set(prop, 0.0)
        n.set(Prop.SET_RUNNING, -1.0)
        ic = _LevelIC(lat_deg, lon_deg, alt_msl_m, terrain_m, heading_deg, airspeed_mps)
        failure = ""
        for throttle in _WARMUP_THROTTLES:
            self._set_ic(ic)
            self._run_ic()
            n.set(Prop.THROTTLE_CMD, throttle)
            for _ in range(_WARMUP_STEPS):
                self.run()
            self._set_ic(ic)
            self._run_ic()
            try:
                # 0 = longitudinal trim (alpha, throttle, pitch trim). Through FGFDMExec, not the
                # property node: a trim failure is a C++ exception only this path turns into Python.
                self.exec[Prop.DO_SIMPLE_TRIM.value] = 0.0
                break
            except Exception as exc:  # JSBSim's TrimFailureError is not exported as a type
                failure = str(exc)
        else:
            raise FdmError(f"JSBSim trim failed at {airspeed_mps} m/s: {failure}")
        self._apply_air()  # the trim clears the wind too
        return TrimResult(
            airspeed_mps=n.get(Prop.VT_FPS) * M_PER_FT,
            alpha_deg=n.get(Prop.ALPHA_DEG),
            pitch_deg=n.get(Prop.THETA_RAD) * 57.29577951308232,
            elevator_rad=n.get(Prop.ELEVATOR_POS_RAD),
            pitch_trim_norm=n.get(Prop.PITCH_TRIM_CMD),
            throttle=n.get(Prop.THROTTLE_CMD),
        )

    def _run_ic(self) -> None:
        """Apply the initial conditions; JSBSim's run_ic clears the wind, so it is set again.
        Gusts stay off until the trim is done: JSBSim cannot trim in turbulence."""
        if self._turbulence is not None:
            self.nodes.set(Prop.TURB_TYPE, 0.0)
        self.exec.run_ic()
        self.set_wind_ned(*self._wind_ned_mps)

    def _apply_air(self) -> None:
        """The wind, and the gusts from their seed: each start meets the same gusts."""
        self.set_wind_ned(*self._wind_ned_mps)
        if self._turbulence is not None:
            self.set_turbulence(self._turbulence)

    def set_turbulence(self, turbulence: Turbulence) -> None:
        """JSBSim's turbulence (vehicle/air.py), kept for later starts like the wind; the seed is
        set first so the same seed gives the same gusts."""
        self._turbulence = turbulence
        n = self.nodes
        n.set(Prop.RANDOM_SEED, turbulence.seed)
        n.set(Prop.TURB_TYPE, turbulence.turb_type)
        n.set(Prop.TURB_WIND_20FT_FPS, turbulence.wind_20ft_mps * FT_PER_M)
        n.set(Prop.TURB_SEVERITY, turbulence.severity)

    def total_wind_ned_mps(self) -> tuple[float, float, float]:
        """The wind the aircraft meets now, steady plus gusts (m/s NED)."""
        n = self.nodes
        return (
            n.get(Prop.TOTAL_WIND_NORTH_FPS) * M_PER_FT,
            n.get(Prop.TOTAL_WIND_EAST_FPS) * M_PER_FT,
            n.get(Prop.TOTAL_WIND_DOWN_FPS) * M_PER_FT,
        )

    def set_wind_ned(self, north_mps: float, east_mps: float, down_mps: float) -> None:
        """Steady wind through JSBSim's atmosphere (direction the air moves toward); it survives
        later starts (a catapult launch re-initialises the FDM)."""
        self._wind_ned_mps = (north_mps, east_mps, down_mps)
        n = self.nodes
        n.set(Prop.WIND_NORTH_FPS, north_mps * FT_PER_M)
        n.set(Prop.WIND_EAST_FPS, east_mps * FT_PER_M)
        n.set(Prop.WIND_DOWN_FPS, down_mps * FT_PER_M)
