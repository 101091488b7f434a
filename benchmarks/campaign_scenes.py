"""Scenes, fault levels and the one-run worker of benchmarks/fault_campaign.py.

Every scene starts from the six aircraft of paper-6.4.1-table6 flying east in an inverted V
and switches to a V; the levels are the swarm bus's faults (scenario `network`) and process
crashes (scenario `process_faults`). `fly` runs in a pool worker: it builds the scenario from
names (so a task pickles as a few strings), flies it in the lockstep runtime and returns one
JSON-ready row, an exception included, so one bad run never stops the sweep.
"""

from __future__ import annotations

import resource
import signal
import time
import traceback
from dataclasses import asdict, dataclass, field
from types import FrameType
from typing import Any, Literal

from companion.net.commands import Switch
from station.scenario import Scenario, parse_scenario
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

START = [[0, 2000], [100, 1900], [100, 2100], [200, 1800], [200, 2200], [300, 1700]]
V = {"shape": "v", "spacing_m": 100, "half_angle_deg": 45}
LINE_ABREAST = {"shape": "line_abreast", "spacing_m": 100}
SWITCH = {"command": "switch", "formation": V}
# paper-6.2-scene1 scaled to six aircraft 100 m apart: the swarm is near x = 3300 when the switch
# has been held 25 s (x = 4300 after swarm plan's 60 s hold); the area starts at x = 5000.
AVOID = {
    "command": "avoid",
    "area": {"center": [6500, 2000], "length_m": 3000, "width_m": 3000},
    "obstacles": [
        {"center": [5800, 2000], "radius_m": 200},
        {"center": [6900, 2600], "radius_m": 200},
        {"center": [7100, 1400], "radius_m": 200},
    ],
    "reform": V,
}
DROP = {"command": "drop", "aircraft": [4], "formation": LINE_ABREAST}
PREEMPT_AT_S = 20.0  # scene "preempt": the second switch, this long after the first is sent (t = 0)

# scene -> (timeline, the terminal state expected of each command in the order they are sent;
# a level's `then` entries are expected done after them)
SCENES: dict[str, tuple[list[dict[str, Any]], tuple[str, ...]]] = {
    "switch": ([SWITCH], ("done",)),
    "switch+avoid": ([SWITCH, AVOID], ("done", "done")),
    "switch+drop": ([SWITCH, DROP], ("done", "done")),
    "preempt": ([SWITCH], ("superseded", "done")),
}

# round every scene with room for its turns, holds and the slot lines flown after it
FENCE = {"polygon": [[-3000, -2500], [16000, -2500], [16000, 6500], [-3000, 6500]], "max_alt_m": 600}
JITTER = {"delay_ms": 150, "jitter_ms": 100}  # each frame delayed U(150, 250) ms: 200 ms +- 50 ms


@dataclass(frozen=True, slots=True)
class Level:
    """A fault level: the bus's faults, process crashes, and the targets set for it."""

    name: str
    network: dict[str, Any] = field(default_factory=dict)
    process_faults: list[dict[str, Any]] = field(default_factory=list)
    target_done: float = 0.99  # share of commands done within tolerance
    target_median_rounds: float | None = None
    then: list[dict[str, Any]] = field(default_factory=list)  # timeline entries after the scene's
    geofence: dict[str, Any] | None = None  # the scenario's geofence


def _levels() -> list[Level]:
    out = []
    for loss in (0.0, 0.05, 0.10, 0.20, 0.30):
        target = 0.99 if loss <= 0.20 else 0.95
        out.append(Level(f"loss{loss:.2f}", {"loss": loss}, target_done=target))
        out.append(Level(f"loss{loss:.2f}+jitter", {"loss": loss, **JITTER}, target_done=target))
    return [
        *out,
        Level("paper-18/9", {"topology": "random", "loss_by_round": [0.18, 0.09]}, target_median_rounds=2),
        # 5 % uniform, plus bursts: 10 % of frames sent in a bad spell (4 frames on average), all lost
        Level("burst", {"loss": 0.05, "bursts": {"mean_burst_frames": 4, "bad_share": 0.1, "bad_loss": 1.0}}),
        Level("crash-lost", process_faults=[{"at_s": 30, "aircraft": 6, "fault": "aircraft_lost"}]),
        Level(
            "crash-restart",
            process_faults=[{"at_s": 30, "aircraft": 3, "fault": "companion_restart", "restart_after_s": 5}],
        ),
        # a console puts aircraft 5 in LOITER mid-switch: the others go on without it
        Level("takeover", process_faults=[{"at_s": 30, "aircraft": 5, "fault": "console_takeover"}]),
        # aircraft 3's companion dies for good: its vehicle fails safe, the others go on without it
        Level("companion-lost", process_faults=[{"at_s": 30, "aircraft": 3, "fault": "companion_lost"}]),
        # after the scene, every member home on its own layer, at 20 % loss
        Level("rtl-loss0.20", {"loss": 0.2}, then=[{"command": "rtl"}]),
        # every scene inside a geofence, at 10 % loss: planned inside, flown without a breach
        Level("fence-loss0.10", {"loss": 0.1}, geofence=FENCE),
    ]


