"""Fault campaign: hundreds of seeded lockstep flights of real JSBSim aircraft under bus faults.

Four scenes (benchmarks/campaign_scenes.py: six aircraft switching from an inverted V to a V;
then an obstacle crossing; or a drop-out re-forming line abreast; or a second switch posted
with preempt 20 s into the first) at 18 levels: uniform loss 0, 5, 10, 20, 30 %, each without
and with delay (150 ms + U(0, 100 ms) jitter: 150-250 ms, 200 ms on average, frames reorder);
the paper's 18 %/9 % loss by round; bursty loss; an aircraft lost and a companion restarted
mid-switch; a console taking an aircraft over, a companion lost for good (its vehicle fails
safe), an rtl after the scene at 20 % loss, and every scene inside a geofence at 10 % loss.
Seeds 1..7 each: 4 x 18 x 7 = 504 runs. Runs go to a process pool, one process per
run, each with a wall-time budget; a run that raises, times out or kills its process is a row
with the exception's type, and the sweep goes on. One JSON line per run goes to --out
(--resume skips the runs already there, failed ones too: delete their lines to fly them
again), progress to stderr, and at the end a table per level against its targets,
then one JSON line per level.

A command counts as done within tolerance when it is done with formation_error_max_m <= 10 m
and arrival_spread_s <= 0.3 s; in the preempt scene the first switch counts when it ends
superseded (what is expected of it). A run that raised counts all its commands as neither
terminal nor done. Exceptions: runs that raised plus the companions' reported errors.
Rounds: comm_rounds of the commands expected done.

Run: .venv/bin/python benchmarks/fault_campaign.py --out campaign.jsonl [--workers 2] [--seeds 7]
     [--resume] [--quick] [--airframe kinematic] [--hold 25] [--timeout 600]
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import statistics
import sys
import time
from collections import deque
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from campaign_scenes import LEVELS, SCENES, RunTask, exception_info, fly

TOL_FORMATION_M = 10.0
TOL_SPREAD_S = 0.3
MIN_SEPARATION_M = 30.0
QUICK_LEVELS = ("loss0.00", "loss0.20+jitter")
DEFAULT_SEEDS = 7  # 4 scenes x 18 levels x 7 seeds = 504 runs


def plan(seeds: int, quick: bool, airframe: str, hold_s: float, timeout_s: float) -> list[RunTask]:
    """Every run of the campaign, in an order that spreads the levels over the sweep."""
    levels = QUICK_LEVELS if quick else tuple(LEVELS)
    return [
        RunTask(scene, level, seed, airframe, hold_s, timeout_s=timeout_s)  # type: ignore[arg-type]
        for seed in range(1, (1 if quick else seeds) + 1)
        for level in levels
        for scene in SCENES
    ]


def failed_row(task: RunTask, exc: BaseException) -> dict[str, Any]:
    """The row of a run whose process died (or that could not be sent to one)."""
    row = asdict(task)
    del row["timeout_s"], row["max_time_s"]
    return {**row, "wall_s": None, "exception": exception_info(exc)}


def _context() -> multiprocessing.context.BaseContext:
    """Fork each run's process from a server that has imported the simulator once (a fresh
    interpreter per run would import it again: about 2 s a run). Installed packages only: the
    server of Python 3.11 does not get this script's sys.path."""
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["swarm.lockstep", "swarm.report", "station.scenario"])
    return ctx


def sweep(tasks: Iterable[RunTask], workers: int) -> Iterator[dict[str, Any]]:
    """Rows as runs finish. Only `workers` runs are in flight, so when a process dies (and takes
    the pool with it) the runs it broke are known; each is then rerun alone, and a run that
    kills a pool on its own is recorded as BrokenProcessPool."""
    todo = deque(tasks)
    while todo:
        broken: list[RunTask] = []
        with ProcessPoolExecutor(workers, _context(), max_tasks_per_child=1) as pool:
            running: dict[Future[dict[str, Any]], RunTask] = {}
            while running or (todo and not broken):
                while todo and not broken and len(running) < workers:
                    task = todo.popleft()
                    running[pool.submit(fly, task)] = task
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    task = running.pop(future)
                    try:
                        row = future.result()
                    except BrokenProcessPool as exc:
                        broken.append(task)
                        if workers > 1:
                            continue  # rerun alone below
                        row = failed_row(task, exc)
                    except Exception as exc:  # could not pickle, etc.: still a row
                        row = failed_row(task, exc)
                    yield row
        if workers > 1:
            for task in broken:
                yield from sweep([task], 1)


