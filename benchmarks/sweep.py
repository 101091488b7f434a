"""`swarm sweep` on Ray against a plain loop: speed-up of 2 workers over 1, Ray's overhead per run.

One 16-run SPEC (the fault campaign's switch scene, seeds 1..8 x loss 0 and 20 %, real JSBSim,
swarm run's 60 s hold) is flown three ways in this process, each `--repeat` times (the fastest kept: others'
processes on a shared machine only ever slow a way down): in a plain loop calling the sweep's own
point function (no Ray), then by `sweep` on a fresh local Ray of 1 worker, then of 2. Prints
one JSON line per way and one with the ratios and their targets (speed-up >= 1.7 on 2 cores;
overhead < 5 % of a run's own time); it does not assert. The overhead is the 1-worker
dispatch time less the loop's, per run: task shipping, result return and each worker's first
import of the simulator; `outside_runs_per_run_s` is the same seen from inside (dispatch time
less the runs' own wall time); starting Ray is reported apart (`ray_start_s`). The rows of the three
must be equal but for the wall-clock columns (`rows_equal`).

Run: PYTHONPATH=. .venv/bin/python benchmarks/sweep.py [--seeds 8] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from typing import Any

from rich.console import Console

from swarm.sweep_point import PointTask, run_point
from swarm.sweep_row import RunRow
from swarm.sweep_run import SweepOptions, sweep
from swarm.sweep_spec import SweepPlan, load_sweep

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "scenarios" / "sweeps" / "campaign" / "switch.yaml"
TARGET_SPEEDUP = 1.7
TARGET_OVERHEAD = 0.05


def _plan(folder: Path, seeds: int) -> SweepPlan:
    spec = {
        "scenarios": [str(SCENE)],
        "seeds": seeds,
        "axes": {"network.loss": [0.0, 0.2]},
        "run": {"hold_s": 60, "max_time_s": 1800},
        "timeout_s": 600,
    }
    path = folder / "bench.yaml"
    path.write_text(json.dumps(spec))
    return load_sweep(path)


def _same(rows: list[RunRow]) -> list[Any]:
    return [r.comparable() for r in rows]


@dataclass(frozen=True, slots=True)
class Way:
    """One way of flying the SPEC, measured once."""

    name: str
    rows: list[RunRow]
    start_s: float  # starting Ray (0 for the loop)
    fly_s: float  # from the first run handed out to the last row back

    def line(self, rep: int, load: tuple[float, float]) -> str:
        n = len(self.rows)
        return json.dumps(
            {
                "bench": "sweep",
                "way": self.name,
                "rep": rep,
                "runs": n,
                "ray_start_s": round(self.start_s, 2),
                "fly_s": round(self.fly_s, 2),
                "mean_run_s": round(sum(r.wall_s for r in self.rows) / n, 2),  # contention shows here
                # the machine's load before and after, others' processes included
                "load_avg_1min": [round(v, 2) for v in load],
            }
        )


def _loop(plan: SweepPlan) -> Way:
    t0 = time.perf_counter()
    rows = [run_point(PointTask(p.point, p.scenario, p.settings, plan.spec.success)) for p in plan.points]
    return Way("loop", rows, 0.0, time.perf_counter() - t0)


def _ray(plan: SweepPlan, folder: Path, workers: int) -> Way:
    res = sweep(plan, SweepOptions(folder, workers=workers), Console(file=StringIO()))
    return Way(
        f"ray, {workers} worker{'s' if workers > 1 else ''}", res.rows, res.ray_start_s, res.dispatch_s
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="seeds per loss level (runs = 2 x seeds)")
    ap.add_argument("--repeat", type=int, default=2, help="fly each way this often, keep the fastest")
    args = ap.parse_args()
    best: dict[str, Way] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        plan = _plan(folder, args.seeds)
        for rep in range(1, args.repeat + 1):
            for workers in (0, 1, 2):  # 0: the plain loop
                before = os.getloadavg()[0]
                way = _ray(plan, folder / f"r{rep}w{workers}", workers) if workers else _loop(plan)
                print(way.line(rep, (before, os.getloadavg()[0])), flush=True)
                if way.name not in best or way.fly_s < best[way.name].fly_s:
                    best[way.name] = way
    loop, one, two = best["loop"], best["ray, 1 worker"], best["ray, 2 workers"]
    n = len(loop.rows)
    overhead = (one.fly_s - loop.fly_s) / n
    outside_runs = (one.fly_s - sum(r.wall_s for r in one.rows)) / n  # Ray's time, not the runs'
    summary = {
        "bench": "sweep",
        "runs": n,
        "best_of": args.repeat,
        "speedup_2_over_1": round(one.fly_s / two.fly_s, 2),
        "speedup_with_ray_start": round((one.start_s + one.fly_s) / (two.start_s + two.fly_s), 2),
        "target_speedup": TARGET_SPEEDUP,
        "overhead_per_run_s": round(overhead, 3),
        "overhead_share": round(overhead / (loop.fly_s / n), 4),
        "outside_runs_per_run_s": round(outside_runs, 3),
        "target_overhead_share": TARGET_OVERHEAD,
        "rows_equal": _same(loop.rows) == _same(one.rows) == _same(two.rows),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
