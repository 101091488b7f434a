"""`swarm run`: a scenario flown headless in the lockstep runtime, with its report and logs.

Writes DIR/report.json, DIR/scenario.json, DIR/trajectories.png and DIR/tlogs/aircraft-<id>.tlog
(`swarm.report.write_run_folder`). Shows the simulated time and the active command while it
runs. Ctrl-C stops the run and still writes the report of what was flown (commands not finished
are marked so).
"""

from __future__ import annotations

import time
from pathlib import Path

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from station.scenario import ScenarioError, load_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report, write_run_folder


def run_scenario(
    scenario_path: str,
    out_dir: Path,
    seed: int,
    console: Console,
    *,
    wind_east_mps: float = 0.0,
    wind_north_mps: float = 0.0,
    toa_loop: bool = True,
    hold_s: float = 60.0,
    max_time_s: float = 3600.0,
    mavlink_signing: bool = False,
) -> int:
    """Run one scenario; returns the process exit code (0 ok, 1 a command failed, 2 bad input)."""
    try:
        scenario = load_scenario(scenario_path)
        options = RunOptions(
            seed=seed,
            out_dir=out_dir,
            wind_ned_mps=(wind_north_mps, wind_east_mps, 0.0),
            toa_loop=toa_loop,
            hold_s=hold_s,
            max_time_s=max_time_s,
            mavlink_signing=mavlink_signing,
        )
        out_dir.mkdir(parents=True, exist_ok=True)
        run = LockstepRun(scenario, options)
    except (ScenarioError, ValueError, OSError) as exc:
        console.print(f"[red]error:[/red] {exc}", highlight=False)
        return 2
    wall0 = time.perf_counter()
    interrupted = False
    columns = (
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
    )
    with Progress(*columns, console=console, transient=False) as bar:
        task = bar.add_task(scenario.name, total=len(scenario.timeline), info="")

        def show(t_s: float, command: str) -> None:
            done = sum(1 for r in run.records if r.tracked.terminal)
            bar.update(task, completed=done, info=f"t = {t_s:7.1f} s  {command}")

        try:
            run.run(show)
        except KeyboardInterrupt:
            interrupted = True
    wall = time.perf_counter() - wall0
    report = build_report(run, scenario.name, wall)
    if interrupted:
        report["interrupted"] = True
    write_run_folder(run, report, out_dir)
    ok = all(c["status"] == "done" for c in report["commands"]) and not interrupted
    console.print(
        f"{scenario.name}: {run.now_s:.0f} s simulated in {wall:.1f} s "
        f"({run.now_s / max(wall, 1e-9):.1f}x); commands "
        + ", ".join(f"{c['command']} {c['status']}" for c in report["commands"])
        + f"; min separation {_metres(report['min_separation_m'])}; wrote {out_dir}",
        highlight=False,
    )
    return 0 if ok else 1


def _metres(value: float | None) -> str:
    """A distance of the report; None when fewer than two aircraft ever flew together."""
    return "n/a (fewer than two aircraft flew)" if value is None else f"{value:.1f} m"
