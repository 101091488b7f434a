"""A fast, JSBSim-free stand-in for `vehicle.aircraft.Aircraft`: the same autopilot on a point mass.

`KinematicAircraft` implements `vehicle.model.AircraftControl` with exactly `Aircraft`'s command
and mode rules (both inherit `vehicle.autopilot.shell.AutopilotShell`) and the project's own
guidance (`vehicle.autopilot.core.Autopilot`: L1 lines, tangent-arc corners, circles, TECS,
missions). Only the physics is replaced, so many aircraft can fly for minutes in seconds of CPU
(tests of companion agents on an in-memory bus). Nothing here reads a clock: `step(now_s)`
advances whole steps of `1 / step_hz` from the launch, deterministically, and `state()` is the
state at the last whole step.

Rate: the autopilot's outer loop costs about 6 us a call, so at Aircraft's 10 Hz it alone would
cap the gain near 10x; the default `STEP_HZ` of 2 runs guidance and physics together every 0.5 s
(exact first-order lags, so large steps stay stable). Measured on a waypoint square (2 km legs,
R 300 m, 30 m/s): cross-track RMS 0.4 m, max 1.8 m (Aircraft: 0.3 / 0.7 m), altitude within
0.1 m, GUIDED circles at 200.0 m; pass `step_hz=10` for Aircraft's outer-loop rate.

The point mass (`PointMass`) takes the autopilot's demands as the JSBSim inner loops would:
bank and pitch attitude through first-order lags (time constants measured on the uav25's inner
loops), throttle through a motor lag. Turns are coordinated (heading rate g tan(bank) / V).
Longitudinally it is an energy model of the uav25 (docs/airframe.md): lift holds the weight at
the angle of attack CL = 0.25 + 5.2 alpha, so the flight path is pitch minus alpha; thrust
power = throttle x 3 kW x propeller efficiency; drag from CD = 0.030 + 0.0398 CL^2. That gives
its trim (1.1 deg, throttle 0.31 at 30 m/s), climb (6.7 m/s at full throttle) and idle glide
(3 m/s sink), which is what TECS is tuned for. Airspeed is a state and wind adds to it.

Unlike Aircraft: time advances in whole steps (0.5 s by default: `state().time_s` trails `now_s`
by up to that, and a command acts at the next step); a change of wind moves the ground velocity
at once (JSBSim moves the airspeed); no sideslip, no spiral mode (MANUAL keeps the bank it had,
where the uav25 rolls off into a spiral dive); no `fdm` or `trim` attributes; an airborne speed
outside 18..40 m/s is a ValueError (Aircraft: FdmError).
"""

from __future__ import annotations

import math
from pathlib import Path

from vehicle.air import Turbulence
from vehicle.autopilot.core import SEV_WARNING, Autopilot
from vehicle.autopilot.lateral import GRAVITY_MPS2
from vehicle.autopilot.shell import CATAPULT_EXIT_HEIGHT_M, GROUND_CONTACT_M, MOTOR_POWER_W, AutopilotShell
from vehicle.autopilot.types import Demands, NavInput
from vehicle.geo import LocalFrame
from vehicle.model import FlightSample, Home, InitialState, ParamStore
from vehicle.params import Params

STEP_HZ = 2.0  # physics and outer loops together (Aircraft: 10 Hz outer loops), see the docstring
_EPS_S = 1e-9
_G = GRAVITY_MPS2
# uav25 (docs/airframe.md)
MASS_KG = 25.0
WING_AREA_M2 = 1.30
CL0 = 0.25
CL_ALPHA_PER_RAD = 5.2
CL_MAX = 1.33
CD0 = 0.030
CD_INDUCED = 0.0398  # times CL^2
TRIM_SPEED_RANGE_MPS = (18.0, 40.0)  # where Aircraft's JSBSim trim converges
AIRSPEED_LIMITS_MPS = (8.0, 50.0)  # numerical guard rails, far outside the flight envelope
# Step responses of the JSBSim inner loops at 30 m/s: 63 % of a 30 deg bank command in 0.36 s,
# of a 5 deg pitch step in 0.44 s (each with about 0.05 s of dead time, not modelled).
ROLL_TAU_S = 0.36
PITCH_TAU_S = 0.44
THROTTLE_TAU_S = 0.2  # motor and propeller spin-up (assumed, not measured)


def air_density_kgpm3(alt_msl_m: float) -> float:
    """ISA troposphere density."""
    return 1.225 * max(1.0 - 2.25577e-5 * alt_msl_m, 0.05) ** 4.25588