def key_of(row: dict[str, Any]) -> tuple[str, str, int, str, float]:
    return (row["scene"], row["level"], row["seed"], row["airframe"], row["hold_s"])


def read_rows(path: Path) -> list[dict[str, Any]]:
    """Rows of an earlier sweep; a line cut short by an interrupted write is skipped."""
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def _hms(seconds: float) -> str:
    s = int(seconds)
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass(slots=True)
class Score:
    """One run's commands against what its scene expects."""

    expected: int = 0
    within_tolerance: int = 0
    not_terminal: int = 0


def score(row: dict[str, Any]) -> Score:
    """Count a run's commands: done within tolerance (superseded where the scene expects it)."""
    expect = expected_states(row)
    s = Score(expected=len(expect))
    if row["exception"] is not None:
        s.not_terminal = len(expect)
        return s
    commands = row["commands"]
    s.not_terminal = max(0, len(expect) - len(commands))
    for k, cmd in enumerate(commands):
        status = cmd["status"]
        if status not in ("done", "failed", "superseded", "cancelled"):
            s.not_terminal += 1
        if k >= len(expect) or status != expect[k]:
            continue
        s.within_tolerance += status == "superseded" or within_tolerance(cmd)
    return s


def expected_states(row: dict[str, Any]) -> tuple[str, ...]:
    """The terminal state expected of each command of a run: its scene's, then its level's own."""
    return SCENES[row["scene"]][1] + ("done",) * len(LEVELS[row["level"]].then)


def within_tolerance(cmd: dict[str, Any]) -> bool:
    """A figure never measured (None) is not within tolerance; an rtl or hold flies no formation,
    so done is within it."""
    if cmd["command"] in ("rtl", "hold"):
        return True
    error, spread = cmd["formation_error_max_m"], cmd["arrival_spread_s"]
    return error is not None and error <= TOL_FORMATION_M and spread is not None and spread <= TOL_SPREAD_S


