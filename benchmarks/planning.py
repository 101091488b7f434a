"""Planning benchmarks, printed as JSON lines (one measurement each), all measured in this run.

1. planning time per communication event per UAV for 12 UAVs (paper 6.3.2 geometry): the
   consensus update (formation_waypoint), the adaptive forward distance and the synchronised
   routes, against one step of the classical consensus-control baseline;
2. communication rounds to 1 m formation error in the 6.3.2 case (18 %, 9 % link failures),
   median over seeds, for the paper's update (drop lost messages), last known states (dead
   reckoning) and relayed first-round states, against classical consensus control (Table 6),
   with the wall time of planning the whole switch (ours: plan_formation for the swarm; the
   baseline: its whole control run), as in Table 6's "total running time". The integrator
   reference is eq. 2 without the fixed-wing constraints (any speed, any turn);
3. how planning grows with the swarm (benchmarks/planning_scale.py): `swarm plan` of a
   line-abreast -> V switch at 12 / 100 / 250 aircraft (planning time, time per aircraft, the
   targets met or missed) and the planner alone at 250 aircraft (1000 are wider than it plans).

Run: .venv/bin/python benchmarks/planning.py [--seeds 100] [--baseline-seeds 20] [--scale-only]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable

import numpy as np
from planning_scale import print_rows  # beside this script

from companion.planning.baselines.consensus_control import consensus_correction, run_consensus_control
from companion.planning.consensus import Fill, formation_waypoint, link_mask, simulate_consensus
from companion.planning.formations import FormationSpec, slot_positions
from companion.planning.plan import adaptive_forward_m, plan_formation
from companion.planning.routes import clear_template_cache, plan_synchronised_routes
from companion.planning.types import Kinematics, Pose

KIN = Kinematics(speed_mps=30.0, turn_radius_m=300.0, max_turn_deg=90.0)
LOSSES = [0.18, 0.09, 0.0]


def _case(n: int) -> tuple[np.ndarray, np.ndarray]:
    start = slot_positions(FormationSpec("inverted_v", 100.0, 45.0), n, np.array([0.0, 2000.0]), 90.0)
    slots = slot_positions(FormationSpec("v", 100.0, 45.0), n, np.zeros(2), 90.0)
    return start, slots


def _time_ms(fn: Callable[[], object], repeat: int) -> tuple[float, float]:
    """(median, minimum) wall time of one call in ms, after one warm-up call. The machine is
    shared: the median carries the load of the moment, the minimum is the unloaded cost."""
    fn()
    samples = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        samples.append((time.perf_counter() - t0) * 1e3)
    return float(np.median(samples)), float(np.min(samples))


def bench_time(n: int = 12, repeat: int = 30) -> dict[str, object]:
    x, r = _case(n)
    starts = [Pose(float(a), float(b), 90.0) for a, b in x]
    d = adaptive_forward_m(starts, r, 90.0, KIN)
    others = np.arange(1, n)
    w = (x - r).mean(axis=0) + r + [d, 0.0]
    targets = [Pose(float(a), float(b), 90.0) for a, b in w]

    def cold() -> object:
        clear_template_cache()  # templates are cached across events; time without that help
        return plan_synchronised_routes(starts, targets, KIN)

    mask = link_mask(n, np.random.default_rng(0), 0.0)
    parts = {  # (function, repeats, calls it covers: per UAV = 1, per swarm = n)
        "consensus_update": (lambda: formation_waypoint(x[0], r[0], x[others], r[others], d, 90.0), 200, 1),
        "forward_distance": (lambda: adaptive_forward_m(starts, r, 90.0, KIN), 1, n),
        "routes": (cold, 1, n),
        "routes_warm_cache": (lambda: plan_synchronised_routes(starts, targets, KIN), 1, n),
        "baseline_step": (lambda: consensus_correction(x, r, mask), 200, n),
    }
    out: dict[str, object] = {"metric": "planning_ms_per_event_per_uav", "uavs": n, "target_ms": 1.0}
    med: dict[str, float] = {}
    low: dict[str, float] = {}
    for name, (fn, times, per) in parts.items():
        m, lo = _time_ms(fn, times * repeat)
        med[name], low[name] = m / per, lo / per
        out[f"{name}_ms"] = round(med[name], 5)
        out[f"{name}_min_ms"] = round(low[name], 5)
    total = med["consensus_update"] + med["forward_distance"] + med["routes"]
    total_min = low["consensus_update"] + low["forward_distance"] + low["routes"]
    out["total_ms"] = round(total, 4)
    out["total_min_ms"] = round(total_min, 4)
    out["total_meets_target"] = total < 1.0
    out["total_min_meets_target"] = total_min < 1.0
    out["ratio_total_to_baseline_step"] = round(total / med["baseline_step"], 1)
    return out


def bench_rounds(n: int, seeds: int, baseline_seeds: int) -> dict[str, object]:
    x, r = _case(n)
    out: dict[str, object] = {"metric": "rounds_to_1m", "uavs": n, "losses": LOSSES[:2], "seeds": seeds}
    modes: list[tuple[str, Fill, np.ndarray | None]] = [
        ("paper_drop", "drop", None),
        ("last_known_dr", "last_known", x),
        ("relay", "relay", None),
    ]
    medians: dict[str, float] = {}
    for name, fill, prior in modes:
        rounds = [
            simulate_consensus(
                x, r, 90.0, 0.0, LOSSES, np.random.default_rng(s), 1.0, 50, fill, prior
            ).rounds_to_tol
            for s in range(seeds)
        ]
        medians[name] = float(np.median([k for k in rounds if k is not None]))
        out[f"{name}_median"] = medians[name]
        out[f"{name}_max"] = max(k for k in rounds if k is not None)
    cap = 20000
    base_rounds, base_ms = [], []
    for seed in range(baseline_seeds):
        t0 = time.perf_counter()
        run = run_consensus_control(
            x, np.full(n, 90.0), r, 90.0, KIN, LOSSES, np.random.default_rng(seed), max_rounds=cap
        )
        base_ms.append((time.perf_counter() - t0) * 1e3)
        base_rounds.append(cap if run.rounds_to_tol is None else run.rounds_to_tol)
    free = [
        run_consensus_control(
            x, np.full(n, 90.0), r, 90.0, KIN, LOSSES, np.random.default_rng(s), model="integrator"
        ).rounds_to_tol
        for s in range(baseline_seeds)
    ]
    out["integrator_reference_median"] = float(np.median([cap if k is None else k for k in free]))
    starts = [Pose(float(a), float(b), 90.0) for a, b in x]
    spec = FormationSpec("v", 100.0, 45.0)
    ours_ms, _ = _time_ms(lambda: plan_formation(range(n), starts, spec, KIN, losses=LOSSES, seed=1), 5)
    out["baseline_seeds"] = baseline_seeds
    out["baseline_not_reached_by_cap"] = sum(k >= cap for k in base_rounds)
    out["baseline_cap"] = cap
    base_median = float(np.median(base_rounds))  # a lower bound when runs hit the cap
    out["baseline_median"] = base_median
    out["ratio_baseline_to_paper_drop"] = round(base_median / medians["paper_drop"], 1)
    out["whole_switch_ms_ours"] = round(ours_ms, 2)  # consensus rounds + D + routes + separation
    out["whole_switch_ms_baseline"] = round(float(np.median(base_ms)), 2)
    out["target_median_rounds"] = 2
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--baseline-seeds", type=int, default=20)
    ap.add_argument("--scale-only", action="store_true", help="only part 3, how planning grows with N")
    ap.add_argument("--repeat", type=int, default=3, help="part 3: runs per size (the median is printed)")
    args = ap.parse_args()
    if not args.scale_only:
        print(json.dumps(bench_time()), flush=True)
        for n in (12, 6):
            print(json.dumps(bench_rounds(n, args.seeds, args.baseline_seeds)), flush=True)
    print_rows(args.repeat)


if __name__ == "__main__":
    main()
