"""Flight-quality and throughput benchmark of the uav25 airframe and its autopilot.

Flies a square and a zig-zag AUTO mission at 30 m/s from an airborne start (real JSBSim,
the real autopilot, simulated clock) and prints one JSON line per mission: cross-track
error on straight legs, airspeed and altitude error after the first turn has settled, the
achieved radius of every corner arc against the commanded TURN_RADIUS, and the flown length
against the planner's model (lines + tangent arcs). A last line measures throughput: bare
JSBSim steps/s of the model at the FDM rate, against the whole Aircraft (FDM + autopilot,
with and without a state() read at 10 Hz) in the same run, and a fleet line: 100 aircraft
stepped together in one process (the lockstep runtime's vehicle share of the budget).

    .venv/bin/python benchmarks/flight_quality.py [--radius 300] [--speed 30]
"""

from __future__ import annotations

import argparse
import json
import math
import time

from vehicle.aircraft import Aircraft
from vehicle.autopilot.track import (
    Segment,
    fit_circle,
    ideal_route,
    nearest,
    route_length_m,
    waypoint_mission,
)
from vehicle.fdm import Fdm
from vehicle.model import InitialState, MissionItemReached, Mode, StatusText
from vehicle.properties import Prop

MISSIONS: dict[str, list[tuple[float, float]]] = {
    "square": [(0.0, 0.0), (2000.0, 0.0), (2000.0, 2000.0), (0.0, 2000.0), (0.0, 0.0), (2000.0, 0.0)],
    "zigzag": [
        (0.0, 0.0),
        (1500.0, 0.0),
        (2700.0, 1200.0),
        (3900.0, 0.0),
        (5100.0, 1200.0),
        (6300.0, 0.0),
        (7500.0, 0.0),
    ],
}
SETTLE_AFTER_FIRST_ARC_S = 10.0
DT_S = 0.1


def fly(
    name: str, points: list[tuple[float, float]], radius_m: float, speed_mps: float, wind_east: float
) -> dict:
    ac = Aircraft(InitialState(airborne_alt_rel_m=300.0, heading_deg=90.0, speed_mps=speed_mps))
    ac.params.set("TURN_RADIUS", radius_m)
    ac.params.set("AIRSPEED_CRUISE", speed_mps)
    if wind_east:
        ac.set_wind_ned(0.0, wind_east, 0.0)
    items = waypoint_mission(ac.frame.to_geodetic, ac.home.lat_deg, ac.home.lon_deg, points[1:], 300.0)
    assert ac.set_mission(items).accepted and ac.set_mode(Mode.AUTO).accepted
    route = ideal_route(points, radius_m)
    samples: list[tuple[float, float, float, float, float]] = []
    t, done, flown, last = 0.0, False, 0.0, (0.0, 0.0)
    wall = time.perf_counter()
    while not done and t < 3600.0:
        t += DT_S
        ac.step(t)
        s = ac.state()
        flown += math.hypot(s.x_east_m - last[0], s.y_north_m - last[1])
        last = (s.x_east_m, s.y_north_m)
        samples.append((t, s.x_east_m, s.y_north_m, s.alt_rel_m, s.airspeed_mps))
        for ev in ac.drain_events():
            last_reached = isinstance(ev, MissionItemReached) and ev.seq == len(points) - 1
            done = done or last_reached or (isinstance(ev, StatusText) and "complete" in ev.text)
    wall = time.perf_counter() - wall
    straight: list[float] = []
    arcs: dict[int, list[tuple[float, float]]] = {}
    first_arc_end = math.inf
    for tt, x, y, _alt, _v in samples:
        idx, dist = nearest(route, x, y)
        el = route[idx]
        if isinstance(el, Segment):
            straight.append(dist)
            if arcs and first_arc_end == math.inf:
                first_arc_end = tt
        else:
            p = el.progress_rad(x, y) / el.sweep_rad
            if 0.15 <= p <= 0.85:
                arcs.setdefault(idx, []).append((x, y))
    settled = [s for s in samples if s[0] >= first_arc_end + SETTLE_AFTER_FIRST_ARC_S]
    radii = []
    for pts in arcs.values():
        _cx, _cy, r = fit_circle([p[0] for p in pts], [p[1] for p in pts])
        radii.append(round(r, 2))
    # the last waypoint counts as reached WP_RADIUS early: compare up to where the flight stopped
    planned = route_length_m(route) - math.hypot(points[-1][0] - last[0], points[-1][1] - last[1])
    return {
        "bench": "flight_quality",
        "mission": name,
        "wind_east_mps": wind_east,
        "speed_cmd_mps": speed_mps,
        "xtrack_rms_m": round(math.sqrt(sum(d * d for d in straight) / len(straight)), 3),
        "xtrack_max_m": round(max(straight), 3),
        "airspeed_err_rms_mps": round(
            math.sqrt(sum((s[4] - speed_mps) ** 2 for s in settled) / len(settled)), 3
        ),
        "airspeed_err_max_mps": round(max(abs(s[4] - speed_mps) for s in settled), 3),
        "alt_err_rms_m": round(math.sqrt(sum((s[3] - 300.0) ** 2 for s in settled) / len(settled)), 3),
        "alt_err_max_m": round(max(abs(s[3] - 300.0) for s in settled), 3),
        "turn_radius_cmd_m": radius_m,
        "turn_radius_fit_m": radii,
        "turn_radius_err_max_m": round(max(abs(r - radius_m) for r in radii), 2) if radii else None,
        "length_planned_m": round(planned, 1),
        "length_flown_m": round(flown, 1),
        "length_err_pct": round(100.0 * (flown - planned) / planned, 3),
        "sim_s": round(t, 1),
        "wall_s": round(wall, 3),
    }


