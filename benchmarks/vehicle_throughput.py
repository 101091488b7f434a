"""Vehicle throughput: aircraft-seconds simulated per wall second, full vehicle vs bare JSBSim.

Measured in one run on the same model (jsbsim_models.MODEL_NAME) at the same FDM rate:
- bare: JSBSim alone (`vehicle.fdm.Fdm`, trimmed in level flight), `run()` in a loop;
- aircraft: `vehicle.aircraft.Aircraft` (JSBSim + autopilot) flying a waypoint square in AUTO;
- full: the same plus its `MavlinkEndpoint` with one open link, polled every 20 ms of simulated
  time (as a lockstep runtime would), so all telemetry at the default rates is really encoded.
The machine is shared, so the three run side by side: each advances `--chunk-s` simulated seconds
in turn (the order rotating every round) and only its own chunks are timed; load from other
processes then falls on all three alike. Rates: simulated seconds / summed wall (perf_counter)
seconds, / summed CPU (process_time) seconds, and chunk length / median chunk wall time (robust
to the preemptions of a loaded machine; the headline `ratio`). Prints one JSON line per case, then
one with the three ratios full / bare (`met` only if all three reach 0.5) and the share of the
full vehicle's time spent in the endpoint.
Usage: `python benchmarks/vehicle_throughput.py [--sim-s 300] [--chunk-s 2]`.
"""

from __future__ import annotations

import argparse
import json
import statistics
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


class Bare:
    """JSBSim alone, trimmed at the same flight condition."""

    def __init__(self) -> None:
        self.fdm = Fdm()
        self.fdm.start(START.lat_deg, START.lon_deg, START.alt_msl_m + 300.0, START.alt_msl_m, 90.0, 30.0)

    def advance(self, sim_s: float) -> None:
        run = self.fdm.run
        for _ in range(round(sim_s * FDM_RATE_HZ)):
            run()


class Vehicle:
    """Aircraft flying a mission in AUTO, with or without its MAVLink endpoint."""

    def __init__(self, with_mavlink: bool) -> None:
        self.aircraft = aircraft = Aircraft(START)
        lat, lon = START.lat_deg, START.lon_deg
        square = [(lat, lon + 0.02), (lat + 0.015, lon + 0.02), (lat + 0.015, lon), (lat, lon)]
        items = [MissionItem(0, 16, 0, lat_deg=lat, lon_deg=lon, alt_m=START.alt_msl_m)]
        items += [
            MissionItem(k + 1, 16, 3, lat_deg=a, lon_deg=b, alt_m=300.0) for k, (a, b) in enumerate(square)
        ]
        items.append(MissionItem(len(items), 177, 2, param1=1, param2=-1))  # DO_JUMP back to 1, forever
        for result in (aircraft.set_mission(items), aircraft.set_mode(Mode.AUTO)):
            if not result.accepted:
                raise SystemExit(f"benchmark setup refused: {result.reason}")
        # cast: Aircraft.params is a ParamStore; the Protocol's mutable attribute is invariant for mypy.
        self.endpoint = MavlinkEndpoint(cast(AircraftControl, aircraft), 1) if with_mavlink else None
        if self.endpoint is not None:
            self.endpoint.open_link("gcs")
        self.polls = 0
        self.messages = 0

    def advance(self, sim_s: float) -> None:
        aircraft, endpoint = self.aircraft, self.endpoint
        for _ in range(round(sim_s / POLL_S)):
            self.polls += 1
            now = self.polls * POLL_S
            aircraft.step(now)
            if endpoint is not None:
                self.messages += len(endpoint.poll(now))
            else:
                aircraft.drain_events()

    def check(self) -> None:
        state = self.aircraft.state()
        if state.mode != Mode.AUTO or abs(state.alt_rel_m - 300.0) > 50.0:
            raise SystemExit("benchmark flight went wrong: these are not the numbers of a flying vehicle")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-s", type=float, default=300.0, help="simulated seconds per case")
    parser.add_argument("--chunk-s", type=float, default=2.0, help="simulated seconds per timed turn")
    args = parser.parse_args()
    if not (args.sim_s > 0 and 0 < args.chunk_s <= args.sim_s):
        parser.error("need --sim-s > 0 and 0 < --chunk-s <= --sim-s")
    cases: dict[str, Bare | Vehicle] = {"bare": Bare(), "aircraft": Vehicle(False), "full": Vehicle(True)}
    wall = dict.fromkeys(cases, 0.0)
    cpu = dict.fromkeys(cases, 0.0)
    chunks: dict[str, list[float]] = {name: [] for name in cases}
    names = list(cases)
    rounds = round(args.sim_s / args.chunk_s)
    for r in range(rounds):
        for name in names[r % 3 :] + names[: r % 3]:
            w0, c0 = time.perf_counter(), time.process_time()
            cases[name].advance(args.chunk_s)
            chunk_wall = time.perf_counter() - w0
            wall[name] += chunk_wall
            cpu[name] += time.process_time() - c0
            chunks[name].append(chunk_wall)
    sim_s = rounds * args.chunk_s
    median = {name: args.chunk_s / statistics.median(times) for name, times in chunks.items()}
    for name, case in cases.items():
        line: dict[str, object] = {
            "case": name,
            "sim_s_per_wall_s": round(sim_s / wall[name], 1),
            "sim_s_per_cpu_s": round(sim_s / cpu[name], 1),
            "sim_s_per_wall_s_median_chunk": round(median[name], 1),
        }
        if isinstance(case, Vehicle):
            case.check()
            if case.endpoint is not None:
                line["messages_per_sim_s"] = round(case.messages / sim_s, 1)
        line.update(model=MODEL_NAME, fdm_rate_hz=FDM_RATE_HZ, sim_s=sim_s)
        print(json.dumps(line), flush=True)
    ratio = median["full"] / median["bare"]
    ratio_wall, ratio_cpu = wall["bare"] / wall["full"], cpu["bare"] / cpu["full"]
    print(
        json.dumps(
            {
                "metric": "full_vehicle_over_bare_jsbsim",
                "ratio": round(ratio, 3),
                "ratio_summed_wall": round(ratio_wall, 3),
                "ratio_cpu": round(ratio_cpu, 3),
                "target": 0.5,
                "met": min(ratio, ratio_wall, ratio_cpu) >= 0.5,  # conservative: every estimate must pass
                "aircraft_over_bare": round(median["aircraft"] / median["bare"], 3),
                "endpoint_share_of_full": round(1.0 - median["full"] / median["aircraft"], 3),
                "model": MODEL_NAME,
                "fdm_rate_hz": FDM_RATE_HZ,
                "sim_s": sim_s,
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
