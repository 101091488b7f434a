"""How planning time grows with the swarm, printed as JSON lines (one measurement each).

`swarm plan` of a line-abreast -> V switch at 12 / 100 / 250 aircraft, and the companions'
planner alone (`plan_swarm`) at 250 and 1000 aircraft.

Every scene is N aircraft line abreast 100 m apart flying east at 30 m/s (R 300 m, 90 deg turns,
50 m safety distance), switching to a V (100 m, 45 deg). `swarm plan` is measured as its plan
JSON reports it (planning_ms: wall time around the command alone, plan JSON included) and in
CPU time of this process (steadier on a shared machine); each figure is the median of
`repeat` runs after one warm-up. Targets: 12 aircraft in at most 12 ms, 250 aircraft under
1000 ms, and the time per aircraft flat or falling with N (here: at 250 no more than 1.2 times
that at 12, the noise this machine shows). The CLI keeps its limit of 250 aircraft
(MAX_AIRCRAFT_ID, MAVLink system ids); 1000 aircraft would be planned by the planner alone, as
four swarms of 250 would each be, but their line (100 km) is wider than the planner plans
(`MAX_PLAN_SPAN_M`, 50 km), so that row reports the refusal.

Run: .venv/bin/python benchmarks/planning_scale.py [--repeat 3] (or part 3 of planning.py);
`--stages` prints instead where a plan's time goes (`bench_stages`).
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import numpy as np

from companion.net.commands import Formation
from companion.planning.formations import FormationSpec, slot_positions
from companion.planning.near_pairs import compared_pairs
from companion.planning.routes import plan_synchronised_routes
from companion.planning.separation import positions_over_time, route_separation
from companion.planning.types import Kinematics, Pose
from companion.swarm_plan import TRACKING_MARGIN_M, Task, check_span, plan_swarm
from station.scenario import Scenario
from swarm.plan_cmd import plan_command
from vehicle.ports import MAX_AIRCRAFT_ID

SIZES = (12, 100, 250)
TARGET_12_MS = 12.0
TARGET_250_MS = 1000.0
FLAT = 1.2  # per-aircraft time at 250 over that at 12, at most (flat within this machine's noise)
KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)
TARGET = {"shape": "v", "spacing_m": 100.0, "half_angle_deg": 45.0}


def line_abreast(n: int) -> list[tuple[float, float]]:
    """Start positions: n aircraft line abreast, 100 m apart, heading east."""
    xy = slot_positions(FormationSpec("line_abreast", 100.0), n, np.zeros(2), 90.0)
    return [(float(x), float(y)) for x, y in xy]


def scene(n: int) -> Scenario:
    """The switch as a scenario file would give it to `swarm plan`."""
    aircraft = {
        "count": n,
        "speed_mps": KIN.speed_mps,
        "turn_radius_m": KIN.turn_radius_m,
        "max_turn_deg": KIN.max_turn_deg,
        "safe_distance_m": 50.0,
        "initial": {"positions": line_abreast(n), "heading_deg": 90.0},
    }
    timeline = [{"command": "switch", "formation": TARGET}]
    return Scenario.model_validate({"name": f"scale-{n}", "aircraft": aircraft, "timeline": timeline})


def _runs(fn: Callable[[], float], repeat: int) -> tuple[list[float], list[float]]:
    """What each of `repeat` calls after one warm-up returned, and each one's CPU ms."""
    fn()
    out, cpu = [], []
    for _ in range(repeat):
        c0 = time.process_time()
        out.append(fn())
        cpu.append((time.process_time() - c0) * 1e3)
    return out, cpu


def _median_runs(fn: Callable[[], float], repeat: int) -> tuple[float, float, list[float]]:
    """(median wall ms as fn reports it, median CPU ms, every wall ms) after one warm-up."""
    wall, cpu = _runs(fn, repeat)
    return statistics.median(wall), statistics.median(cpu), wall


def _figures(n: int, wall_key: str, wall: float, cpu: float, runs: list[float]) -> dict[str, object]:
    """One size's printed figures: medians, every run, and per aircraft."""
    return {
        "aircraft": n,
        wall_key: round(wall, 1),
        f"{wall_key}_runs": [round(w, 1) for w in runs],
        "cpu_ms": round(cpu, 1),
        "ms_per_aircraft": round(wall / n, 2),
        "cpu_ms_per_aircraft": round(cpu / n, 2),
    }


def bench_cli(sizes: tuple[int, ...] = SIZES, repeat: int = 3) -> list[dict[str, object]]:
    """`swarm plan --json` of the switch at each size, then the targets."""
    rows: list[dict[str, object]] = []
    per: dict[int, tuple[float, float]] = {}  # aircraft -> (wall, CPU) ms per aircraft
    for n in sizes:
        scn = scene(n)

        def run(scn: Scenario = scn) -> float:
            return float(plan_command(scn, 1)["planning_ms"])

        wall, cpu, runs = _median_runs(run, repeat)
        per[n] = (wall / n, cpu / n)
        rows.append({"metric": "swarm_plan_ms", **_figures(n, "planning_ms", wall, cpu, runs)})
    if 12 in per and 250 in per:
        wall_ratio, cpu_ratio = (per[250][k] / per[12][k] for k in (0, 1))
        rows.append(
            {
                "metric": "planning_scale_targets",
                "target_12_ms": TARGET_12_MS,
                "planning_ms_12": round(per[12][0] * 12, 1),
                "target_12_met": per[12][0] * 12 <= TARGET_12_MS,
                "target_250_ms": TARGET_250_MS,
                "planning_ms_250": round(per[250][0] * 250, 1),
                "target_250_met": per[250][0] * 250 < TARGET_250_MS,
                "target_per_aircraft_ratio_250_to_12": FLAT,
                "per_aircraft_ratio_250_to_12": round(wall_ratio, 2),
                "cpu_per_aircraft_ratio_250_to_12": round(cpu_ratio, 2),
                "per_aircraft_flat_met": wall_ratio <= FLAT,
                "cpu_per_aircraft_flat_met": cpu_ratio <= FLAT,
            }
        )
    return rows


