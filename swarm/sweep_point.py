"""One point of a sweep flown in a worker process: the code `swarm run` runs, returned as a row.

The point arrives with its scenario and run options already validated (swarm.sweep_spec), so
a worker needs neither the SPEC nor the scenario files. It builds the same LockstepRun and the
same report.json (swarm.report) as `swarm run`; with a keep folder it writes that run's whole
folder there too (`swarm.report.write_run_folder`, and its tlogs/). A run that raises is a row,
not an error.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from station.scenario import Scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report, write_run_folder
from swarm.sweep_row import RunRow, exception_row, report_row
from swarm.sweep_spec import Point, RunSettings, Success


@dataclass(frozen=True, slots=True)
class PointTask:
    """What a worker is sent: one point, what it flies, how it is judged, where to keep it."""

    point: Point
    scenario: Scenario
    settings: RunSettings
    success: Success
    keep_dir: Path | None = None


def run_options(settings: RunSettings, seed: int, out_dir: Path | None) -> RunOptions:
    """The RunOptions `swarm run` builds from its command line, from a point's settings."""
    return RunOptions(
        seed=seed,
        out_dir=out_dir,
        wind_ned_mps=(settings.wind_north_mps, settings.wind_east_mps, 0.0),
        toa_loop=settings.toa_loop,
        hold_s=settings.hold_s,
        max_time_s=settings.max_time_s,
        mavlink_signing=settings.mavlink_signing,
        airframe=settings.airframe,
    )


def run_point(task: PointTask) -> RunRow:
    """Fly the point and return its row; an exception of the run is recorded in the row."""
    wall0 = time.perf_counter()
    out_dir = task.keep_dir / task.point.folder if task.keep_dir is not None else None
    try:
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
        run = LockstepRun(task.scenario, run_options(task.settings, task.point.seed, out_dir))
        run.run()
        wall = time.perf_counter() - wall0
        report = build_report(run, task.scenario.name, wall)
        if out_dir is not None:
            write_run_folder(run, report, out_dir)
    except Exception as exc:  # recorded, and the sweep goes on
        return exception_row(task.point, "error", exc, time.perf_counter() - wall0)
    return report_row(task.point, report, task.success, wall)
