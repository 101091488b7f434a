"""report.json and trajectories.png of a lockstep run (the docs/architecture.md report contract).

Formation errors come from the true aircraft positions (swarm.metrics), arrival spread from
the arrival times the companions measured and reported, rounds and planning time from their
progress reports.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from companion.net.stats import BusStats
from swarm.lockstep import CommandRecord, LockstepRun
from vehicle.mavlink.signing import SigningStats


def _rms(values: list[float]) -> float | None:
    return float(math.sqrt(np.mean(np.square(values)))) if values else None


def _max(values: list[float]) -> float | None:
    return float(max(values)) if values else None


def _finite_or_none(value: float) -> float | None:
    """JSON has no infinity: a figure never measured (no pair, no obstacle) is null."""
    return None if math.isinf(value) else float(value)


def companion_errors(run: LockstepRun) -> dict[str, int]:
    """Cases the companions could not handle, by reason, summed over the swarm (0 expected)."""
    total: Counter[str] = Counter()
    for node in run.nodes:
        total.update(node.agent.errors)
    return dict(sorted(total.items()))


def network_report(run: LockstepRun) -> dict[str, int]:
    """Swarm-bus counts summed over the ground station and every companion."""
    total = BusStats()
    for stats in [run.gcs.stats, *(n.bus.stats for n in run.nodes)]:
        total.sent += stats.sent
        total.delivered += stats.delivered
        total.dropped_by.update(stats.dropped_by)
        total.rejected_by.update(stats.rejected_by)
    return total.report()


def mavlink_signing_report(run: LockstepRun) -> dict[str, dict[str, int]]:
    """MAVLink signing verdicts summed over the vehicles and over the companions (rejected: 0
    expected, the lockstep links carry only correctly signed frames)."""
    sides = {
        "vehicles": [n.endpoint.signing for n in run.nodes],
        "companions": [n.agent.link.signing for n in run.nodes],
    }
    report: dict[str, dict[str, int]] = {}
    for side, signings in sides.items():
        total: Counter[str] = Counter()
        for signing in signings:
            if signing is not None:
                total.update(asdict(signing.stats))
        report[side] = {name: total[name] for name in SigningStats.__dataclass_fields__}
    return report


def separation_report(run: LockstepRun, command_id: int | None = None) -> dict[str, Any]:
    """The separation rule's figures (station/separation.py): the whole run's, or a command's
    (while it was the command in effect: from its issue until the next command's)."""
    monitor = run.separation
    return (monitor.overall if command_id is None else monitor.command(command_id)).report()


def command_report(rec: CommandRecord, run: LockstepRun) -> dict[str, Any]:
    """One entry of report.json's "commands"."""
    tracked = rec.tracked
    progress = [p for i, p in sorted(tracked.reports.items()) if i in tracked.members]
    arrivals = [p.metrics["arrival_s"] for p in progress if "arrival_s" in p.metrics]
    planning = [p.metrics["planning_ms"] for p in progress if "planning_ms" in p.metrics]
    return {
        "command": rec.command,
        "status": rec.status,
        "reason": tracked.reason or None,
        "comm_rounds": max((p.comm_rounds for p in progress), default=0),
        "planning_ms": _max(planning),
        "arrival_spread_s": float(max(arrivals) - min(arrivals)) if len(arrivals) >= 2 else None,
        "formation_error_rms_m": _rms(rec.at_completion_m),
        "formation_error_max_m": _max(rec.at_completion_m),
        "hold_formation_error_rms_m": _rms(rec.hold_errors_m),
        "hold_formation_error_max_m": _max(rec.hold_errors_m),
        "started_at_s": tracked.issued_s,
        "completed_at_s": rec.completed_at_s,
        "members": list(rec.members),
        "separation": separation_report(run, tracked.command_id),
    }


def build_report(run: LockstepRun, scenario_name: str, wall_time_s: float) -> dict[str, Any]:
    """The whole report.json document."""
    return {
        "scenario": scenario_name,
        "seed": run.options.seed,
        "aircraft": len(run.nodes),
        "epoch_unix_s": run.options.epoch_unix_s,
        "sim_time_s": run.now_s,
        "wall_time_s": wall_time_s,
        "min_separation_m": _finite_or_none(run.min_separation_m),
        "min_obstacle_clearance_m": _finite_or_none(run.min_clearance_m),
        "collisions": len(run.close_pairs),
        "obstacle_violations": len(run.violations),
        "separation": separation_report(run),
        "commands": [command_report(rec, run) for rec in run.records],
        "network": network_report(run),
        "companion_errors": companion_errors(run),
        "mavlink_signing": mavlink_signing_report(run) if run.options.mavlink_signing else None,
        "options": {"toa_loop": run.options.toa_loop, "wind_ned_mps": list(run.options.wind_ned_mps)},
        "environment": environment_report(run),
    }


def environment_report(run: LockstepRun) -> dict[str, Any]:
    """The air the run flew in: the wind every vehicle had (the run option, else the scenario's),
    the scenario's turbulence block and what each vehicle got of it (its seed derives from the
    block's or the run's seed and its id)."""
    turbulence = run.scenario.environment.turbulence
    vehicles = {}
    if turbulence is not None:
        for node in run.nodes:
            got = turbulence.for_aircraft(node.id, run.options.seed)
            vehicles[str(node.id)] = {
                "severity": got.severity,
                "wind_20ft_mps": got.wind_20ft_mps,
                "seed": got.seed,
            }
    return {
        "wind_ned_mps": list(run.wind_ned_mps),
        "turbulence": None if turbulence is None else turbulence.model_dump(mode="json"),
        "vehicles": vehicles,
    }


def write_run_folder(run: LockstepRun, report: dict[str, Any], out_dir: Path) -> None:
    """A run's output folder, as `swarm run` writes it (its tlogs/ are written while it flies):
    report.json, scenario.json (the scenario as flown, validated, so a replay knows its origin,
    formations and separation minimums: docs/replay.md) and trajectories.png."""
    write_report(report, out_dir / "report.json")
    write_report(run.scenario.model_dump(mode="json"), out_dir / "scenario.json")
    plot_trajectories(run, out_dir / "trajectories.png")


def write_report(report: dict[str, Any], path: Path) -> None:
    """Write atomically, so an interrupted run never leaves half a report."""
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(report, indent=2) + "\n")
    tmp.replace(path)


