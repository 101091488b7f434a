"""Vehicle throughput: aircraft-seconds simulated per wall second, full vehicle vs bare JSBSim.

Measured in one run on the same model (jsbsim_models.MODEL_NAME) at the same FDM rate:
- bare: JSBSim alone (`vehicle.fdm.Fdm`, trimmed in level flight), `run()` in a loop;
- aircraft: `vehicle.aircraft.Aircraft` (JSBSim + autopilot) flying a waypoint mission in AUTO;
- full: the same plus its `MavlinkEndpoint` with one open link, polled every 20 ms of simulated
  time (as the lockstep runtime does), so all telemetry at the default rates is really encoded.
Each case runs `--repeats` times interleaved; the best run of each is reported (the machine is
shared, the best run is the least disturbed). Prints JSON lines; the last is the ratio
full / bare against the 0.5 target. Usage: `python benchmarks/vehicle_throughput.py [--sim-s 60]`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import cast

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jsbsim_models import FDM_RATE_HZ, MODEL_NAME
from vehicle.aircraft import Aircraft
from vehicle.fdm import Fdm
from vehicle.mavlink import MavlinkEndpoint
from vehicle.model import AircraftControl, InitialState, MissionItem, Mode

POLL_S = 0.02
START = InitialState(lat_deg=47.0, lon_deg=8.0, alt_msl_m=400.0, heading_deg=90.0, airborne_alt_rel_m=300.0)


def bare(sim_s: float) -> float:
    fdm = Fdm()
    fdm.start(START.lat_deg, START.lon_deg, START.alt_msl_m + 300.0, START.alt_msl_m, 90.0, 30.0)
    run = fdm.run
    steps = int(sim_s * FDM_RATE_HZ)
    t0 = time.perf_counter()
    for _ in range(steps):
        run()
    return sim_s / (time.perf_counter() - t0)


def _flying_aircraft() -> Aircraft:
    aircraft = Aircraft(START)
    lat, lon = START.lat_deg, START.lon_deg
    square = [(lat, lon + 0.02), (lat + 0.015, lon + 0.02), (lat + 0.015, lon), (lat, lon)]
    items = [MissionItem(0, 16, 0, lat_deg=lat, lon_deg=lon, alt_m=START.alt_msl_m)]
    items += [MissionItem(i + 1, 16, 3, lat_deg=a, lon_deg=b, alt_m=300.0) for i, (a, b) in enumerate(square)]
    items.append(MissionItem(len(items), 177, 2, param1=1, param2=-1))  # DO_JUMP back to 1, forever
    for result in (aircraft.set_mission(items), aircraft.set_mode(Mode.AUTO)):
        if not result.accepted:
            raise SystemExit(f"benchmark setup refused: {result.reason}")
    return aircraft


def vehicle(sim_s: float, with_mavlink: bool) -> tuple[float, int]:
    aircraft = _flying_aircraft()
    # cast: Aircraft.params is a ParamStore, but the Protocol's mutable attribute is invariant for mypy.
    endpoint = MavlinkEndpoint(cast(AircraftControl, aircraft), 1) if with_mavlink else None
    if endpoint is not None:
        endpoint.open_link("gcs")
    polls = int(sim_s / POLL_S)
    sent = 0
    t0 = time.perf_counter()
    for i in range(1, polls + 1):
        now = i * POLL_S
        aircraft.step(now)
        if endpoint is not None:
            sent += len(endpoint.poll(now))
        else:
            aircraft.drain_events()
    return sim_s / (time.perf_counter() - t0), sent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=60.0, help="simulated seconds per run")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved runs of each case")
    args = parser.parse_args()
    results: dict[str, list[float]] = {"bare": [], "aircraft": [], "full": []}
    messages = 0
    for _ in range(args.repeats):
        results["bare"].append(bare(args.sim_s))
        results["aircraft"].append(vehicle(args.sim_s, False)[0])
        rate, messages = vehicle(args.sim_s, True)
        results["full"].append(rate)
    common = {"model": MODEL_NAME, "fdm_rate_hz": FDM_RATE_HZ, "sim_s": args.sim_s, "repeats": args.repeats}
    for name, runs in results.items():
        line = {"case": name, "sim_s_per_wall_s": round(max(runs), 1), "runs": [round(r, 1) for r in runs]}
        if name == "full":
            line["messages_per_sim_s"] = round(messages / args.sim_s, 1)
        print(json.dumps({**line, **common}), flush=True)
    ratio = max(results["full"]) / max(results["bare"])
    mavlink_share = 1.0 - max(results["full"]) / max(results["aircraft"])
    print(json.dumps({
        "metric": "full_vehicle_over_bare_jsbsim", "ratio": round(ratio, 3), "target": 0.5,
        "met": ratio >= 0.5, "aircraft_over_bare": round(max(results["aircraft"]) / max(results["bare"]), 3),
        "mavlink_share_of_full_time": round(mavlink_share, 3), **common,
    }), flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