def _bare_cpu_s(sim_s: float) -> tuple[float, int, float]:
    fdm = Fdm()
    fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
    fdm.nodes.set(Prop.AP_ATTITUDE_HOLD, 1.0)
    n = int(sim_s * fdm.rate_hz)
    run = fdm.run
    c0 = time.process_time()
    for _ in range(n):
        run()
    return time.process_time() - c0, n, fdm.rate_hz


def _aircraft_cpu_s(sim_s: float, with_state: bool) -> float:
    ac = Aircraft(InitialState(airborne_alt_rel_m=300.0, heading_deg=90.0))
    t = 0.0
    c0 = time.process_time()
    for _ in range(int(sim_s / DT_S)):
        t += DT_S
        ac.step(t)
        if with_state:
            ac.state()
            ac.nav_status()
    return time.process_time() - c0


def throughput(sim_s: float = 60.0, rounds: int = 3) -> dict:
    """Best of `rounds` interleaved runs each (the machine is shared: the minimum is the signal)."""
    bare, step, state = [], [], []
    n, rate = 0, 0.0
    for _ in range(rounds):
        cpu, n, rate = _bare_cpu_s(sim_s)
        bare.append(cpu)
        step.append(_aircraft_cpu_s(sim_s, with_state=False))
        state.append(_aircraft_cpu_s(sim_s, with_state=True))
    b, a, w = min(bare), min(step), min(state)
    return {
        "bench": "throughput",
        "fdm_rate_hz": rate,
        "bare_jsbsim_steps_per_s": round(n / b),
        "aircraft_steps_per_s": round(n / a),
        "ratio_aircraft_vs_bare": round(b / a, 3),
        "aircraft_sim_s_per_wall_s": round(sim_s / a, 1),
        "aircraft_cpu_ms_per_sim_s": round(1000.0 * a / sim_s, 3),
        "with_state_10hz_ratio_vs_bare": round(b / w, 3),
        "with_state_10hz_cpu_ms_per_sim_s": round(1000.0 * w / sim_s, 3),
    }


def fleet(count: int, sim_s: float = 10.0) -> dict:
    """`count` aircraft in one process stepped together on one simulated clock at 10 Hz."""
    fleet_ = [
        Aircraft(InitialState(lat_deg=47.0 + 0.001 * i, airborne_alt_rel_m=300.0, heading_deg=90.0))
        for i in range(count)
    ]
    t = 0.0
    c0 = time.process_time()
    for _ in range(int(sim_s / DT_S)):
        t += DT_S
        for ac in fleet_:
            ac.step(t)
            ac.state()
    cpu = time.process_time() - c0
    return {
        "bench": "fleet",
        "aircraft": count,
        "sim_s": sim_s,
        "cpu_s": round(cpu, 3),
        "realtime_factor": round(sim_s / cpu, 2),
        "cpu_ms_per_aircraft_sim_s": round(1000.0 * cpu / (count * sim_s), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radius", type=float, default=300.0, help="TURN_RADIUS, m")
    parser.add_argument("--speed", type=float, default=30.0, help="airspeed, m/s")
    parser.add_argument("--wind", type=float, default=5.0, help="also fly in this east wind, m/s (0: skip)")
    parser.add_argument("--fleet", type=int, default=100, help="aircraft in the fleet line (0: skip)")
    args = parser.parse_args()
    winds = [0.0] + ([args.wind] if args.wind else [])
    for wind in winds:
        for name, pts in MISSIONS.items():
            print(json.dumps(fly(name, pts, args.radius, args.speed, wind)), flush=True)
    print(json.dumps(throughput()), flush=True)
    if args.fleet:
        print(json.dumps(fleet(args.fleet)), flush=True)


if __name__ == "__main__":
    main()
