"""`swarm sweep`: every point of a SPEC flown as one Ray task, rows journaled as they come.

Local Ray by default (num_cpus = --workers), or an existing cluster (--address). The project's
code reaches the workers through Ray's runtime environment: locally PYTHONPATH points at this
checkout, on a cluster the checkout is shipped as the job's working_dir. Only as many points as
there are workers are in flight, so each point's wall-time budget counts from when a worker can
take it; a point past its budget is cancelled with force (its worker process is killed and Ray
starts another), a worker that dies is a `crashed` row, and the sweep goes on.
"""

from __future__ import annotations

import logging
import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

import swarm
from swarm.sweep_figures import write_figures
from swarm.sweep_output import JOURNAL, PARQUET, SUMMARY, Journal, summary_table, write_parquet, write_summary
from swarm.sweep_point import PointTask, run_point
from swarm.sweep_results import success_rule, summarise
from swarm.sweep_row import RunRow, exception_row
from swarm.sweep_spec import PlannedPoint, SweepError, SweepPlan, load_sweep

PROJECT_ROOT = Path(swarm.__file__).resolve().parents[1]
SHIP_EXCLUDES = [".git", ".venv", "tests", "docs", "benchmarks", "out", "*.parquet", "*.tlog", "*.jsonl"]
INTERRUPTED = 130  # the shell's code for a run stopped by SIGINT


class RunTimeout(Exception):
    """A point that had no result within the SPEC's timeout_s."""


@dataclass(frozen=True, slots=True)
class SweepOptions:
    out_dir: Path
    workers: int | None = None  # points in flight; None: every CPU of the Ray cluster
    address: str | None = None  # None: start a local Ray; "auto" or "ray://HOST:PORT": join one
    resume: bool = False
    keep_runs: bool = False


@dataclass(frozen=True, slots=True)
class SweepResult:
    code: int
    rows: list[RunRow]  # every row of the plan's points there is, in grid order
    flown: int  # points flown by this call
    ray_start_s: float
    dispatch_s: float


def _runtime_env(address: str | None, out_dir: Path) -> dict[str, Any]:
    if address is None:
        path = os.pathsep.join(p for p in (str(PROJECT_ROOT), os.environ.get("PYTHONPATH")) if p)
        return {"env_vars": {"PYTHONPATH": path}}
    excludes = list(SHIP_EXCLUDES)
    if out_dir.resolve().is_relative_to(PROJECT_ROOT):
        excludes.append(str(out_dir.resolve().relative_to(PROJECT_ROOT)))
    return {"working_dir": str(PROJECT_ROOT), "excludes": excludes}


def start_ray(options: SweepOptions) -> bool:
    """Start or join Ray quietly; False when this process already had Ray (then left running)."""
    import ray

    if ray.is_initialized():
        return False
    env = _runtime_env(options.address, options.out_dir)
    quiet: dict[str, Any] = {"log_to_driver": False, "logging_level": logging.WARNING}
    if options.address is None:
        ray.init(
            num_cpus=options.workers or os.cpu_count(),
            include_dashboard=False,
            runtime_env=env,
            # Ray nices its workers to 15; here the runs are the work, and at 15 any other
            # process on a shared machine takes their CPU first
            _system_config={"worker_niceness": 0},
            **quiet,
        )
    else:
        ray.init(address=options.address, runtime_env=env, **quiet)
    return True


def _fly(
    todo: list[PlannedPoint], plan: SweepPlan, options: SweepOptions, emit: Callable[[RunRow], None]
) -> None:
    """Keep `capacity` points in flight; emit each row as its run ends, times out or crashes."""
    import ray

    remote = ray.remote(num_cpus=1, max_retries=0)(run_point)
    capacity = options.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
    timeout = plan.spec.timeout_s
    keep = (options.out_dir / "runs").resolve() if options.keep_runs else None
    pending = deque(todo)
    flying: dict[Any, tuple[PlannedPoint, float]] = {}
    try:
        while pending or flying:
            while pending and len(flying) < capacity:
                pp = pending.popleft()
                task = PointTask(pp.point, pp.scenario, pp.settings, plan.spec.success, keep)
                flying[remote.remote(task)] = (pp, time.monotonic())
            first_deadline = min(t for _, t in flying.values()) + timeout
            wait_s = min(1.0, max(0.01, first_deadline - time.monotonic()))
            ready, _ = ray.wait(list(flying), num_returns=1, timeout=wait_s)
            for ref in ready:
                pp, t0 = flying.pop(ref)
                try:
                    emit(ray.get(ref))
                except ray.exceptions.RayError as exc:  # the worker died (or Ray lost the task)
                    emit(exception_row(pp.point, "crashed", exc, time.monotonic() - t0))
            now = time.monotonic()
            for ref, (pp, t0) in list(flying.items()):
                if now - t0 > timeout:
                    ray.cancel(ref, force=True)
                    del flying[ref]
                    late = RunTimeout(f"no result within timeout_s = {timeout:g} s; its worker was killed")
                    emit(exception_row(pp.point, "timeout", late, now - t0))
    finally:
        for ref in flying:  # Ctrl-C: the runs in flight are stopped, not waited for
            ray.cancel(ref, force=True)