def summarise(level: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """The figures of one fault level and whether it meets its targets."""
    scores = [score(r) for r in rows]
    ok = [r for r in rows if r["exception"] is None]
    raised = len(rows) - len(ok)
    companion = sum(sum(r["companion_errors"].values()) for r in ok)
    seps = [r["min_separation_m"] for r in ok if r["min_separation_m"] is not None]
    rounds = [
        c["comm_rounds"]
        for r in ok
        for c, want in zip(r["commands"], expected_states(r), strict=False)
        if want == "done" and c["command"] not in ("rtl", "hold")
    ]
    expected = sum(s.expected for s in scores)
    share = sum(s.within_tolerance for s in scores) / expected if expected else 0.0
    lv = LEVELS[level]
    out = {
        "bench": "fault_campaign",
        "level": level,
        "runs": len(rows),
        "exceptions": raised + companion,
        "raised": raised,
        "companion_errors": companion,
        "not_terminal": sum(s.not_terminal for s in scores),
        "collisions": sum(r["collisions"] for r in ok),
        "obstacle_violations": sum(r["obstacle_violations"] for r in ok),
        "fence_breaches": sum(r.get("fence_breaches", 0) for r in ok),
        "min_separation_m": round(min(seps), 1) if seps else None,
        "done_within_tolerance": round(share, 4),
        "median_rounds": statistics.median(rounds) if rounds else None,
        "max_rounds": max(rounds) if rounds else None,
        "median_wall_s": round(statistics.median(r["wall_s"] for r in ok), 2) if ok else None,
        "target_done": lv.target_done,
        "target_median_rounds": lv.target_median_rounds,
    }
    invariants = (
        out["exceptions"] == 0
        and out["not_terminal"] == 0
        and out["collisions"] == 0
        and out["obstacle_violations"] == 0
        and out["fence_breaches"] == 0
        and out["min_separation_m"] is not None
        and out["min_separation_m"] >= MIN_SEPARATION_M
    )
    rounds_ok = lv.target_median_rounds is None or (
        out["median_rounds"] is not None and out["median_rounds"] <= lv.target_median_rounds
    )
    out["met"] = bool(invariants and rounds_ok and share >= lv.target_done)
    return out


def print_table(rows: list[dict[str, Any]], levels: Iterable[str]) -> None:
    """Per level: the figures, the targets and whether they are met; then the same as JSON lines."""
    head = (
        f"{'level':<20} {'runs':>4} {'exc':>4} {'nonterm':>7} {'coll':>4} {'minsep':>7} "
        f"{'done_tol':>8} {'rounds':>7} {'target':>14} met"
    )
    print(head)
    print("-" * len(head))
    lines = []
    for level in levels:
        mine = [r for r in rows if r["level"] == level]
        if not mine:
            continue
        s = summarise(level, mine)
        lines.append(s)
        sep = "-" if s["min_separation_m"] is None else f"{s['min_separation_m']:.1f}"
        med, top = s["median_rounds"], s["max_rounds"]
        rounds = "-" if med is None else f"{med:g}/{top}"
        target = f">={100 * s['target_done']:.0f}%" + (
            f" med<={s['target_median_rounds']}" if s["target_median_rounds"] is not None else ""
        )
        print(
            f"{level:<20} {s['runs']:>4} {s['exceptions']:>4} {s['not_terminal']:>7} {s['collisions']:>4} "
            f"{sep:>7} {100 * s['done_within_tolerance']:>7.1f}% {rounds:>7} {target:>14} "
            f"{'yes' if s['met'] else 'NO'}"
        )
    print(
        f"(invariants at every level: 0 exceptions, 0 non-terminal, 0 collisions, obstacle violations "
        f"and fence breaches, min separation >= {MIN_SEPARATION_M:g} m; done_tol: formation error <= "
        f"{TOL_FORMATION_M:g} m and arrival spread <= {TOL_SPREAD_S:g} s)"
    )
    for s in lines:
        print(json.dumps(s))


def fly_all(todo: list[RunTask], path: Path, workers: int, before: int, total: int) -> list[dict[str, Any]]:
    """Fly the runs, appending each row to `path` as it comes (so an interrupted sweep keeps
    what it flew) and telling stderr how far the sweep is."""
    rows: list[dict[str, Any]] = []
    failures, t0 = 0, time.perf_counter()
    with path.open("a") as out:
        if out.tell() and not path.read_bytes().endswith(b"\n"):
            out.write("\n")  # a line cut short by an interrupted write stays alone (and is skipped)
        for n, row in enumerate(sweep(todo, workers), start=1):
            out.write(json.dumps(row) + "\n")
            out.flush()
            rows.append(row)
            failures += row["exception"] is not None
            elapsed = time.perf_counter() - t0
            eta = elapsed / n * (len(todo) - n)
            wall = "-" if row["wall_s"] is None else f"{row['wall_s']:.1f} s"
            error = "" if row["exception"] is None else f"  {row['exception']['type']}"
            print(
                f"[{before + n}/{total}] failures {failures}  elapsed {_hms(elapsed)}  "
                f"eta {_hms(eta)}  {row['scene']} {row['level']} seed {row['seed']}: {wall}{error}",
                file=sys.stderr,
                flush=True,
            )
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="JSON lines, one per run")
    ap.add_argument("--workers", type=int, default=2, help="runs in parallel (one process each)")
    ap.add_argument("--seeds", type=int, default=DEFAULT_SEEDS, help="seeds 1..N per scene and level")
    ap.add_argument("--resume", action="store_true", help="keep --out's rows and skip their runs")
    ap.add_argument("--quick", action="store_true", help=f"smoke test: seed 1, levels {QUICK_LEVELS}")
    ap.add_argument("--airframe", choices=("jsbsim", "kinematic"), default="jsbsim")
    ap.add_argument("--hold", type=float, default=25.0, help="hold of each formation, s")
    ap.add_argument("--timeout", type=float, default=600.0, help="wall-time budget of one run, s")
    args = ap.parse_args()
    tasks = plan(args.seeds, args.quick, args.airframe, args.hold, args.timeout)
    wanted = {t.key for t in tasks}
    if args.out.exists() and not args.resume:
        sys.exit(f"{args.out} exists: pass --resume to go on with it, or remove it")
    old = {key_of(r): r for r in (read_rows(args.out) if args.out.exists() else []) if key_of(r) in wanted}
    todo = [t for t in tasks if t.key not in old]
    print(f"{len(tasks)} runs, {len(old)} already in {args.out}, {len(todo)} to fly", file=sys.stderr)
    rows = list(old.values())
    try:
        rows += fly_all(todo, args.out, max(1, args.workers), len(old), len(tasks))
    except KeyboardInterrupt:
        sys.exit(f"interrupted: the finished runs are in {args.out}; --resume goes on")
    print_table(rows, dict.fromkeys(t.level for t in tasks))


if __name__ == "__main__":
    main()
