"""Obstacle-avoidance planning time: ours against the grid A* baseline (paper Fig. 24), one run.

Prints JSON lines:
- uav_scaling: the paper's scene 2 (Table 5), 8 .. 256 UAVs in line abreast 60 m apart at
  x = 1000 m, heading east. Ours timed three ways: `construct_ms` (channels, split, lanes and
  every UAV's transit path, lanes built clear; plan_crossing(verify=False)), `verified_ms`
  (the same plus the flown-path checks of approaches and of separation, what plan_avoidance
  runs) and `full_ms` (plan_avoidance: crossing, synchronised re-forming into a V, all checks).
  The baseline `grid_ms`: every UAV's own A* on a 50 m occupancy grid (plan_grid_astar);
  `grid_full_ms`: the same followed by the same synchronised re-forming.
  Ratios are baseline / ours, both measured here.
- obstacle_scaling: 8 UAVs, 10 / 100 / 1000 random obstacles (seeded, r = 80 m) in the area;
  `gates_channels_ms` (triangulation, gates, A* channels) and `verified_ms` (plan_crossing),
  with their growth against 10 obstacles next to the growth of m and of m log m.
Times are the best of `--repeat` runs (the baseline and full plans: one run at >= 64 UAVs).

Run: .venv/bin/python benchmarks/obstacles.py [--repeat 3] [--max-uavs 256]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from functools import partial

import numpy as np

from companion.planning.baselines.grid_astar import plan_grid_astar
from companion.planning.formations import FormationSpec
from companion.planning.obstacles import Area, Circle, plan_avoidance
from companion.planning.obstacles.channels import Channel, hull_channels, strip_channels
from companion.planning.obstacles.crossing import Params, plan_crossing
from companion.planning.obstacles.gates import build_gates
from companion.planning.obstacles.model import Scene, TravelFrame, make_scene
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(30.0, 300.0, 90.0)
AREA = Area((7000.0, 5000.0), 10000.0, 10000.0)
TABLE5 = [(3000, 5000, 700), (6000, 14000, 1000), (6500, 5000, 700), (7000, 8500, 1300), (11000, 4000, 900)]
V = FormationSpec("v", 100.0, 45.0)
PARAMS = Params(spacing_m=100.0, safety_m=50.0, omega=1.0, step_m=10.0)


def best_ms(fn: Callable[[], object], repeat: int) -> float:
    """Best wall time of `repeat` calls, ms."""
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best * 1000.0


def line_abreast(n: int, gap_m: float = 60.0) -> list[Pose]:
    return [Pose(1000.0, 5000.0 + (k - (n - 1) / 2) * gap_m, 90.0) for k in range(n)]


def uav_scaling(counts: list[int], repeat: int) -> None:
    obs = [Circle((float(x), float(y)), float(r)) for x, y, r in TABLE5]
    scene = make_scene(AREA, obs, TravelFrame(90.0), PARAMS.safety_m)
    for n in counts:
        starts = line_abreast(n)
        xy = np.array([p.xy for p in starts])
        once = 1 if n >= 64 else repeat
        construct = best_ms(partial(plan_crossing, xy, scene, KIN, PARAMS, verify=False), repeat)
        verified = best_ms(partial(plan_crossing, xy, scene, KIN, PARAMS), repeat)
        grid = best_ms(partial(plan_grid_astar, starts, AREA, obs, KIN, safety_m=PARAMS.safety_m), once)
        full = best_ms(partial(plan_avoidance, starts, AREA, obs, V, KIN), once)
        grid_full = best_ms(partial(plan_grid_astar, starts, AREA, obs, KIN, reform=V), once)
        plan = plan_avoidance(starts, AREA, obs, V, KIN)
        row = {
            "bench": "uav_scaling",
            "scene": "paper table 5",
            "uavs": n,
            "construct_ms": round(construct, 2),
            "verified_ms": round(verified, 2),
            "full_ms": round(full, 1),
            "grid_ms": round(grid, 1),
            "grid_full_ms": round(grid_full, 1),
            "grid_over_construct": round(grid / construct, 1),
            "grid_over_verified": round(grid / verified, 1),
            "grid_full_over_full": round(grid_full / full, 2),
            "subformations": len(plan.subformations),
            "min_separation_m": round(plan.min_separation_m, 1),
            "min_clearance_m": round(plan.min_clearance_m, 1),
        }
        print(json.dumps(row), flush=True)


def random_field(m: int, seed: int) -> list[Circle]:
    rng = np.random.default_rng(seed)
    xy = rng.uniform([3000.0, 500.0], [11500.0, 9500.0], size=(m, 2))
    return [Circle((float(x), float(y)), 80.0) for x, y in xy]


def channels(scene: Scene) -> list[Channel]:
    """Gates, A* channels through the hull and the side strips."""
    gates = build_gates(scene)
    return hull_channels(gates, scene, 100.0, 50.0, 1.0) + strip_channels(scene, 100.0, 50.0, 1.0)


def obstacle_scaling(counts: list[int], repeat: int) -> None:
    starts = line_abreast(8, 300.0)
    xy = np.array([p.xy for p in starts])
    base: dict[str, float] = {}
    for m in counts:
        obs = random_field(m, seed=m)
        scene = make_scene(AREA, obs, TravelFrame(90.0), PARAMS.safety_m)

        gc = best_ms(partial(channels, scene), repeat)
        ver = best_ms(partial(plan_crossing, xy, scene, KIN, PARAMS), repeat)
        base.setdefault("gc", gc)
        base.setdefault("ver", ver)
        base.setdefault("m", m)
        grow = m / base["m"]
        row = {
            "bench": "obstacle_scaling",
            "uavs": 8,
            "obstacles": m,
            "gates_channels_ms": round(gc, 2),
            "verified_ms": round(ver, 2),
            "gates_channels_growth": round(gc / base["gc"], 2),
            "verified_growth": round(ver / base["ver"], 2),
            "m_growth": round(grow, 1),
            "m_log_m_growth": round(grow * math.log(m) / math.log(base["m"]), 1),
            "channels": len(channels(scene)),
        }
        print(json.dumps(row), flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per timing, best kept")
    ap.add_argument("--max-uavs", type=int, default=256, help="largest swarm of the UAV sweep")
    args = ap.parse_args()
    warm = line_abreast(8)  # first calls pay for imports and caches; keep them out of the figures
    plan_avoidance(warm, AREA, [Circle((7000.0, 5000.0), 800.0)], V, KIN)
    plan_grid_astar(warm, AREA, [Circle((7000.0, 5000.0), 800.0)], KIN)
    uav_scaling([n for n in (8, 16, 32, 64, 128, 256) if n <= args.max_uavs], args.repeat)
    obstacle_scaling([10, 100, 1000], args.repeat)


if __name__ == "__main__":
    main()