LEVELS: dict[str, Level] = {level.name: level for level in _levels()}


@dataclass(frozen=True, slots=True)
class RunTask:
    """One run of the campaign, as names and numbers (what a pool worker is sent)."""

    scene: str
    level: str
    seed: int
    airframe: Literal["jsbsim", "kinematic"] = "jsbsim"
    hold_s: float = 25.0
    max_time_s: float = 1800.0
    timeout_s: float = 600.0

    @property
    def key(self) -> tuple[str, str, int, str, float]:
        """What --resume matches a row of an earlier sweep on."""
        return (self.scene, self.level, self.seed, self.airframe, self.hold_s)


def scenario(scene: str, level: str) -> Scenario:
    """The scenario of a scene at a fault level."""
    timeline, _ = SCENES[scene]
    lv = LEVELS[level]
    timeline = [*timeline, *lv.then]
    return parse_scenario(
        {
            "name": f"campaign-{scene}-{level}",
            "aircraft": {"count": len(START), "initial": {"positions": START, "heading_deg": 90}},
            "network": lv.network,
            "timeline": timeline,
            "process_faults": lv.process_faults,
            **({"geofence": lv.geofence} if lv.geofence is not None else {}),
        },
        f"{scene}/{level}",
    )


class RunTimeout(BaseException):
    """The run took longer than its wall-time budget. Not an Exception: the companions turn an
    Exception in their handlers into a counted error and fly on, which would hide the timeout."""


def _alarm(signum: int, frame: FrameType | None) -> None:
    raise RunTimeout("wall-time budget exhausted")


def _preempt(run: LockstepRun) -> None:
    """Post a line abreast over the running switch, as the REST API does with preempt=true."""
    spec = Switch.model_validate({"formation": LINE_ABREAST})
    run.station.submit(spec, run.now_s, preempt=True)


def exception_info(exc: BaseException) -> dict[str, str]:
    """Type, message and the innermost frame: enough to find the bug without the traceback."""
    frames = traceback.extract_tb(exc.__traceback__)
    where = f"{frames[-1].filename}:{frames[-1].lineno}" if frames else ""
    return {"type": type(exc).__name__, "message": str(exc)[:300], "where": where}


def _command(c: dict[str, Any]) -> dict[str, Any]:
    keys = ("command", "status", "reason", "comm_rounds", "formation_error_max_m", "arrival_spread_s")
    return {k: round(c[k], 3) if isinstance(c[k], float) else c[k] for k in (*keys, "completed_at_s")}


def fly(task: RunTask) -> dict[str, Any]:
    """Fly one run (in its own worker process) and return its row; never raises for the run's sake."""
    signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, task.timeout_s)
    # the backstop for a run stuck in C code: the kernel ends the process, the pool notices
    cpu = int(task.timeout_s * 1.5) + 60
    resource.setrlimit(resource.RLIMIT_CPU, (cpu, cpu + 10))
    row: dict[str, Any] = asdict(task)
    del row["timeout_s"], row["max_time_s"]
    t0 = time.perf_counter()
    try:
        sc = scenario(task.scene, task.level)
        options = RunOptions(
            seed=task.seed, hold_s=task.hold_s, max_time_s=task.max_time_s, airframe=task.airframe
        )
        run = LockstepRun(sc, options)
        if task.scene == "preempt":
            run.schedule(PREEMPT_AT_S, _preempt)
        run.run()
        report = build_report(run, sc.name, time.perf_counter() - t0)
        row.update(
            wall_s=round(report["wall_time_s"], 2),
            sim_s=round(report["sim_time_s"], 1),
            exception=None,
            companion_errors=report["companion_errors"],
            commands=[_command(c) for c in report["commands"]],
            min_separation_m=report["min_separation_m"],
            collisions=report["collisions"],
            obstacle_violations=report["obstacle_violations"],
            min_obstacle_clearance_m=report["min_obstacle_clearance_m"],
            network=report["network"],
            fence_breaches=sum(node.endpoint.fence_breaches for node in run.nodes),
        )
    except (Exception, RunTimeout) as exc:  # recorded, and the sweep goes on
        row.update(wall_s=round(time.perf_counter() - t0, 2), exception=exception_info(exc))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
    return row
