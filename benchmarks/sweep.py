"""`swarm sweep` on Ray against a plain loop: speed-up of 2 workers over 1, Ray's overhead per run.

One 16-run SPEC (the fault campaign's switch scene, seeds 1..8 x loss 0 and 20 %, real JSBSim,
swarm run's 60 s hold) is flown three times in this process: in a plain loop calling the sweep's own
point function (no Ray), then by `sweep` on a fresh local Ray of 1 worker, then of 2. Prints
one JSON line per way and one with the ratios and their targets (speed-up >= 1.7 on 2 cores;
overhead < 5 % of a run's own time); it does not assert. The overhead is the 1-worker
dispatch time less the loop's, per run: task shipping, result return and each worker's first
import of the simulator; `outside_runs_per_run_s` is the same seen from inside (dispatch time
less the runs' own wall time); starting Ray is reported apart (`ray_start_s`). The rows of the three
must be equal but for the wall-clock columns (`rows_equal`).

Run: PYTHONPATH=. .venv/bin/python benchmarks/sweep.py [--seeds 8]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=8, help="seeds per loss level (runs = 2 x seeds)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        plan = _plan(folder, args.seeds)
        n = len(plan.points)
        t0 = time.perf_counter()
        loop = [run_point(PointTask(p.point, p.scenario, p.settings, plan.spec.success)) for p in plan.points]
        loop_s = time.perf_counter() - t0
        run_s = sum(r.wall_s for r in loop)
        mean = round(run_s / n, 2)
        print(
            json.dumps(
                {"bench": "sweep", "way": "loop", "runs": n, "wall_s": round(loop_s, 2), "mean_run_s": mean}
            )
        )
        results = {}
        for workers in (1, 2):
            load_before = os.getloadavg()[0]
            options = SweepOptions(folder / f"ray{workers}", workers=workers)
            res = sweep(plan, options, Console(file=StringIO()))
            results[workers] = res
            print(
                json.dumps(
                    {
                        "bench": "sweep",
                        "way": f"ray, {workers} worker{'s' if workers > 1 else ''}",
                        "runs": res.flown,
                        "ray_start_s": round(res.ray_start_s, 2),
                        "dispatch_s": round(res.dispatch_s, 2),
                        "mean_run_s": round(sum(r.wall_s for r in res.rows) / n, 2),  # contention shows here
                        # the machine's load, others' processes included: they slow the runs down
                        "load_avg_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
                    }
                )
            )
    one, two = results[1], results[2]
    overhead = (one.dispatch_s - loop_s) / n
    outside_runs = (one.dispatch_s - sum(r.wall_s for r in one.rows)) / n  # Ray's time, not the runs'
    summary = {
        "bench": "sweep",
        "runs": n,
        "speedup_2_over_1": round(one.dispatch_s / two.dispatch_s, 2),
        "speedup_with_ray_start": round(
            (one.ray_start_s + one.dispatch_s) / (two.ray_start_s + two.dispatch_s), 2
        ),
        "target_speedup": TARGET_SPEEDUP,
        "overhead_per_run_s": round(overhead, 3),
        "overhead_share": round(overhead / (loop_s / n), 4),
        "outside_runs_per_run_s": round(outside_runs, 3),
        "target_overhead_share": TARGET_OVERHEAD,
        "rows_equal": _same(loop) == _same(one.rows) == _same(two.rows),
    }
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
