"""The paper's experiments flown in the lockstep runtime: one JSON line of figures per run.

Every scenario of scenarios/paper/ (section 6), then scene 6.1-1 again in a 5 m/s side wind
with and without the time-of-arrival loop. Targets: collisions 0, obstacle
violations 0, min separation >= 30 m, formation error RMS <= 5 m and max <= 10 m at completion
and over the 60 s hold after it, arrival spread <= 0.3 s.

Run: .venv/bin/python benchmarks/paper_results.py [--seed S] [--only NAME]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from station.scenario import load_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "paper"
KEYS = (
    "command",
    "status",
    "comm_rounds",
    "planning_ms",
    "arrival_spread_s",
    "formation_error_rms_m",
    "formation_error_max_m",
    "hold_formation_error_rms_m",
    "hold_formation_error_max_m",
)


def fly(path: Path, options: RunOptions, label: str) -> None:
    scenario = load_scenario(path)
    run = LockstepRun(scenario, options)
    t0 = time.perf_counter()
    run.run()
    report = build_report(run, scenario.name, time.perf_counter() - t0)
    line = {
        "run": label,
        "sim_s": round(report["sim_time_s"], 1),
        "wall_s": round(report["wall_time_s"], 1),
        "min_separation_m": round(report["min_separation_m"], 1),
        "collisions": report["collisions"],
        "obstacle_violations": report["obstacle_violations"],
        "min_obstacle_clearance_m": report["min_obstacle_clearance_m"],
        "commands": [
            {k: (round(c[k], 3) if isinstance(c[k], float) else c[k]) for k in KEYS}
            for c in report["commands"]
        ],
        "network": report["network"],
    }
    print(json.dumps(line), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", default=None, help="run only scenario files whose name contains this")
    args = parser.parse_args()
    for path in sorted(PAPER.glob("paper-6.[123]*.yaml")):
        if args.only is None or args.only in path.stem:
            fly(path, RunOptions(seed=args.seed), path.stem)
    wind = PAPER / "paper-6.1-scene1.yaml"
    if args.only is None or args.only in "wind":
        for toa in (True, False):
            fly(
                wind,
                RunOptions(seed=args.seed, wind_ned_mps=(5.0, 0.0, 0.0), toa_loop=toa),
                f"{wind.stem} wind 5 m/s from the south, toa_loop={toa}",
            )


if __name__ == "__main__":
    main()
