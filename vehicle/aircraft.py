"""One simulated aircraft: JSBSim airframe + autopilot core, driven by a passed-in clock.

`Aircraft` implements `vehicle.model.AircraftControl`. `step(now_s)` integrates JSBSim at
`FDM_RATE_HZ` up to simulated time `now_s` and runs the autopilot's outer loops (L1/arc
guidance, TECS) every `OUTER_DIVIDER` FDM steps; the inner loops (attitude hold, yaw damper)
run inside JSBSim (systems/uav25-inner-loops.xml). Nothing here reads a clock, so the same
object runs live (wall clock) and in a lockstep runtime (simulated clock), deterministically.

Start: on the catapult at home (not integrating, `in_air` False) unless
`InitialState.airborne_alt_rel_m` is set, in which case it starts armed and flying, level and
trimmed at `speed_mps`, in GUIDED holding its heading and altitude. Launch: arm, then
`takeoff()` or `set_mode(TAKEOFF)` (or AUTO with a NAV_TAKEOFF item) re-initialises JSBSim at
the catapult exit (3 m up, TKOFF_SPD, the initial heading) and climbs out. Those command rules
live in `vehicle.autopilot.shell.AutopilotShell`, shared with the JSBSim-free stand-in
`vehicle.kinematic.KinematicAircraft`; this class owns the JSBSim physics.
"""

from __future__ import annotations

import math
from pathlib import Path

from vehicle.air import Turbulence
from vehicle.autopilot.core import SEV_INFO, SEV_WARNING, Autopilot
from vehicle.autopilot.shell import CATAPULT_EXIT_HEIGHT_M, GROUND_CONTACT_M, MOTOR_POWER_W, AutopilotShell
from vehicle.autopilot.types import NavInput
from vehicle.fdm import M_PER_FT, Fdm
from vehicle.geo import LocalFrame
from vehicle.model import FlightSample, Home, InitialState, ParamStore
from vehicle.params import Params
from vehicle.properties import Prop

OUTER_DIVIDER = 10  # outer loops at FDM_RATE_HZ / 10 = 10 Hz
_EPS_S = 1e-9


