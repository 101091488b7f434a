"""TECS-like longitudinal control: throttle sets total energy, pitch sets the energy balance.

Specific energies (per unit mass, m^2/s^2): total E = g h + V^2/2, balance B = g h - V^2/2.
Height and airspeed errors become rate demands (first order, time constant TECS_TIME_CONST,
climb/sink limited). Throttle = trim + feed-forward of the total-energy-rate demand (scaled
by the airframe's specific excess power per unit throttle) + damping + integrator. Pitch =
trim + balance-rate demand / (g V) + damping + integrator. Underspeed (below AIRSPEED_MIN)
hands pitch to speed alone so the aircraft never trades its last airspeed for height.
Runs at the outer-loop rate; the pitch it returns is an attitude for the inner loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from vehicle.autopilot.lateral import GRAVITY_MPS2

# Specific excess power of uav25 per unit throttle near cruise: 3 kW * ~0.75 prop efficiency
# / 25 kg (docs/airframe.md).
SPECIFIC_POWER_PER_THROTTLE_WPKG = 90.0
_VDOT_MAX_MPS2 = 1.5
# Energy rates the airframe can really make (measured, docs/airframe.md): about 6.5 m/s climb
# at full throttle, about 3 m/s sink gliding at idle, both at 30 m/s. Speed changes may use
# half of them (ArduPlane's rule), so a deceleration does not outrun idle drag and balloon.
_STE_RATE_MAX_WPKG = 9.80665 * 6.0
_STE_RATE_MIN_WPKG = -9.80665 * 3.0
_VDOT_FILTER = 0.5  # first-order smoothing of the measured airspeed rate (per update)
# The speed rate the energy loops damp with: the rate of the speed over ground, plus the
# airspeed's rate less it low-passed with this time constant. A gust changes the airspeed at
# once and the speed over ground not at all; differentiating the airspeed read a tail gust as
# a deceleration, and the throttle and pitch damping accelerated the aircraft into it, so the
# ground speed followed the gusts whatever airspeed the companion asked for (in moderate
# turbulence slot errors of 10-20 m, docs/turbulence.md). The slow difference (a steady wind
# seen in a turn, where the ground speed swings and the airspeed does not) still comes from
# the airspeed. In still air the two rates are equal and nothing changes.
GUST_TAU_S = 15.0
# A ground-speed rate beyond this is no acceleration of the airframe (thrust, drag and gravity
# within the pitch limits give it about 3 m/s^2) but the kinematic airframe's ground speed
# jumping when its air mass is set moving: that step reads the airspeed's rate alone.
_GROUND_RATE_MAX_MPS2 = 4.0


@dataclass(slots=True)
class TecsConfig:
    time_const_s: float = 5.0
    climb_max_mps: float = 4.0
    sink_max_mps: float = 4.0
    thr_damp: float = 0.5
    pitch_damp: float = 0.6
    integ_gain: float = 0.1
    pitch_min_rad: float = math.radians(-15.0)
    pitch_max_rad: float = math.radians(20.0)
    thr_min: float = 0.0
    thr_max: float = 1.0
    airspeed_min_mps: float = 20.0


def _clip(value: float, lo: float, hi: float) -> float:
    return lo if value < lo else hi if value > hi else value


class Tecs:
    """Energy controller state (integrators, previous airspeed)."""

    __slots__ = (
        "_gust_rate",
        "_prev_ground",
        "_prev_v",
        "_vdot",
        "i_pitch",
        "i_thr",
        "pitch_trim_rad",
        "thr_trim",
    )

    def __init__(self, pitch_trim_rad: float, thr_trim: float) -> None:
        self.pitch_trim_rad = pitch_trim_rad
        self.thr_trim = thr_trim
        self.i_thr = 0.0
        self.i_pitch = 0.0
        self._prev_v: float | None = None
        self._prev_ground: float | None = None
        self._vdot = 0.0
        self._gust_rate = 0.0  # low-passed airspeed rate less inertial speed rate

    def reset(self) -> None:
        self.i_thr = 0.0
        self.i_pitch = 0.0
        self._prev_v = None
        self._prev_ground = None
        self._vdot = 0.0
        self._gust_rate = 0.0

    def update(
        self,
        cfg: TecsConfig,
        dt_s: float,
        h_dem_m: float,
        v_dem_mps: float,
        h_m: float,
        climb_mps: float,
        v_mps: float,
        ground_mps: float | None = None,
    ) -> tuple[float, float]:
        """(pitch attitude demand rad, throttle 0..1) for one outer-loop step. `ground_mps`:
        the 3-D speed over ground, whose rate replaces the airspeed's faster than `GUST_TAU_S`."""
        g = GRAVITY_MPS2
        if self._prev_v is not None and dt_s > 0.0:
            raw = (v_mps - self._prev_v) / dt_s
            if ground_mps is not None and self._prev_ground is not None:
                inertial = (ground_mps - self._prev_ground) / dt_s
                if abs(inertial) <= _GROUND_RATE_MAX_MPS2:
                    self._gust_rate += min(1.0, dt_s / GUST_TAU_S) * (raw - inertial - self._gust_rate)
                    raw = inertial + self._gust_rate
            self._vdot += _VDOT_FILTER * (raw - self._vdot)
        self._prev_v = v_mps
        self._prev_ground = ground_mps
        vdot = self._vdot
        v = max(v_mps, 5.0)
        tc = cfg.time_const_s
        hdot_dem = _clip((h_dem_m - h_m) / tc, -cfg.sink_max_mps, cfg.climb_max_mps)
        vdot_lo = max(-_VDOT_MAX_MPS2, 0.5 * _STE_RATE_MIN_WPKG / v)
        vdot_hi = min(_VDOT_MAX_MPS2, 0.5 * _STE_RATE_MAX_WPKG / v)
        vdot_dem = _clip(2.0 * (v_dem_mps - v_mps) / tc, vdot_lo, vdot_hi)
        # total energy -> throttle
        ste_rate_dem = g * hdot_dem + v * vdot_dem
        ste_rate_err = ste_rate_dem - (g * climb_mps + v * vdot)
        k = 1.0 / SPECIFIC_POWER_PER_THROTTLE_WPKG
        thr_unc = self.thr_trim + k * (ste_rate_dem + cfg.thr_damp * ste_rate_err) + self.i_thr
        thr = _clip(thr_unc, cfg.thr_min, cfg.thr_max)
        if (thr_unc < cfg.thr_max or ste_rate_err < 0.0) and (thr_unc > cfg.thr_min or ste_rate_err > 0.0):
            self.i_thr += cfg.integ_gain * dt_s * k * ste_rate_err * 5.0
        # energy balance -> pitch (height weight 0 when underspeed: pitch flies speed only)
        w_h = 0.0 if v_mps < cfg.airspeed_min_mps else 1.0
        seb_rate_dem = w_h * g * hdot_dem - v * vdot_dem
        seb_rate_err = seb_rate_dem - (w_h * g * climb_mps - v * vdot)
        gv = g * v
        pitch_unc = self.pitch_trim_rad + (seb_rate_dem + cfg.pitch_damp * seb_rate_err) / gv + self.i_pitch
        pitch = _clip(pitch_unc, cfg.pitch_min_rad, cfg.pitch_max_rad)
        if (pitch_unc < cfg.pitch_max_rad or seb_rate_err < 0.0) and (
            pitch_unc > cfg.pitch_min_rad or seb_rate_err > 0.0
        ):
            self.i_pitch += cfg.integ_gain * dt_s * seb_rate_err / gv * 5.0
        return pitch, thr