def prop_efficiency(airspeed_mps: float) -> float:
    """Thrust power / shaft power of the 20x10 propeller, fitted to the JSBSim trim table."""
    return min(max(0.81 - 0.002 * (airspeed_mps - 20.0), 0.5), 0.85)


def level_trim(airspeed_mps: float, alt_msl_m: float) -> tuple[float, float]:
    """(pitch rad, throttle) of level, wings-level flight: alpha, and the power drag needs."""
    q_s = 0.5 * air_density_kgpm3(alt_msl_m) * airspeed_mps * airspeed_mps * WING_AREA_M2
    cl = MASS_KG * _G / q_s
    power_w = q_s * (CD0 + CD_INDUCED * cl * cl) * airspeed_mps
    return (cl - CL0) / CL_ALPHA_PER_RAD, power_w / (MOTOR_POWER_W * prop_efficiency(airspeed_mps))


class PointMass:
    """Position, heading, airspeed and altitude of the uav25 as a point mass (see module docstring).

    Angles in radians; heading is the nose's (the air velocity's), compass (0 = north).
    """

    __slots__ = (
        "_k_pitch",
        "_k_roll",
        "_k_thr",
        "alt_home_msl_m",
        "alt_rel_m",
        "climb_mps",
        "dt_s",
        "euler_rates_radps",
        "gamma_rad",
        "heading_rad",
        "pitch_rad",
        "roll_rad",
        "throttle",
        "ve_mps",
        "vn_mps",
        "vt_mps",
        "wind_ned_mps",
        "x_m",
        "y_m",
    )

    def __init__(self, dt_s: float, alt_home_msl_m: float) -> None:
        self.dt_s = dt_s
        self._k_roll = 1.0 - math.exp(-dt_s / ROLL_TAU_S)  # exact first-order lag over one step
        self._k_pitch = 1.0 - math.exp(-dt_s / PITCH_TAU_S)
        self._k_thr = 1.0 - math.exp(-dt_s / THROTTLE_TAU_S)
        self.alt_home_msl_m = alt_home_msl_m
        self.wind_ned_mps = (0.0, 0.0, 0.0)
        self.place(0.0, 0.0, 0.0, 0.0, 20.0, 0.0)

    def place(
        self, x_m: float, y_m: float, alt_rel_m: float, heading_rad: float, vt_mps: float, throttle: float
    ) -> None:
        """Level and wings level at a point, trimmed in pitch at `vt_mps`, with `throttle`."""
        self.x_m, self.y_m, self.alt_rel_m = x_m, y_m, alt_rel_m
        self.heading_rad, self.vt_mps, self.throttle = heading_rad, vt_mps, throttle
        self.roll_rad = self.gamma_rad = 0.0
        self.pitch_rad = level_trim(vt_mps, alt_rel_m + self.alt_home_msl_m)[0]
        self.euler_rates_radps = (0.0, 0.0, 0.0)
        self.refresh_velocities()

    def refresh_velocities(self) -> None:
        """Ground velocity and climb from airspeed, heading, flight path and wind (after a change)."""
        wn, we, wd = self.wind_ned_mps
        vh = self.vt_mps * math.cos(self.gamma_rad)
        self.ve_mps = vh * math.sin(self.heading_rad) + we
        self.vn_mps = vh * math.cos(self.heading_rad) + wn
        self.climb_mps = self.vt_mps * math.sin(self.gamma_rad) - wd

    def advance(self, roll_cmd_rad: float, pitch_cmd_rad: float, throttle_cmd: float) -> None:
        """Integrate one step under constant attitude and throttle commands."""
        dt = self.dt_s
        phi0, theta0, v0, psi0 = self.roll_rad, self.pitch_rad, self.vt_mps, self.heading_rad
        phi = phi0 + (roll_cmd_rad - phi0) * self._k_roll
        theta = theta0 + (pitch_cmd_rad - theta0) * self._k_pitch
        self.throttle += (throttle_cmd - self.throttle) * self._k_thr
        phi_m = 0.5 * (phi0 + phi)
        cos_phi = math.cos(phi_m)
        q_s = 0.5 * air_density_kgpm3(self.alt_rel_m + self.alt_home_msl_m) * v0 * v0 * WING_AREA_M2
        cl_req = MASS_KG * _G / (q_s * cos_phi)
        cl = cl_req if cl_req < CL_MAX else CL_MAX
        gamma = theta - (cl - CL0) / CL_ALPHA_PER_RAD * cos_phi
        if cl < cl_req:  # stalled: the wing cannot hold the flight path, it sinks away
            gamma = min(gamma, self.gamma_rad - _G * (1.0 - cl / cl_req) / v0 * dt)
        self.gamma_rad = gamma
        thrust_n = self.throttle * MOTOR_POWER_W * prop_efficiency(v0) / v0
        sin_gamma = math.sin(gamma)
        vdot = (thrust_n - q_s * (CD0 + CD_INDUCED * cl * cl)) / MASS_KG - _G * sin_gamma
        lo, hi = AIRSPEED_LIMITS_MPS
        v1 = min(max(v0 + vdot * dt, lo), hi)
        psi_rate = _G * math.tan(phi_m) / v0
        psi1 = psi0 + psi_rate * dt
        # position from the step's mean velocity; the velocity kept is the one at its end (what
        # guidance and telemetry see: a mean one would lag the turn and tighten every circle)
        wn, we, wd = self.wind_ned_mps
        cos_gamma = math.cos(gamma)
        vh_m = 0.5 * (v0 + v1) * cos_gamma
        psi_m = 0.5 * (psi0 + psi1)
        self.x_m += (vh_m * math.sin(psi_m) + we) * dt
        self.y_m += (vh_m * math.cos(psi_m) + wn) * dt
        self.alt_rel_m += (0.5 * (v0 + v1) * sin_gamma - wd) * dt
        vh = v1 * cos_gamma
        self.ve_mps = vh * math.sin(psi1) + we
        self.vn_mps = vh * math.cos(psi1) + wn
        self.climb_mps = v1 * sin_gamma - wd
        self.vt_mps = v1
        self.heading_rad = psi1 % (2.0 * math.pi)
        self.roll_rad, self.pitch_rad = phi, theta
        self.euler_rates_radps = ((phi - phi0) / dt, (theta - theta0) / dt, psi_rate)

    def body_rates_radps(self) -> tuple[float, float, float]:
        """(p, q, r) of the last step's Euler-angle rates (for ATTITUDE; computed on request)."""
        phi_dot, theta_dot, psi_dot = self.euler_rates_radps
        s_phi, c_phi = math.sin(self.roll_rad), math.cos(self.roll_rad)
        s_theta, c_theta = math.sin(self.pitch_rad), math.cos(self.pitch_rad)
        return (
            phi_dot - psi_dot * s_theta,
            theta_dot * c_phi + psi_dot * s_phi * c_theta,
            psi_dot * c_phi * c_theta - theta_dot * s_phi,
        )


