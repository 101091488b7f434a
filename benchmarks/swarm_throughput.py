"""Lockstep swarm throughput, printed as JSON lines (a measurement, not a test).

Measured in one run, in CPU time of this process (steadier than wall time on a shared machine):
1. bare JSBSim stepping of N aircraft (the same model and FDM rate), the baseline;
2. the full lockstep stack for the same N in cruise: vehicles, MAVLink endpoints and encoded
   telemetry, companions parsing it and beaconing over the signed in-memory bus;
   ratio = bare CPU / full CPU (target >= 0.5);
3. the paper's 12-UAV assembly-and-switch scenario flown through: simulated s per wall s and per
   CPU s, planning included;
4. 100 aircraft in lockstep cruise with their companions: times real time (target >= 2);
5. 250 aircraft, airborne line abreast, switched to a V and flown until every member is done:
   simulated s per CPU s, planning by every companion included (target >= 1; `--no-250` skips it).

Run: .venv/bin/python benchmarks/swarm_throughput.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from jsbsim_models import FDM_RATE_HZ
from station.scenario import load_scenario, parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from vehicle.fdm import Fdm

ROOT = Path(__file__).resolve().parents[1]


def cruise_scenario(n: int) -> object:
    cols = int(np.ceil(np.sqrt(n)))
    positions = [[200.0 * (k % cols), 200.0 * (k // cols)] for k in range(n)]
    return parse_scenario(
        {"name": f"cruise-{n}", "aircraft": {"count": n, "initial": {"positions": positions}}, "timeline": []}
    )


def bare_cpu_s(n: int, sim_s: float) -> float:
    fdms = []
    for _ in range(n):
        fdm = Fdm()
        fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
        fdms.append(fdm)
    steps = round(sim_s * FDM_RATE_HZ)
    t0 = time.process_time()
    for fdm in fdms:
        run = fdm.run
        for _ in range(steps):
            run()
    return time.process_time() - t0


def lockstep_cruise_cpu_s(n: int, sim_s: float) -> float:
    run = LockstepRun(cruise_scenario(n), RunOptions(hold_s=0.0))  # type: ignore[arg-type]
    tick = run.options.tick_s
    t0 = time.process_time()
    for step in range(1, round(sim_s / tick) + 1):
        run._step_swarm(step * tick)
    return time.process_time() - t0


def line_abreast_switch(n: int) -> dict[str, object]:
    """n aircraft 100 m apart line abreast flying east, switched to a V (the planning-scale scene)."""
    initial = {"positions": [[0.0, 100.0 * k] for k in range(n)], "heading_deg": 90}
    return {
        "name": f"switch-{n}",
        "aircraft": {"count": n, "initial": initial},
        "timeline": [{"command": "switch", "formation": {"shape": "v", "spacing_m": 100}}],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs (noisier)")
    parser.add_argument("--no-250", action="store_true", help="skip the 250-aircraft switch (minutes)")
    args = parser.parse_args()
    sim_s = 30.0 if args.quick else 120.0

    bare = bare_cpu_s(12, sim_s)
    full = lockstep_cruise_cpu_s(12, sim_s)
    print(
        json.dumps(
            {
                "metric": "lockstep_full_stack_over_bare_jsbsim",
                "aircraft": 12,
                "sim_s": sim_s,
                "bare_cpu_s": round(bare, 3),
                "full_cpu_s": round(full, 3),
                "ratio": round(bare / full, 3),
                "target": 0.5,
                "met": bare / full >= 0.5,
            }
        ),
        flush=True,
    )

    scenario = load_scenario(ROOT / "scenarios" / "paper" / "paper-6.1-scene1.yaml")
    run = LockstepRun(scenario, RunOptions(hold_s=0.0))
    w0, c0 = time.perf_counter(), time.process_time()
    run.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(
        json.dumps(
            {
                "metric": "paper_6_1_scene1_rate",
                "aircraft": 12,
                "sim_s": round(run.now_s, 1),
                "commands": [r.status for r in run.records],
                "sim_s_per_wall_s": round(run.now_s / wall, 2),
                "sim_s_per_cpu_s": round(run.now_s / cpu, 2),
            }
        ),
        flush=True,
    )

    n, sim100 = 100, (20.0 if args.quick else 60.0)
    cpu100 = lockstep_cruise_cpu_s(n, sim100)
    print(
        json.dumps(
            {
                "metric": "lockstep_100_aircraft_cruise",
                "aircraft": n,
                "sim_s": sim100,
                "cpu_s": round(cpu100, 2),
                "times_real_time": round(sim100 / cpu100, 2),
                "target": 2.0,
                "met": sim100 / cpu100 >= 2.0,
            }
        ),
        flush=True,
    )

    if args.no_250:
        return
    run = LockstepRun(parse_scenario(line_abreast_switch(250)), RunOptions(hold_s=0.0))
    w0, c0 = time.perf_counter(), time.process_time()
    run.run()
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(
        json.dumps(
            {
                "metric": "lockstep_250_aircraft_switch",
                "aircraft": 250,
                "sim_s": round(run.now_s, 1),
                "commands": [r.status for r in run.records],
                "wall_s": round(wall, 1),
                "cpu_s": round(cpu, 1),
                "times_real_time": round(run.now_s / cpu, 2),
                "target": 1.0,
                "met": run.now_s / cpu >= 1.0,
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