def _progress(console: Console) -> Progress:
    return Progress(
        TextColumn("[bold]sweep"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("runs  failures {task.fields[failures]}"),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=console,
    )


def _say(console: Console, line: str) -> None:
    """One line of news, never wrapped (a path stays whole)."""
    console.print(escape(line), highlight=False, soft_wrap=True)


def finish(plan: SweepPlan, rows: list[RunRow], out_dir: Path, console: Console) -> None:
    """runs.parquet, summary.csv, figures/, and the table with the success rule."""
    write_parquet(rows, out_dir / PARQUET)
    groups = summarise(rows)
    write_summary(groups, out_dir / SUMMARY)
    write_figures(rows, plan.axes, out_dir / "figures")
    # to a file or a pipe the table is not cut to 80 columns
    wide = console if console.is_terminal else Console(file=console.file, width=200)
    wide.print(summary_table(groups, plan.axes))
    wide.print(success_rule(plan.spec.success), highlight=False)
    _say(console, f"wrote {out_dir / PARQUET}, {out_dir / SUMMARY}, {out_dir / 'figures'}/")


def sweep(plan: SweepPlan, options: SweepOptions, console: Console) -> SweepResult:
    """Fly the points of `plan` not yet in the journal, then rebuild the tables from it."""
    out_dir = options.out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    journal = Journal(out_dir / JOURNAL)
    earlier = journal.read()
    if earlier and not options.resume:
        raise SweepError(f"{journal.path} has {len(earlier)} rows: pass --resume to go on, or another --out")
    order = {pp.point.key: k for k, pp in enumerate(plan.points)}
    kept = {r.point.key: r for r in earlier if r.point.key in order}
    todo = [pp for pp in plan.points if pp.point.key not in kept]
    _say(console, f"{len(plan.points)} points, {len(kept)} already in {journal.path}, {len(todo)} to fly")
    new: list[RunRow] = []
    code, ray_start_s, dispatch_s = 0, 0.0, 0.0
    if todo:
        import ray

        t0 = time.perf_counter()
        started = start_ray(options)
        ray_start_s = time.perf_counter() - t0
        try:
            with _progress(console) as bar:
                task = bar.add_task("sweep", total=len(todo), failures=0)

                def emit(row: RunRow) -> None:
                    journal.append(row)
                    new.append(row)
                    bar.update(task, advance=1, failures=sum(r.state != "done" for r in new))

                t1 = time.perf_counter()
                _fly(todo, plan, options, emit)
                dispatch_s = time.perf_counter() - t1
        except KeyboardInterrupt:
            code = INTERRUPTED
            _say(
                console, f"interrupted: {len(kept) + len(new)} rows kept in {journal.path}; --resume goes on"
            )
        finally:
            if started:
                ray.shutdown()
    rows = sorted({**kept, **{r.point.key: r for r in new}}.values(), key=lambda r: order[r.point.key])
    finish(plan, rows, out_dir, console)
    return SweepResult(code, rows, len(new), ray_start_s, dispatch_s)


def run_sweep(spec_path: str, options: SweepOptions, console: Console) -> int:
    """The command: 0 the sweep ran (whatever its runs did), 2 bad input, 130 interrupted."""
    try:
        plan = load_sweep(spec_path)
        return sweep(plan, options, console).code
    except ConnectionError as exc:
        return _error(f"cannot reach Ray at {options.address}: {exc}")
    except (SweepError, OSError) as exc:
        return _error(str(exc))


def _error(message: str) -> int:
    """Bad input: one line on stderr, never wrapped, exit code 2."""
    Console(stderr=True).print(f"[red]error:[/red] {escape(message)}", highlight=False, soft_wrap=True)
    return 2