class Aircraft(AutopilotShell):
    """A JSBSim uav25 flown by the project's autopilot (see module docstring); the command
    rules are `AutopilotShell`'s."""

    def __init__(self, initial: InitialState, *, params_path: Path | None = None) -> None:
        if not (-85.0 <= initial.lat_deg <= 85.0 and -180.0 <= initial.lon_deg <= 180.0):
            raise ValueError(f"initial position ({initial.lat_deg}, {initial.lon_deg}) is out of range")
        self.initial = initial
        self.home = Home(initial.lat_deg, initial.lon_deg, initial.alt_msl_m)
        self.param_store = Params(path=params_path)
        # typed as the Protocol's ParamStore so `Aircraft` satisfies `AircraftControl` as it is
        self.params: ParamStore = self.param_store
        self.frame = LocalFrame(initial.lat_deg, initial.lon_deg)
        self.fdm = Fdm()
        self._dt_s = self.fdm.dt_s
        self._outer_dt_s = self._dt_s * OUTER_DIVIDER
        cruise = self.fdm.start(
            initial.lat_deg,
            initial.lon_deg,
            initial.alt_msl_m + 100.0,
            initial.alt_msl_m,
            initial.heading_deg,
            self.params.get("AIRSPEED_CRUISE"),
        )
        self.trim = cruise
        self.ap = Autopilot(
            self.param_store,
            initial.alt_msl_m,
            self.frame.to_local,
            math.radians(cruise.pitch_deg),
            cruise.throttle,
        )
        self._armed = False
        self._flying = False  # JSBSim integrating
        self._t0_s = 0.0  # simulated time of FDM step 0
        self._k = 0  # FDM steps since _t0_s
        self._time_s = 0.0
        self._energy_j = 0.0
        self._ground_latlon = (initial.lat_deg, initial.lon_deg)  # on the catapult, or where it came down
        self._nav = NavInput()
        n = self.fdm.nodes
        self._n_lat = n.node(Prop.LAT_DEG)
        self._n_lon = n.node(Prop.LON_DEG)
        self._n_alt = n.node(Prop.ALT_MSL_FT)
        self._n_vn = n.node(Prop.V_NORTH_FPS)
        self._n_ve = n.node(Prop.V_EAST_FPS)
        self._n_vd = n.node(Prop.V_DOWN_FPS)
        self._n_vt = n.node(Prop.VT_FPS)
        self._n_hold = n.node(Prop.AP_ATTITUDE_HOLD)
        self._n_roll = n.node(Prop.AP_ROLL_CMD_RAD)
        self._n_pitch = n.node(Prop.AP_PITCH_CMD_RAD)
        self._n_thr = n.node(Prop.THROTTLE_CMD)
        self._n_trig = n.node(Prop.AP_INTEGRATOR_TRIGGER)
        self._attitude_getters = tuple(
            n.node(p).get_double_value
            for p in (
                Prop.PHI_RAD,
                Prop.THETA_RAD,
                Prop.PSI_RAD,
                Prop.P_RADPS,
                Prop.Q_RADPS,
                Prop.R_RADPS,
                Prop.THROTTLE_POS,
            )
        )
        if initial.airborne_alt_rel_m is not None:
            self._start_airborne(initial)

    # ------------------------------------------------------------------ lifecycle
    def _start_airborne(self, initial: InitialState) -> None:
        trim = self.fdm.start(
            initial.lat_deg,
            initial.lon_deg,
            initial.alt_msl_m + float(initial.airborne_alt_rel_m or 0.0),
            initial.alt_msl_m,
            initial.heading_deg,
            initial.speed_mps,
        )
        self._begin_flight(trim.throttle)
        self._settle_airborne(initial.speed_mps)

    def _begin_flight(self, throttle: float) -> None:
        self._flying = True
        self._t0_s = self._time_s
        self._k = 0
        self.ap.tecs.reset()
        self._n_trig.set_double_value(-1.0)  # reset the attitude integrators
        self._n_thr.set_double_value(throttle)
        self.ap.demands.throttle = throttle

    def _launch(self, alt_rel_m: float, auto_after: bool) -> None:
        i = self.initial
        self.fdm.start(
            i.lat_deg,
            i.lon_deg,
            i.alt_msl_m + CATAPULT_EXIT_HEIGHT_M,
            i.alt_msl_m,
            i.heading_deg,
            self.params.get("TKOFF_SPD"),
        )
        self._begin_flight(self.params.get("THR_MAX"))
        self.ap.begin_takeoff(self._read_nav(), alt_rel_m, auto_after)
        self.ap.say("Catapult launch")

    def set_wind_ned(self, north_mps: float, east_mps: float, down_mps: float) -> None:
        """Steady wind (where the air goes, m/s NED), through JSBSim's atmosphere."""
        for v in (north_mps, east_mps, down_mps):
            if not math.isfinite(v) or abs(v) > 40.0:
                raise ValueError(f"wind component {v} m/s is not plausible")
        self.fdm.set_wind_ned(north_mps, east_mps, down_mps)

    def set_turbulence(self, turbulence: Turbulence) -> None:
        """JSBSim turbulence (vehicle/air.py) from now on, through later starts too."""
        self.fdm.set_turbulence(turbulence)

    # ------------------------------------------------------------------ stepping
    def step(self, now_s: float) -> None:
        """Advance physics and autopilot to simulated time `now_s` (never backwards)."""
        if not self._flying:
            if now_s > self._time_s:
                self._time_s = now_s
            return
        dt = self._dt_s
        steps = int((now_s - self._t0_s) / dt + _EPS_S) - self._k
        if steps <= 0:
            return
        run = self.fdm.run
        k = self._k
        for _ in range(steps):
            if k % OUTER_DIVIDER == 0:
                self._outer()
                if not self._flying:
                    break
            run()
            k += 1
        self._k = k
        self._time_s = self._t0_s + k * dt

    def _read_nav(self) -> NavInput:
        nav = self._nav
        nav.x_m, nav.y_m = self.frame.to_local(self._n_lat.get_double_value(), self._n_lon.get_double_value())
        nav.alt_rel_m = self._n_alt.get_double_value() * M_PER_FT - self.home.alt_msl_m
        nav.vn_mps = self._n_vn.get_double_value() * M_PER_FT
        nav.ve_mps = self._n_ve.get_double_value() * M_PER_FT
        nav.climb_mps = -self._n_vd.get_double_value() * M_PER_FT
        nav.airspeed_mps = self._n_vt.get_double_value() * M_PER_FT
        return nav

    def _outer(self) -> None:
        nav = self._read_nav()
        if nav.alt_rel_m < GROUND_CONTACT_M:
            self._ground_latlon = (self._n_lat.get_double_value(), self._n_lon.get_double_value())
            self._flying = False
            self._armed = False
            self.ap.say("Ground contact: flight ended", SEV_WARNING)
            return
        d = self.ap.update(nav, self._outer_dt_s)
        self._n_hold.set_double_value(1.0 if d.attitude_hold else 0.0)
        self._n_trig.set_double_value(0.0 if d.attitude_hold else -1.0)
        self._n_roll.set_double_value(d.roll_rad)
        self._n_pitch.set_double_value(d.pitch_rad)
        throttle = self._motor_throttle(d.throttle)
        self._n_thr.set_double_value(throttle)
        self._energy_j += throttle * MOTOR_POWER_W * self._outer_dt_s

    # ------------------------------------------------------------------ telemetry
    def _flight_sample(self) -> FlightSample:
        nav = self._read_nav()
        phi, theta, psi, p, q, r, throttle = (get() for get in self._attitude_getters)
        return FlightSample(
            self._n_lat.get_double_value(),
            self._n_lon.get_double_value(),
            nav.x_m,
            nav.y_m,
            nav.alt_rel_m,
            nav.vn_mps,
            nav.ve_mps,
            nav.climb_mps,
            nav.airspeed_mps,
            phi,
            theta,
            psi,
            (p, q, r),
            throttle,
        )


__all__ = ["SEV_INFO", "Aircraft"]
