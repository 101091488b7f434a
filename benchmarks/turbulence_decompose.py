"""Where the formation error in turbulence comes from: one run recorded and decomposed.

Flies a scenario in the lockstep runtime (as `swarm run` does) and records every aircraft at
2 Hz: true position and altitude, airspeed and groundspeed, its companion's slot, planned and
measured arrival and the airspeed it commands. Then, for each command's hold (completion to
completion + hold), the formation error as the report measures it (the target shape fitted by
least squares to the true positions) is split per aircraft into along-track and cross-track
components in the formation frame, with the vertical error (altitude - formation altitude)
beside it; and the arrival of each aircraft is compared with the plan's.

    PYTHONPATH=. .venv/bin/python benchmarks/turbulence_decompose.py SCENARIO [--seed S] [--hold 30]
        [--json OUT]

Prints one table per command (RMS over the hold: along, cross, vertical, total; and the
worst aircraft), the arrival table (late/early per aircraft, fraction of the route flown at
the airspeed limit) and a JSON summary (`--json` writes the raw samples too).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from companion.flight import FlightTuning
from companion.planning.formations import slot_offsets, to_plane
from companion.planning.geometry import unit
from companion.swarm_plan import formation_spec
from station.scenario import load_scenario
from swarm import lockstep
from swarm.lockstep import LockstepRun, RunOptions
from swarm.report import build_report

SAMPLE_EVERY = 5  # ticks (0.1 s): 2 Hz


@dataclass(slots=True)
class Sample:
    t: float
    command: int  # index of the record in effect (-1: none)
    xy: np.ndarray  # (n, 2)
    alt: np.ndarray  # (n,)
    vel: np.ndarray  # (n, 2)
    airspeed: np.ndarray
    groundspeed: np.ndarray
    cmd_airspeed: np.ndarray
    slot: np.ndarray  # (n, 2) the companion's slot now (NaN before arrival)
    alt_target: np.ndarray  # the altitude the companion says the autopilot flies to (offset)


@dataclass(slots=True)
class Recorder:
    samples: list[Sample] = field(default_factory=list)
    arrivals: dict[tuple[int, int], tuple[float, float | None]] = field(default_factory=dict)
    tick: int = 0

    def observe(self, run: LockstepRun, t: float) -> None:
        self.tick += 1
        command = len(run.records) - 1
        for n in run.nodes:
            f = n.agent.pilot.flight
            if f is not None and command >= 0:
                self.arrivals[(command, n.id)] = (f.arrival_s, f.arrived_at_s)
        if self.tick % SAMPLE_EVERY:
            return
        k = len(run.nodes)
        xy, alt, vel = np.full((k, 2), np.nan), np.full(k, np.nan), np.full((k, 2), np.nan)
        air, gnd, cmd = np.full(k, np.nan), np.full(k, np.nan), np.full(k, np.nan)
        slot, alt_t = np.full((k, 2), np.nan), np.full(k, np.nan)
        for i, n in enumerate(run.nodes):
            s = n.aircraft.state()
            if not s.in_air:
                continue
            xy[i] = run.frame.to_local(s.lat_deg, s.lon_deg)
            alt[i] = s.alt_rel_m
            vel[i] = (s.ve_mps, s.vn_mps)
            air[i], gnd[i] = s.airspeed_mps, s.groundspeed_mps
            pilot = n.agent.pilot
            cmd[i] = pilot._airspeed_cmd  # a measurement, not a dependency
            f = pilot.flight
            if f is not None and f.arrived_at_s is not None:
                slot[i] = f.slot_at(t)
            target = pilot.altitude_target_m()
            alt_t[i] = np.nan if target is None else target
        self.samples.append(Sample(t, command, xy, alt, vel, air, gnd, cmd, slot, alt_t))


def fly(
    scenario_path: str, seed: int, hold_s: float, tuning: dict[str, float]
) -> tuple[LockstepRun, Recorder]:
    scenario = load_scenario(scenario_path)
    if tuning:  # every companion of the run flies these FlightTuning fields (an experiment)
        lockstep.FlightTuning = functools.partial(FlightTuning, **tuning)  # type: ignore[misc]
    run = LockstepRun(scenario, RunOptions(seed=seed, hold_s=hold_s))
    rec = Recorder()
    step = run._step_swarm

    def recorded(t: float) -> None:
        step(t)
        rec.observe(run, t)

    run._step_swarm = recorded  # type: ignore[method-assign]
    run.run()
    return run, rec


def fitted_residuals(xy: np.ndarray, shape_rel: np.ndarray) -> np.ndarray:
    """(n, 2) aircraft minus its fitted slot (station.figures.formation_errors, as vectors)."""
    centred = xy - xy.mean(axis=0)
    rel_c = shape_rel - shape_rel.mean(axis=0)
    cost = np.hypot(centred[:, None, 0] - rel_c[None, :, 0], centred[:, None, 1] - rel_c[None, :, 1])
    rows, cols = linear_sum_assignment(cost)
    slots = np.empty_like(xy)
    slots[rows] = shape_rel[cols]
    shift = (xy - slots).mean(axis=0)
    return xy - slots - shift


def decompose(run: LockstepRun, rec: Recorder, hold_s: float) -> list[dict[str, Any]]:
    """Per command: the hold's fitted error split into along, cross and vertical, per aircraft."""
    out = []
    altitude = run.scenario.aircraft.altitude_m
    for ci, record in enumerate(run.records):
        done = record.completed_at_s
        if done is None or record.formation is None:
            continue
        members = [i for i, n in enumerate(run.nodes) if n.id in record.members]
        spec = formation_spec(record.formation)
        rows: list[tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        for s in rec.samples:
            if not done <= s.t <= done + hold_s:
                continue
            xy, vel = s.xy[members], s.vel[members]
            if np.isnan(xy).any():
                continue
            heading = record.formation.heading_deg
            if heading is None:
                v = vel.mean(axis=0)
                heading = float(np.degrees(np.arctan2(v[0], v[1])) % 360.0)
            rel = to_plane(slot_offsets(spec, len(xy)), heading)
            res = fitted_residuals(xy, rel)
            fwd, right = unit(heading), unit(heading + 90.0)
            slot_err = s.xy[members] - s.slot[members]  # own slot (common drift included)
            rows.append((s.t, res @ fwd, res @ right, s.alt[members] - altitude, slot_err @ fwd))
        if not rows:
            continue
        along = np.array([r[1] for r in rows])
        cross = np.array([r[2] for r in rows])
        vert = np.array([r[3] for r in rows])
        own_along = np.array([r[4] for r in rows])
        total = np.hypot(along, cross)
        per = []
        for j, i in enumerate(members):
            key = (ci, run.nodes[i].id)
            planned, arrived = rec.arrivals.get(key, (math.nan, None))
            per.append(
                {
                    "id": run.nodes[i].id,
                    "along_rms": _rms(along[:, j]),
                    "along_mean": float(np.mean(along[:, j])),
                    "cross_rms": _rms(cross[:, j]),
                    "cross_mean": float(np.mean(cross[:, j])),
                    "vert_rms": _rms(vert[:, j]),
                    "total_rms": _rms(total[:, j]),
                    "total_max": float(total[:, j].max()),
                    "own_along_mean": float(np.nanmean(own_along[:, j])),
                    "late_s": (arrived - planned) if arrived is not None else None,
                }
            )
        out.append(
            {
                "command": record.command,
                "completed_at_s": done,
                "along_rms": _rms(along),
                "cross_rms": _rms(cross),
                "vert_rms": _rms(vert),
                "total_rms": _rms(total),
                "total_max": float(total.max()),
                "aircraft": per,
                "arrival": arrival_table(run, rec, ci, members),
            }
        )
    return out


def arrival_table(run: LockstepRun, rec: Recorder, ci: int, members: list[int]) -> dict[str, Any]:
    """How late each aircraft was, and how much of the route it flew at an airspeed limit."""
    v = run.kin.speed_mps
    late: dict[int, float | None] = {}
    saturated: dict[int, float] = {}
    air_minus_cmd: dict[int, float] = {}
    for i in members:
        nid = run.nodes[i].id
        planned, arrived = rec.arrivals.get((ci, nid), (math.nan, None))
        late[nid] = None if arrived is None else arrived - planned
        route = [s for s in rec.samples if s.command == ci and np.isnan(s.slot[i, 0]) and s.t <= planned]
        cmds = np.array([s.cmd_airspeed[i] for s in route])
        airs = np.array([s.airspeed[i] for s in route])
        ok = np.isfinite(cmds) & np.isfinite(airs)
        saturated[nid] = float(np.mean(np.abs(cmds[ok] - v) >= 3.95)) if ok.any() else math.nan
        air_minus_cmd[nid] = _rms(airs[ok] - cmds[ok]) if ok.any() else math.nan
    times = [x for x in late.values() if x is not None]
    return {
        "spread_s": (max(times) - min(times)) if times else None,
        "late_s": late,
        "saturated_fraction": saturated,
        "airspeed_minus_command_rms": air_minus_cmd,
    }


def _rms(a: np.ndarray) -> float:
    a = np.asarray(a, dtype=float)
    a = a[np.isfinite(a)]
    return float(np.sqrt(np.mean(a * a))) if len(a) else math.nan


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scenario")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--hold", type=float, default=30.0)
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--tune", action="append", default=[], help="FlightTuning field=value (repeatable)")
    a = p.parse_args()
    tuning = {k: float(v) for k, v in (t.split("=", 1) for t in a.tune)}
    run, rec = fly(a.scenario, a.seed, a.hold, tuning)
    result = decompose(run, rec, a.hold)
    report = build_report(run, run.scenario.name, 0.0)
    sep = report["separation"]
    print(
        f"run: min separation {report['min_separation_m']:.1f} m, violations {sep['violations']}, "
        + ", ".join(
            f"{c['command']} {c['status']} spread {c['arrival_spread_s']} "
            f"rms {c['hold_formation_error_rms_m']} max {c['hold_formation_error_max_m']} "
            f"at-completion max {c['formation_error_max_m']}"
            for c in report["commands"]
        )
    )
    for c in result:
        print(
            f"{c['command']}: hold RMS along {c['along_rms']:.2f} cross {c['cross_rms']:.2f} "
            f"vert {c['vert_rms']:.2f} total {c['total_rms']:.2f} max {c['total_max']:.2f} m; "
            f"arrival spread {c['arrival']['spread_s']}"
        )
        for r in c["aircraft"]:
            sat = c["arrival"]["saturated_fraction"][r["id"]]
            am = c["arrival"]["airspeed_minus_command_rms"][r["id"]]
            late = r["late_s"]
            print(
                f"  {r['id']:3d} along {r['along_rms']:6.2f} ({r['along_mean']:+6.2f}) "
                f"cross {r['cross_rms']:6.2f} ({r['cross_mean']:+6.2f}) vert {r['vert_rms']:5.2f} "
                f"max {r['total_max']:6.2f} own-slot along {r['own_along_mean']:+6.2f} "
                f"late {late if late is None else round(late, 2)} sat {sat:.2f} air-cmd {am:.2f}"
            )
    if a.json is not None:
        raw = [
            {
                "t": s.t,
                "command": s.command,
                "xy": s.xy.tolist(),
                "alt": s.alt.tolist(),
                "airspeed": s.airspeed.tolist(),
                "groundspeed": s.groundspeed.tolist(),
                "cmd_airspeed": s.cmd_airspeed.tolist(),
                "slot": s.slot.tolist(),
            }
            for s in rec.samples
        ]
        a.json.write_text(json.dumps({"summary": result, "report": report, "samples": raw}, allow_nan=True))


if __name__ == "__main__":
    main()