class KinematicAircraft(AutopilotShell):
    """`Aircraft`'s autopilot, modes and telemetry on a `PointMass` (see module docstring)."""

    def __init__(
        self, initial: InitialState, *, params_path: Path | None = None, step_hz: float = STEP_HZ
    ) -> None:
        if not (-85.0 <= initial.lat_deg <= 85.0 and -180.0 <= initial.lon_deg <= 180.0):
            raise ValueError(f"initial position ({initial.lat_deg}, {initial.lon_deg}) is out of range")
        if not (math.isfinite(step_hz) and 1.0 <= step_hz <= 1000.0):
            raise ValueError(f"step rate {step_hz} Hz outside [1, 1000]")
        self.initial = initial
        self.home = Home(initial.lat_deg, initial.lon_deg, initial.alt_msl_m)
        self.param_store = Params(path=params_path)
        self.params: ParamStore = self.param_store
        self.frame = LocalFrame(initial.lat_deg, initial.lon_deg)
        self._dt_s = 1.0 / step_hz
        self.body = PointMass(self._dt_s, initial.alt_msl_m)
        # the autopilot's trim, as Aircraft's: level at cruise, 100 m above home
        pitch_rad, throttle = level_trim(self.params.get("AIRSPEED_CRUISE"), initial.alt_msl_m + 100.0)
        self.ap = Autopilot(self.param_store, initial.alt_msl_m, self.frame.to_local, pitch_rad, throttle)
        self._armed = False
        self._flying = False
        self._t0_s = 0.0  # simulated time of step 0
        self._k = 0  # steps since _t0_s
        self._time_s = 0.0
        self._energy_j = 0.0
        self._ground_latlon = (initial.lat_deg, initial.lon_deg)
        self._nav = NavInput()
        self._no_step_before_s = -math.inf  # step() returns at once before this simulated time
        if initial.airborne_alt_rel_m is not None:
            self._start_airborne(initial)

    # ------------------------------------------------------------------ lifecycle
    def _start_airborne(self, initial: InitialState) -> None:
        lo, hi = TRIM_SPEED_RANGE_MPS
        if not lo <= initial.speed_mps <= hi:
            raise ValueError(
                f"cannot trim at {initial.speed_mps} m/s (the trim range of the airframe is 18..40 m/s)"
            )
        alt_rel_m = float(initial.airborne_alt_rel_m or 0.0)
        throttle = level_trim(initial.speed_mps, initial.alt_msl_m + alt_rel_m)[1]
        self.body.place(0.0, 0.0, alt_rel_m, math.radians(initial.heading_deg), initial.speed_mps, throttle)
        self._begin_flight(throttle)
        self._settle_airborne(initial.speed_mps)

    def _begin_flight(self, throttle: float) -> None:
        self._flying = True
        self._t0_s = self._time_s
        self._k = 0
        self._no_step_before_s = self._time_s + self._dt_s - 1e-6
        self.ap.tecs.reset()
        self.ap.demands.throttle = throttle

    def _launch(self, alt_rel_m: float, auto_after: bool) -> None:
        throttle = self.params.get("THR_MAX")
        heading_rad = math.radians(self.initial.heading_deg)
        self.body.place(0.0, 0.0, CATAPULT_EXIT_HEIGHT_M, heading_rad, self.params.get("TKOFF_SPD"), throttle)
        self._begin_flight(throttle)
        self.ap.begin_takeoff(self._read_nav(), alt_rel_m, auto_after)
        self.ap.say("Catapult launch")

    def set_wind_ned(self, north_mps: float, east_mps: float, down_mps: float) -> None:
        """Steady wind (where the air goes, m/s NED): it moves the air mass the aircraft flies in."""
        for v in (north_mps, east_mps, down_mps):
            if not math.isfinite(v) or abs(v) > 40.0:
                raise ValueError(f"wind component {v} m/s is not plausible")
        b = self.body
        b.wind_ned_mps = (float(north_mps), float(east_mps), float(down_mps))
        b.refresh_velocities()

    def set_turbulence(self, turbulence: Turbulence) -> None:
        """The point mass has no gusts: a run that asks for turbulence needs the JSBSim airframe."""
        raise ValueError("turbulence needs the JSBSim airframe; the kinematic one flies steady wind only")

    # ------------------------------------------------------------------ stepping
    def step(self, now_s: float) -> None:
        """Advance physics and autopilot to simulated time `now_s` (never backwards)."""
        if now_s < self._no_step_before_s:  # most calls of a fast clock: no whole step is due
            return
        if not self._flying:
            if now_s > self._time_s:
                self._time_s = now_s
            return
        steps = int((now_s - self._t0_s) / self._dt_s + _EPS_S) - self._k
        for _ in range(steps):
            self._one_step()
            if not self._flying:
                break
            self._k += 1
        self._time_s = self._t0_s + self._k * self._dt_s
        # a little early, so the exact count above still decides at every boundary
        self._no_step_before_s = self._time_s + self._dt_s - 1e-6 if self._flying else -math.inf

    def _read_nav(self) -> NavInput:
        b, nav = self.body, self._nav
        nav.x_m, nav.y_m, nav.alt_rel_m = b.x_m, b.y_m, b.alt_rel_m
        nav.ve_mps, nav.vn_mps, nav.climb_mps, nav.airspeed_mps = b.ve_mps, b.vn_mps, b.climb_mps, b.vt_mps
        return nav

    def _one_step(self) -> None:
        """The outer loop on the current state, then the physics for one step under its demands."""
        b = self.body
        nav = self._read_nav()
        if nav.alt_rel_m < GROUND_CONTACT_M:
            self._ground_latlon = self.frame.to_geodetic(b.x_m, b.y_m)
            self._flying = False
            self._armed = False
            self.ap.say("Ground contact: flight ended", SEV_WARNING)
            return
        d: Demands = self.ap.update(nav, self._dt_s)
        throttle = self._motor_throttle(d.throttle)
        self._energy_j += throttle * MOTOR_POWER_W * self._dt_s
        if d.attitude_hold:
            b.advance(d.roll_rad, d.pitch_rad, throttle)
        else:  # MANUAL: neutral surfaces keep the bank, the pitch trim brings alpha back to trim
            b.advance(b.roll_rad, b.gamma_rad + self.ap.pitch_trim_rad * math.cos(b.roll_rad), throttle)

    # ------------------------------------------------------------------ telemetry
    def _flight_sample(self) -> FlightSample:
        b = self.body
        lat, lon = self.frame.to_geodetic(b.x_m, b.y_m)
        return FlightSample(
            lat,
            lon,
            b.x_m,
            b.y_m,
            b.alt_rel_m,
            b.vn_mps,
            b.ve_mps,
            b.climb_mps,
            b.vt_mps,
            b.roll_rad,
            b.pitch_rad,
            b.heading_rad,
            b.body_rates_radps(),
            b.throttle,
        )


__all__ = ["STEP_HZ", "KinematicAircraft", "PointMass", "level_trim"]