def bench_planner(sizes: tuple[int, ...] = (250, 1000), repeat: int = 3) -> list[dict[str, object]]:
    """The companions' planner alone (`plan_swarm`: no scenario, no CLI limit) at each size."""
    rows: list[dict[str, object]] = []
    task = Task(Formation.model_validate(TARGET), KIN, safe_distance_m=50.0)
    for n in sizes:
        poses = {i + 1: Pose(x, y, 90.0) for i, (x, y) in enumerate(line_abreast(n))}
        try:
            check_span(task, poses)
        except ValueError as exc:  # wider than MAX_PLAN_SPAN_M: the planner refuses it
            rows.append({"metric": "plan_swarm_ms", "aircraft": n, "refused": str(exc)})
            continue

        def run(poses: dict[int, Pose] = poses) -> float:
            t0 = time.perf_counter()
            plan_swarm(task, poses)
            return (time.perf_counter() - t0) * 1e3

        wall, cpu, runs = _median_runs(run, repeat)
        target = f"none (one swarm is at most {MAX_AIRCRAFT_ID} aircraft: docs/performance.md)"
        rows.append({"metric": "plan_swarm_ms", **_figures(n, "wall_ms", wall, cpu, runs), "target": target})
    return rows


def _least_cpu_ms(fn: Callable[[], object], repeat: int) -> float:
    """The least CPU ms of `repeat` calls after a warm-up: a part's own cost, as far as the
    machine's load can be taken out."""

    def call() -> float:
        fn()
        return 0.0

    return round(min(_runs(call, repeat)[1]), 2)


def bench_stages(sizes: tuple[int, ...] = (12, 250), repeat: int = 9) -> list[dict[str, object]]:
    """Where a plan's time goes: one route separation of the switch's routes as flown (what
    `member_routes` checks) and its parts, and one synchronised-routes call, in CPU ms."""
    return [_stages(n, repeat) for n in sizes]


def _stages(n: int, repeat: int) -> dict[str, object]:
    task = Task(Formation.model_validate(TARGET), KIN, safe_distance_m=50.0)
    v, radius = KIN.speed_mps, KIN.turn_radius_m
    within = task.safe_distance_m + TRACKING_MARGIN_M
    poses = {i + 1: Pose(x, y, 90.0) for i, (x, y) in enumerate(line_abreast(n))}
    plan = plan_swarm(task, poses)
    r = plan.routes
    flown = [r.flown(k) for k in range(n)]
    end_s = max(f.length_m for f in flown) / v + 10.0  # route_separation's samples: every 0.5 s
    times, start = np.arange(0.0, end_s + 0.5, 0.5), np.zeros(n)
    p = positions_over_time(flown, radius, v, times, start)
    pairs = compared_pairs(p, within, v * 0.5)
    a, b = pairs[:, 0], pairs[:, 1]
    starts = [poses[i] for i in r.ids]
    targets = [Pose(float(x), float(y), r.heading_deg) for x, y in r.slots_xy]
    sides = [plan.estimate.sides[i] for i in r.ids] if plan.estimate.sides else None
    parts: dict[str, Callable[[], object]] = {
        "positions_ms": lambda: positions_over_time(flown, radius, v, times, start),
        "pairs_ms": lambda: compared_pairs(p, within, v * 0.5),
        "distances_ms": lambda: np.hypot(p[b, :, 0] - p[a, :, 0], p[b, :, 1] - p[a, :, 1]).min(axis=1),
        "route_separation_ms": lambda: route_separation(flown, radius, v, within),
        "synchronised_routes_ms": lambda: plan_synchronised_routes(starts, targets, KIN, sides=sides),
    }
    row: dict[str, object] = {"metric": "plan_stages_cpu_ms", "aircraft": n, "samples": len(times)}
    row["pairs"] = len(pairs)
    row.update({k: _least_cpu_ms(fn, repeat) for k, fn in parts.items()})
    return row


def print_rows(repeat: int) -> None:
    """Every figure of this benchmark, one JSON line each."""
    for row in [*bench_cli(repeat=repeat), *bench_planner(repeat=repeat)]:
        print(json.dumps(row), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per size (the median is printed)")
    ap.add_argument("--stages", action="store_true", help="only where the time goes (CPU ms, least of 9)")
    args = ap.parse_args()
    if args.stages:
        for row in bench_stages():
            print(json.dumps(row), flush=True)
        return
    print_rows(args.repeat)


if __name__ == "__main__":
    main()
