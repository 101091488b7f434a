"""The autopilot core: flight modes, mission execution, guidance and energy control.

A pure state machine. The shell (`vehicle.aircraft.Aircraft`) calls `update(nav, dt_s)` at
the outer-loop rate with the measured state and applies the returned `Demands` to the
JSBSim inner loops; commands (mode, goto, mission...) are methods that answer a
`CommandResult`. No clock reads, no I/O: time is whatever the shell says it is.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence

from vehicle.autopilot import lateral
from vehicle.autopilot import mission as ms
from vehicle.autopilot.path import Corner, Leg, make_corner
from vehicle.autopilot.tecs import Tecs
from vehicle.autopilot.types import Demands, Loiter, NavInput, Tuning
from vehicle.model import CommandResult, Event, MissionItem, MissionItemReached, Mode, NavStatus, StatusText
from vehicle.params import Params

SEV_WARNING, SEV_NOTICE, SEV_INFO = 4, 5, 6  # MAV_SEVERITY values
_DEG = math.pi / 180.0
# Airborne start / CRUISE: a straight line this far ahead on the current course.
_HOLD_LINE_M = 100_000.0
_TAKEOFF_DONE_MARGIN_M = 5.0
# The climb-out's pitch floor near the ground. 5 deg left the catapult exit (3 m up, 22 m/s) to
# a down gust: in moderate JSBSim turbulence 8 of 600 seeded launches hit the ground; with
# 10 deg below 20 m none did, the 1st percentile of the lowest height went from 0.7 m to 1.7 m
# and the climb to 25 m from 8.3 s to 7.5 s (tests/test_takeoff_turbulence.py). It is TECS's
# own pitch limit while it holds, so its integrator does not wind down under the floor (and the
# aircraft sink when the floor goes); from 20 m up the old 5 deg floor (the swarm's climb-out
# ends at 25 m).
_TAKEOFF_PITCH_MIN_RAD = math.radians(10.0)
_TAKEOFF_STEEP_BELOW_M = 20.0
_TAKEOFF_LEVEL_PITCH_MIN_RAD = math.radians(5.0)
# Ground track turning slower than this counts as straight (gusts sway it by about 0.5 deg/s in
# moderate turbulence; a corner arc turns it by 5.7 deg/s).
_STRAIGHT_TRACK_RATE_RADPS = math.radians(2.0)


class Autopilot:
    """Modes, mission sequencing, L1/arc guidance and TECS for one aircraft."""

    def __init__(
        self,
        params: Params,
        home_alt_msl_m: float,
        to_local: Callable[[float, float], tuple[float, float]],
        pitch_trim_rad: float,
        thr_trim: float,
    ) -> None:
        self.params = params
        self.home_alt_msl_m = home_alt_msl_m
        self._to_local = to_local  # (lat, lon) -> (x east m, y north m)
        self.mode = Mode.MANUAL
        self.mission = ms.Mission()
        self.tecs = Tecs(pitch_trim_rad, thr_trim)
        self.thr_trim = thr_trim
        self.pitch_trim_rad = pitch_trim_rad
        self.speed_dem_mps = params.get("AIRSPEED_CRUISE")
        self.alt_dem_m = 0.0
        self.leg: Leg | None = None
        self.loiter: Loiter | None = None
        self.nav = NavStatus()
        self.demands = Demands()
        self.events: list[Event] = []
        self._corner: Corner | None = None  # corner of the current AUTO leg's end
        self._accept_m = 0.0
        self._target_xy = (0.0, 0.0)
        self._tuning = Tuning()
        self._auto_after_takeoff = False
        self._takeoff_alt_m = 0.0
        self._mission_done = False
        self._leading_do_pending = False
        self._last = NavInput()
        self._last_track_rad: float | None = None  # ground track at the last outer step

    # ------------------------------------------------------------------ commands
    def say(self, text: str, severity: int = SEV_INFO) -> None:
        self.events.append(StatusText(severity, text))

    def set_mode(self, mode: Mode, nav: NavInput) -> CommandResult:
        if mode == Mode.AUTO and not self.mission.flyable:
            return CommandResult.denied("AUTO needs a mission with at least one NAV item")
        self._last = nav
        restart = self._mission_done  # AUTO after a completed mission flies it again from the start
        self.mode = mode
        self.leg = None
        self.loiter = None
        self._mission_done = False
        if mode in (Mode.LOITER, Mode.CIRCLE, Mode.GUIDED):
            self._loiter_here(nav)
        elif mode == Mode.RTL:
            self._circle_point(0.0, 0.0, self.params.get("RTL_ALTITUDE"))
        elif mode == Mode.CRUISE:
            self._hold_course(nav)
        elif mode == Mode.AUTO:
            if restart or self.mission.current < 1:
                self.mission.load(self.mission.items)  # fresh DO_JUMP counters
                self.mission.current = self.mission.peek_nav(0) or 0
                self._leading_do_pending = True
            self.apply_leading_do()
            self._start_item(nav, None)
        elif mode == Mode.TAKEOFF:
            self._begin_takeoff(nav, self.params.get("TKOFF_ALT"), auto_after=False)
        self.say(f"Mode {mode.name}")
        return CommandResult.ok()

    def hold_on_layer(self, mode: Mode, nav: NavInput, alt_rel_m: float, radius_m: float) -> CommandResult:
        """RTL (circle home) or LOITER (circle through here), clockwise, at `alt_rel_m` above home
        on a circle of `radius_m` instead of RTL_ALTITUDE / the entry altitude and LOITER_RADIUS."""
        if mode not in (Mode.RTL, Mode.LOITER):
            return CommandResult.denied(f"hold on layer: {mode.name} is not RTL or LOITER")
        self.set_mode(mode, nav)
        if mode == Mode.RTL:
            self._circle_point(0.0, 0.0, alt_rel_m, radius_m=radius_m)
        else:
            self._loiter_here(nav, alt_rel_m, radius_m)
        return CommandResult.ok()

    def hold_heading(self, nav: NavInput, mode: Mode = Mode.GUIDED) -> None:
        """Fly the current course at the current altitude (airborne start)."""
        self.mode = mode
        self.loiter = None
        self._hold_course(nav)

    def begin_takeoff(self, nav: NavInput, alt_rel_m: float, auto_after: bool) -> None:
        self.mode = Mode.TAKEOFF
        self._begin_takeoff(nav, alt_rel_m, auto_after)

    def goto(self, x_m: float, y_m: float, alt_rel_m: float, nav: NavInput) -> CommandResult:
        self.mode = Mode.GUIDED
        self._circle_point(x_m, y_m, alt_rel_m)
        return CommandResult.ok()

    def set_airspeed(self, airspeed_mps: float) -> CommandResult:
        lo, hi = self.params.get("AIRSPEED_MIN"), self.params.get("AIRSPEED_MAX")
        if not lo <= airspeed_mps <= hi:
            return CommandResult.denied(f"airspeed {airspeed_mps:g} m/s outside [{lo:g}, {hi:g}]")
        self.speed_dem_mps = airspeed_mps
        return CommandResult.ok()

    def set_mission(self, items: Sequence[MissionItem], nav: NavInput) -> CommandResult:
        reason = ms.validate(items)
        if reason:
            return CommandResult.denied(reason)
        self.mission.load(items)
        self.mission.current = (self.mission.peek_nav(0) or 0) if len(items) > 1 else 0
        self._leading_do_pending = True
        self._mission_done = False
        if self.mode == Mode.AUTO:
            if not self.mission.flyable:
                self._loiter_here(nav)
            else:
                self.apply_leading_do()
                self._start_item(nav, None)
        return CommandResult.ok()

    def apply_leading_do(self) -> None:
        """DO items before the first NAV item take effect when the mission starts."""
        if self._leading_do_pending:
            self._leading_do_pending = False
            for item in self.mission.items[1 : self.mission.current]:
                self._apply_do(item)

    def set_mission_current(self, seq: int, nav: NavInput) -> CommandResult:
        if not 1 <= seq < len(self.mission.items):
            return CommandResult.denied(f"no mission item {seq}")
        nxt = self.mission.first_nav(seq, self._apply_do)
        if nxt is None:
            return CommandResult.denied(f"no NAV item at or after {seq}")
        self.mission.current = nxt
        if self.mode == Mode.AUTO:
            self._mission_done = False
            self._start_item(nav, None)
        return CommandResult.ok()

    # ------------------------------------------------------------------ mode set-up
    def _loiter_here(
        self, nav: NavInput, alt_rel_m: float | None = None, radius_m: float | None = None
    ) -> None:
        """Circle (clockwise, LOITER_RADIUS unless given) through where we are, tangent to the track:
        entered without any swing-out, unlike a circle centred on the aircraft."""
        radius = self.params.get("LOITER_RADIUS") if radius_m is None else radius_m
        vg = math.hypot(nav.ve_mps, nav.vn_mps)
        rx, ry = (nav.vn_mps / vg, -nav.ve_mps / vg) if vg > 1.0 else (0.0, -1.0)
        alt = nav.alt_rel_m if alt_rel_m is None else alt_rel_m
        self._circle_point(nav.x_m + rx * radius, nav.y_m + ry * radius, alt, radius_m=radius)

    def _circle_point(
        self,
        x_m: float,
        y_m: float,
        alt_rel_m: float,
        loiter: Loiter | None = None,
        radius_m: float | None = None,
    ) -> None:
        """Circle a point (captured from wherever we are): GUIDED, RTL, loiter items."""
        self.leg = None
        self.alt_dem_m = alt_rel_m
        radius = self.params.get("LOITER_RADIUS") if radius_m is None else radius_m
        self.loiter = loiter or Loiter(x_m, y_m, radius, True, alt_rel_m)
        self._target_xy = (x_m, y_m)

    def _hold_course(self, nav: NavInput) -> None:
        vg = math.hypot(nav.ve_mps, nav.vn_mps)
        ux, uy = (nav.ve_mps / vg, nav.vn_mps / vg) if vg > 1.0 else (1.0, 0.0)
        tx, ty = nav.x_m + ux * _HOLD_LINE_M, nav.y_m + uy * _HOLD_LINE_M
        self.leg = Leg(nav.x_m, nav.y_m, tx, ty, None, None)
        self._target_xy = (tx, ty)
        self.alt_dem_m = nav.alt_rel_m

    def _begin_takeoff(self, nav: NavInput, alt_rel_m: float, auto_after: bool) -> None:
        self._hold_course(nav)
        self._takeoff_alt_m = alt_rel_m
        self.alt_dem_m = alt_rel_m
        self._auto_after_takeoff = auto_after
        self.say(f"Takeoff to {alt_rel_m:.0f} m")

    def _apply_do(self, item: MissionItem) -> None:
        if item.command == ms.DO_CHANGE_SPEED and item.param2 > 0.0:
            lo, hi = self.params.get("AIRSPEED_MIN"), self.params.get("AIRSPEED_MAX")
            self.speed_dem_mps = min(max(item.param2, lo), hi)
            self.say(f"Airspeed demand {self.speed_dem_mps:.1f} m/s")

    def _item_xy(self, item: MissionItem) -> tuple[float, float]:
        return self._to_local(item.lat_deg, item.lon_deg)

    def _start_item(
        self, nav: NavInput, entry: Corner | None, from_xy: tuple[float, float] | None = None
    ) -> None:
        """Set up guidance for the current mission item, from `from_xy` (else where we are)."""
        self.leg = None
        self.loiter = None
        self._corner = None
        idx = self.mission.current
        item = self.mission.items[idx]
        ax, ay = from_xy if from_xy is not None else (nav.x_m, nav.y_m)
        cmd = item.command
        if cmd == ms.NAV_TAKEOFF:
            self._begin_takeoff(nav, ms.alt_rel_m(item, self.home_alt_msl_m), auto_after=True)
            self.mode = Mode.AUTO
            return
        if cmd == ms.NAV_RETURN_TO_LAUNCH:
            self._circle_point(0.0, 0.0, self.params.get("RTL_ALTITUDE"))
            return
        wx, wy = self._item_xy(item)
        if cmd != ms.NAV_WAYPOINT:  # loiter items
            lo = self._loiter_for(item, wx, wy)
            self._circle_point(wx, wy, lo.alt_rel_m, lo)
            return
        self._target_xy = (wx, wy)
        self.alt_dem_m = ms.alt_rel_m(item, self.home_alt_msl_m)
        exit_corner = None
        if cmd == ms.NAV_WAYPOINT:
            nxt = self.mission.peek_nav(idx)
            if from_xy is None and nxt is not None and self._just_passed(nav, wx, wy):
                # a route whose first point is where we were when it was planned: that point is
                # behind us now, so fly the route's first leg from it instead of turning back
                self._advance(nav)
                return
            if nxt is not None and self.mission.items[nxt].command == ms.NAV_WAYPOINT:
                nx, ny = self._item_xy(self.mission.items[nxt])
                free = math.hypot(wx - ax, wy - ay) - (entry.tangent_m if entry is not None else 0.0)
                exit_corner = make_corner(ax, ay, wx, wy, nx, ny, self.params.get("TURN_RADIUS"), free)
        self._corner = exit_corner
        # NAV_WAYPOINT param2: acceptance radius (0 or not a number: WP_RADIUS)
        self._accept_m = item.param2 if math.isfinite(item.param2) and item.param2 > 0.0 else 0.0
        self.leg = Leg(ax, ay, wx, wy, entry, exit_corner)

    def _just_passed(self, nav: NavInput, wx: float, wy: float) -> bool:
        dx, dy = wx - nav.x_m, wy - nav.y_m
        near = math.hypot(dx, dy) < max(self.params.get("WP_RADIUS"), self.params.get("TURN_RADIUS"))
        return near and dx * nav.ve_mps + dy * nav.vn_mps <= 0.0

    def _loiter_for(self, item: MissionItem, wx: float, wy: float) -> Loiter:
        use_param = math.isfinite(item.param3) and item.param3 != 0.0
        radius = max(abs(item.param3), 20.0) if use_param else self.params.get("LOITER_RADIUS")
        return Loiter(
            wx, wy, radius, not use_param or item.param3 > 0.0, ms.alt_rel_m(item, self.home_alt_msl_m)
        )

    def _advance(self, nav: NavInput) -> None:
        """The current item is done: report it and start the next NAV item."""
        idx = self.mission.current
        item = self.mission.items[idx]
        self.events.append(MissionItemReached(item.seq))
        entry = self._corner
        from_xy = self._item_xy(item) if item.command in ms.POSITIONAL else None
        nxt = self.mission.first_nav(idx + 1, self._apply_do)
        if nxt is None:
            self._mission_done = True
            self.say("Mission complete, loitering")
            if self.loiter is None:  # (a loiter item that ended the mission keeps circling)
                self._loiter_here(nav, self.alt_dem_m)
            return
        self.mission.current = nxt
        self._start_item(nav, entry, from_xy)

    # ------------------------------------------------------------------ the outer loop
    def _fly_loiter(self, nav: NavInput, lo: Loiter, dt_s: float, period: float, damping: float) -> float:
        accel, err = lateral.circle(
            nav.x_m,
            nav.y_m,
            nav.ve_mps,
            nav.vn_mps,
            lo.cx_m,
            lo.cy_m,
            lo.radius_m,
            lo.clockwise,
            period,
            damping,
        )
        self.nav.xtrack_error_m = err
        if not lo.on_circle and abs(err) < 0.25 * lo.radius_m:
            lo.on_circle = True
            if self.mode == Mode.AUTO and not self._mission_done:
                item = self.mission.items[self.mission.current]
                if item.command == ms.NAV_LOITER_UNLIM:
                    self.events.append(MissionItemReached(item.seq))
        if lo.on_circle:
            angle = math.atan2(nav.y_m - lo.cy_m, nav.x_m - lo.cx_m)
            if lo.last_angle is not None:
                d = (angle - lo.last_angle + math.pi) % (2.0 * math.pi) - math.pi
                lo.turns_rad += -d if lo.clockwise else d
            lo.last_angle = angle
            lo.time_s += dt_s
        return accel

    def _loiter_item_done(self, lo: Loiter) -> bool:
        item = self.mission.items[self.mission.current]
        if item.command == ms.NAV_LOITER_TURNS:
            return lo.turns_rad >= 2.0 * math.pi * max(item.param1, 0.0)
        if item.command == ms.NAV_LOITER_TIME:
            return lo.time_s >= max(item.param1, 0.0)
        return False

    def _lateral(self, nav: NavInput, dt_s: float, tu: Tuning) -> float:
        """Lateral acceleration demand of the active mode (right positive, m/s^2)."""
        period, damping = tu.l1_period_s, tu.l1_damping
        if self.leg is not None:
            accept = self._accept_m if self.mode == Mode.AUTO and self._accept_m > 0.0 else tu.wp_radius_m
            out = self.leg.update(nav.x_m, nav.y_m, nav.ve_mps, nav.vn_mps, period, damping, accept)
            self.nav.xtrack_error_m = out.xtrack_m
            if out.reached:
                self._leg_done(nav)
            return out.accel_right_mps2
        if self.loiter is not None:
            accel = self._fly_loiter(nav, self.loiter, dt_s, period, damping)
            if self.mode == Mode.AUTO and not self._mission_done and self._loiter_item_done(self.loiter):
                self._advance(nav)
            return accel
        return 0.0

    def _leg_done(self, nav: NavInput) -> None:
        if self.mode == Mode.AUTO and not self._mission_done:
            self._advance(nav)  # only NAV_WAYPOINT items fly legs
        elif self.mode in (Mode.CRUISE, Mode.TAKEOFF, Mode.GUIDED):
            self._hold_course(nav)

    def _takeoff_check(self, nav: NavInput) -> None:
        if nav.alt_rel_m < self._takeoff_alt_m - _TAKEOFF_DONE_MARGIN_M:
            return
        self.say(f"Takeoff complete at {nav.alt_rel_m:.0f} m")
        if self.mode == Mode.AUTO:
            self._advance(nav)
        elif self._auto_after_takeoff and self.mission.flyable:
            self.mode = Mode.AUTO
            if self.mission.current < 1:
                self.mission.current = self.mission.peek_nav(0) or 0
            self.apply_leading_do()
            if self.mission.items[self.mission.current].command == ms.NAV_TAKEOFF:
                self._advance(nav)
            else:
                self._start_item(nav, None)
            self.say("Mode AUTO")
        else:
            self.mode = Mode.LOITER
            self._loiter_here(nav, self._takeoff_alt_m)
            self.say("Mode LOITER")

    def update(self, nav: NavInput, dt_s: float) -> Demands:
        """One outer-loop step: guidance and energy control for the active mode."""
        self._last = nav
        d = self.demands
        mode = self.mode
        if mode == Mode.MANUAL:
            d.attitude_hold = False
            return d
        d.attitude_hold = True
        if mode == Mode.FBWA:
            d.roll_rad = 0.0
            d.pitch_rad = self.pitch_trim_rad
            d.throttle = self.thr_trim
            return d
        taking_off = mode == Mode.TAKEOFF or (
            mode == Mode.AUTO and self.mission.items[self.mission.current].command == ms.NAV_TAKEOFF
        )
        tu = self._tuning.refresh(self.params)
        accel = self._lateral(nav, dt_s, tu)
        d.roll_rad = lateral.bank_for_accel_rad(accel, tu.roll_limit_rad)
        if self.loiter is not None:
            self.alt_dem_m = self.loiter.alt_rel_m
        tecs_cfg = tu.tecs
        steep = nav.alt_rel_m < _TAKEOFF_STEEP_BELOW_M
        if taking_off and steep and tecs_cfg.pitch_min_rad < _TAKEOFF_PITCH_MIN_RAD:
            tecs_cfg = dataclasses.replace(tecs_cfg, pitch_min_rad=_TAKEOFF_PITCH_MIN_RAD)
        pitch, thr = self.tecs.update(
            tecs_cfg,
            dt_s,
            self.alt_dem_m,
            self.speed_dem_mps,
            nav.alt_rel_m,
            nav.climb_mps,
            nav.airspeed_mps,
            self._straight_ground_speed(nav, dt_s),
        )
        if taking_off:
            pitch = max(pitch, _TAKEOFF_PITCH_MIN_RAD if steep else _TAKEOFF_LEVEL_PITCH_MIN_RAD)
            self._takeoff_check(nav)
        d.pitch_rad = pitch
        d.throttle = thr
        return d

    def _straight_ground_speed(self, nav: NavInput, dt_s: float) -> float | None:
        """The 3-D speed over ground for TECS's speed rate (`tecs.GUST_TAU_S`) while the ground
        track is straight; None in a turn, where a steady wind swings the ground speed while the
        airspeed holds (crabbing onto a line: 0.34 m/s of airspeed error in a 5 m/s wind)."""
        track = math.atan2(nav.ve_mps, nav.vn_mps)
        last, self._last_track_rad = self._last_track_rad, track
        if last is None or dt_s <= 0.0:
            return None
        rate = abs((track - last + math.pi) % (2.0 * math.pi) - math.pi) / dt_s
        if rate > _STRAIGHT_TRACK_RATE_RADPS:
            return None
        return math.sqrt(nav.ve_mps**2 + nav.vn_mps**2 + nav.climb_mps**2)

    def nav_status(self) -> NavStatus:
        """Guidance state for NAV_CONTROLLER_OUTPUT, computed on request (not every step)."""
        nav, d, s = self._last, self.demands, self.nav
        s.nav_roll_deg = d.roll_rad / _DEG
        s.nav_pitch_deg = d.pitch_rad / _DEG
        if self.loiter is not None:
            tx, ty = self.loiter.cx_m, self.loiter.cy_m
        else:
            tx, ty = self._target_xy
        dx, dy = tx - nav.x_m, ty - nav.y_m
        s.wp_dist_m = math.hypot(dx, dy)
        s.target_bearing_deg = math.degrees(math.atan2(dx, dy)) % 360.0
        s.nav_bearing_deg = (
            math.degrees(math.atan2(self.leg.ux, self.leg.uy)) % 360.0
            if self.leg is not None
            else s.target_bearing_deg
        )
        s.alt_error_m = self.alt_dem_m - nav.alt_rel_m
        s.airspeed_error_mps = self.speed_dem_mps - nav.airspeed_mps
        return s