def plot_trajectories(run: LockstepRun, path: Path) -> None:
    """Paths of every aircraft, obstacles and areas, and the swarm at each command's completion."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle, Rectangle

    fig, ax = plt.subplots(figsize=(10, 8), dpi=110)
    times = np.array([t for t, _ in run.samples])
    pos = np.stack([p for _, p in run.samples]) if run.samples else np.zeros((0, len(run.nodes), 3))
    for k in range(pos.shape[1] if len(pos) else 0):
        ax.plot(pos[:, k, 0], pos[:, k, 1], lw=0.8, label=f"{k + 1}")
    for cmd in run.scenario.timeline:
        if cmd.command == "avoid":
            a = cmd.area
            ax.add_patch(
                Rectangle(
                    (a.center[0] - a.length_m / 2, a.center[1] - a.width_m / 2),
                    a.length_m,
                    a.width_m,
                    fill=False,
                    ls="--",
                    color="grey",
                )
            )
            for o in cmd.obstacles:
                ax.add_patch(Circle(o.center, o.radius_m, color="firebrick", alpha=0.35))
    for rec in run.records:
        if rec.completed_at_s is None or not len(times):
            continue
        i = int(np.argmin(np.abs(times - rec.completed_at_s)))
        ax.scatter(pos[i, :, 0], pos[i, :, 1], s=14, marker="^", color="black", zorder=3)
        ax.annotate(rec.command, pos[i, :, :2][~np.isnan(pos[i, :, 0])].mean(axis=0), fontsize=8)
    ax.set_aspect("equal")
    ax.set_xlabel("x east (m)")
    ax.set_ylabel("y north (m)")
    ax.set_title(f"{run.scenario.name}: trajectories (triangles: swarm when each command completed)")
    if pos.shape[1] <= 16:
        ax.legend(fontsize=7, ncol=2, title="aircraft")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
