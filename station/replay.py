"""Replay timelines: what the ground station knew of a flight, resampled at a fixed rate, with the
state of every command and the swarm's figures at each sample.

Pure: the shells (gcs.replay_read, gcs.replay_sources) decode the tlogs and read the store or a
run folder's report; this module only resamples, converts and measures.

- `Grid`: the sample instants, `SAMPLE_HZ` over the flight, coarser when the flight is so long
  or the swarm so large that more than `MAX_AIRCRAFT_SAMPLES` aircraft-samples would be needed.
- `TrackBuilder`: one aircraft's decoded states (`Known`) in time order -> its state at every
  sample, the last known value held (nothing before the first), and the age of its newest
  message then.
- `CommandHistory`: one command's rows (the Commands panel's fields) from the instant each
  held; `commands_at` gives the panel at an instant, newest first; `run_commands` builds them
  from a run folder's report.json (`ReportedCommand`), the ground station's shell from its store.
- `build_timeline`: tracks, commands and the flight's setting -> `Timeline` (x/y in the local
  plane around the origin, the figures of every sample, the overlay's changes), `to_json()`
  the document GET /api/replay/flights/{flight} serves (docs/gcs.md, "Replay").

The figures are the live ground station's (gcs.runner: station.figures.instant_figures): the
closest pair among the airborne members, the formation error among those the flight command in
effect (`station.ground.flight_after`, the same rule the live station follows) was sent to and
the swarm controls, against its formation. Unlike the live station, a member whose link was
stale at the instant (no message for `LINK_TIMEOUT_S`) is left out: its position is frozen.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np

from companion.net.commands import Avoid, CommandSpec, Faults, Order
from companion.net.kinds import CommandState
from station.figures import InstantFigures, ground_velocity, instant_figures
from station.ground import FlightInEffect, flight_after
from station.scenario import Origin
from station.separation import SeparationMonitor
from vehicle.geo import LocalFrame

SAMPLE_HZ = 2.0  # samples a second per aircraft
# The most aircraft-samples a timeline holds: 50 aircraft for 2 hours at 2 Hz (about 30 MB of
# JSON: an hour of 50 measured 14.8 MB, 1.2 MB gzipped); a longer flight or a larger swarm is
# sampled more coarsely.
MAX_AIRCRAFT_SAMPLES = 720_000
LINK_TIMEOUT_S = 3.0  # as the live ground station's default: older telemetry is stale
RECENT_COMMANDS = 20  # command rows at an instant, newest first (the live frame's)
TIMELINE_VERSION = 1
# states a command is in once it was sent (a flight command then sets what the swarm flies)
_SENT = frozenset({CommandState.SENT, CommandState.PLANNING, CommandState.EXECUTING, CommandState.DONE})
Source = Literal["run", "ground-station"]


@dataclass(frozen=True, slots=True)
class Grid:
    """The sample instants: `start_unix_s + k * dt_s` for k in 0..count-1 (scenario time 0 at k 0)."""

    start_unix_s: float
    dt_s: float
    count: int

    @staticmethod
    def spanning(
        start_unix_s: float,
        end_unix_s: float,
        aircraft: int,
        rate_hz: float = SAMPLE_HZ,
        budget: int = MAX_AIRCRAFT_SAMPLES,
    ) -> Grid:
        """Samples over [start, end] at `rate_hz`, or fewer, evenly spaced, so that `aircraft`
        tracks hold at most `budget` samples together."""
        duration = max(end_unix_s - start_unix_s, 0.0)
        dt = 1.0 / rate_hz
        count = math.floor(duration / dt + 1e-9) + 1
        most = max(budget // max(aircraft, 1), 2)
        if count > most:
            count = most
            dt = duration / (count - 1)
        return Grid(start_unix_s, dt, count)

    def unix_s(self, k: int) -> float:
        return self.start_unix_s + k * self.dt_s

    def t_s(self, k: int) -> float:
        """Scenario seconds of sample k."""
        return k * self.dt_s

    @property
    def end_unix_s(self) -> float:
        return self.unix_s(self.count - 1)


@dataclass(frozen=True, slots=True)
class Known:
    """What the ground station knew of one aircraft at an instant (the fields of its aircraft
    row that a replay shows; `home` for the origin when the flight has none)."""

    lat: float | None = None
    lon: float | None = None
    alt_msl_m: float | None = None
    alt_m: float | None = None
    heading_deg: float | None = None
    airspeed_mps: float | None = None
    groundspeed_mps: float | None = None
    mode: str | None = None
    armed: bool = False
    control: str | None = None
    home: Origin | None = None


@dataclass(frozen=True, slots=True)
class Track:
    """One aircraft at every sample of a grid: its state (None before anything was known) and
    the Unix time of its newest message then (None before the first)."""

    aircraft_id: int
    member: bool
    known: tuple[Known | None, ...]
    last_seen_unix_s: tuple[float | None, ...]

    def first_home(self) -> Origin | None:
        return next((k.home for k in self.known if k is not None and k.home is not None), None)


class TrackBuilder:
    """Resamples one aircraft's decoded states onto a grid, holding the last one. Drive it in
    time order: `seen(unix_s)` for every message (what the link's age counts), and before taking
    a new state stamped `unix_s`, `hold(the state before it, unix_s)`, which fills every sample
    earlier than that stamp; `finish(the last state)` fills the rest."""

    def __init__(self, aircraft_id: int, grid: Grid, member: bool = True) -> None:
        self.aircraft_id = aircraft_id
        self.member = member
        self.grid = grid
        self._known: list[Known | None] = []
        self._newest: list[float] = [
            -math.inf
        ] * grid.count  # per sample: the newest message since the one before

    def sample_of(self, unix_s: float) -> int:
        """The first sample at or after `unix_s` (the first one it can show), `count` after the end."""
        g = self.grid
        if unix_s <= g.start_unix_s:
            return 0
        k = math.ceil((unix_s - g.start_unix_s) / g.dt_s - 1e-9) if g.dt_s > 0 else g.count
        return min(max(k, 0), g.count)

    def seen(self, unix_s: float) -> None:
        k = self.sample_of(unix_s)
        if k < self.grid.count and unix_s > self._newest[k]:
            self._newest[k] = unix_s

    def next_unix_s(self) -> float:
        """The instant of the first sample still waiting for its state (infinity: none is)."""
        k = len(self._known)
        return self.grid.unix_s(k) if k < self.grid.count else math.inf

    def pending_before(self, unix_s: float) -> bool:
        """Whether some sample earlier than `unix_s` still waits for its state."""
        k = len(self._known)
        return k < self.grid.count and self.grid.unix_s(k) < unix_s

    def hold(self, known: Known | None, before_unix_s: float) -> None:
        """`known` at every sample still open before `before_unix_s`."""
        grid = self.grid
        while len(self._known) < grid.count and grid.unix_s(len(self._known)) < before_unix_s:
            self._known.append(known)

    def finish(self, known: Known | None) -> Track:
        self.hold(known, math.inf)
        seen: list[float | None] = []
        newest = -math.inf
        for stamp in self._newest:
            newest = max(newest, stamp)
            seen.append(None if newest == -math.inf else newest)
        return Track(self.aircraft_id, self.member, tuple(self._known), tuple(seen))


@dataclass(frozen=True, slots=True)
class CommandRow:
    """A command as the Commands panel shows it, from `t_s` (scenario seconds) on."""

    t_s: float
    status: str
    reason: str = ""
    queued_behind: int | None = None
    comm_rounds: int | None = None
    planned_arrival_s: float | None = None
    members: tuple[int, ...] = ()
    reporting_aircraft: int | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "t_s": _round(self.t_s, 2),
            "status": self.status,
            "reason": self.reason,
            "queued_behind": self.queued_behind,
            "comm_rounds": self.comm_rounds,
            "planned_arrival_s": self.planned_arrival_s,
            "members": list(self.members),
            "reporting_aircraft": self.reporting_aircraft,
        }


@dataclass(frozen=True, slots=True)
class CommandHistory:
    """One command over the flight: its rows in time order (the first: when it appeared) and
    its typed command (None for a `start` record, or a body that no longer parses)."""

    id: int
    kind: str
    scenario_id: str | None
    rows: tuple[CommandRow, ...]
    spec: CommandSpec | None = None

    @property
    def created_s(self) -> float:
        return self.rows[0].t_s

    def at(self, t_s: float) -> CommandRow | None:
        """The row that held at `t_s`; None before the command existed."""
        k = bisect.bisect_right([r.t_s for r in self.rows], t_s)
        return self.rows[k - 1] if k else None

    def sent(self) -> CommandRow | None:
        """The first row in which it was out with the swarm (sent, planning, executing, done), or
        None if it never was (one that failed as it went out, undelivered, changed nothing)."""
        return next((row for row in self.rows if row.status in _SENT), None)

    def frame_row(self, t_s: float) -> dict[str, Any] | None:
        """The live frame's command row at `t_s` (gcs.api.routes.telemetry.command_row)."""
        row = self.at(t_s)
        if row is None:
            return None
        return {
            "id": self.id,
            "kind": self.kind,
            "status": row.status,
            "reason": row.reason,
            "queued_behind": row.queued_behind,
            "comm_rounds": row.comm_rounds,
            "planned_arrival_s": row.planned_arrival_s,
            "members": list(row.members),
            "reporting_aircraft": row.reporting_aircraft,
            "scenario_id": self.scenario_id,
        }

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "kind": self.kind,
            "scenario_id": self.scenario_id,
            "rows": [r.to_json() for r in self.rows],
        }


def commands_at(
    commands: Iterable[CommandHistory], t_s: float, limit: int = RECENT_COMMANDS
) -> list[dict[str, Any]]:
    """The Commands panel at `t_s`: the newest `limit` commands that existed then, newest first."""
    existing = sorted((c for c in commands if c.created_s <= t_s), key=lambda c: (c.created_s, c.id))
    rows = [c.frame_row(t_s) for c in reversed(existing[-limit:])]
    return [r for r in rows if r is not None]


def flights_in_effect(commands: Sequence[CommandHistory]) -> list[tuple[float, FlightInEffect]]:
    """(scenario s, what the swarm flies from then) for every flight command sent, in send
    order, as the live station folds them (`flight_after`); faults and start records change
    no flight."""
    sent: list[tuple[float, int, CommandHistory, CommandRow]] = []
    for c in commands:
        row = c.sent()
        if row is not None and c.spec is not None and not isinstance(c.spec, Faults):
            sent.append((row.t_s, c.id, c, row))
    out: list[tuple[float, FlightInEffect]] = []
    flight: FlightInEffect | None = None
    for t_s, _, c, row in sorted(sent, key=lambda s: (s[0], s[1])):
        assert c.spec is not None
        flight = flight_after(flight, Order(c.id, c.spec, t_s, row.members))
        out.append((t_s, flight))
    return out


def overlay_changes(
    base: dict[str, Any], commands: Iterable[CommandHistory]
) -> list[tuple[float, dict[str, Any]]]:
    """The map overlay over the flight: the scenario's from the start, then each avoid command
    posted on its own (not a timeline entry) replaces area and obstacles from when it was
    posted, as the live REST route does."""
    out = [(0.0, base)]
    for c in sorted(commands, key=lambda c: (c.created_s, c.id)):
        if c.scenario_id is None and isinstance(c.spec, Avoid):
            area = c.spec.area.model_dump(mode="json")
            obstacles = [o.model_dump(mode="json") for o in c.spec.obstacles]
            out.append((c.created_s, {**out[-1][1], "area": area, "obstacles": obstacles}))
    return out


@dataclass(frozen=True, slots=True)
class Setting:
    """What a flight was flown in, beside its telemetry and commands."""

    flight: str
    name: str
    source: Source
    origin: Origin | None  # the scenario's; None: the first home an aircraft reported
    overlay: dict[str, Any] = field(default_factory=lambda: {"area": None, "obstacles": [], "geofence": None})
    safe_distance_m: float = 50.0
    vertical_separation_m: float = 30.0
    swarm_clock: bool = True  # scenario seconds are the swarm clock's (lockstep); False: unknown


@dataclass(frozen=True, slots=True)
class Series:
    """One aircraft's columns: a value per sample (None: not known), and the discrete fields as
    [sample, value] changes."""

    id: int
    member: bool
    x_m: list[float | None]
    y_m: list[float | None]
    alt_m: list[float | None]
    heading_deg: list[float | None]
    airspeed_mps: list[float | None]
    groundspeed_mps: list[float | None]
    last_seen_s: list[float | None]  # age of its newest message at the sample
    mode: list[tuple[int, str | None]]
    armed: list[tuple[int, bool | None]]
    control: list[tuple[int, str | None]]

    def to_json(self) -> dict[str, Any]:
        return {
            "id": self.id,
            "member": self.member,
            "x_m": self.x_m,
            "y_m": self.y_m,
            "alt_m": self.alt_m,
            "heading_deg": self.heading_deg,
            "airspeed_mps": self.airspeed_mps,
            "groundspeed_mps": self.groundspeed_mps,
            "last_seen_s": self.last_seen_s,
            "mode": [list(c) for c in self.mode],
            "armed": [list(c) for c in self.armed],
            "control": [list(c) for c in self.control],
        }


@dataclass(frozen=True, slots=True)
class Timeline:
    """A flight ready to replay (see the module docstring; `to_json` is the served document)."""

    setting: Setting
    grid: Grid
    origin: Origin | None
    origin_source: Literal["scenario", "home"] | None
    aircraft: list[Series]
    commands: list[CommandHistory]
    overlays: list[tuple[float, dict[str, Any]]]
    figures: list[InstantFigures]
    figure_command: list[int | None]  # the flight command in effect at each sample

    def figures_at(self, k: int) -> dict[str, Any]:
        """Sample k's figures as a live telemetry frame carries them (`figures`)."""
        s = self.setting
        return {
            **self.figures[k].report(),
            "safe_distance_m": s.safe_distance_m,
            "vertical_separation_m": s.vertical_separation_m,
            "command_id": self.figure_command[k],
        }

    def to_json(self) -> dict[str, Any]:
        s, g = self.setting, self.grid
        columns: dict[str, list[Any]] = {
            "formation_error_max_m": [_round(f.formation_error_max_m, 2) for f in self.figures],
            "formation_error_rms_m": [_round(f.formation_error_rms_m, 2) for f in self.figures],
            "closest_pair": [None if f.closest_pair is None else list(f.closest_pair) for f in self.figures],
            "horizontal_m": [_round(f.horizontal_m, 1) for f in self.figures],
            "vertical_m": [_round(f.vertical_m, 1) for f in self.figures],
            "ratio": [_round(f.ratio, 3) for f in self.figures],
            "command_id": list(self.figure_command),
        }
        return {
            "version": TIMELINE_VERSION,
            "flight": s.flight,
            "name": s.name,
            "source": s.source,
            "start_unix_s": g.start_unix_s,
            "dt_s": g.dt_s,
            "count": g.count,
            "duration_s": g.t_s(g.count - 1),
            "swarm_clock": s.swarm_clock,
            "origin": None if self.origin is None else self.origin.model_dump(),
            "origin_source": self.origin_source,
            "safe_distance_m": s.safe_distance_m,
            "vertical_separation_m": s.vertical_separation_m,
            "overlays": [{"t_s": _round(t, 2), "overlay": o} for t, o in self.overlays],
            "aircraft": [a.to_json() for a in self.aircraft],
            "commands": [c.to_json() for c in sorted(self.commands, key=lambda c: c.id)],
            "figures": columns,
        }


def _round(value: float | None, digits: int) -> float | None:
    """JSON-sized numbers (strict JSON: a non-finite one is null)."""
    if value is None or not math.isfinite(value):
        return None
    return round(value, digits)


def _changes(values: Iterable[Any]) -> list[tuple[int, Any]]:
    out: list[tuple[int, Any]] = []
    for k, v in enumerate(values):
        if not out or out[-1][1] != v:
            out.append((k, v))
    return out


def _origin_of(
    setting: Setting, tracks: Sequence[Track]
) -> tuple[Origin | None, Literal["scenario", "home"] | None]:
    if setting.origin is not None:
        return setting.origin, "scenario"
    for track in sorted(tracks, key=lambda t: t.aircraft_id):  # the live station: the first aircraft's home
        home = track.first_home()
        if home is not None:
            return home, "home"
    return None, None


def _series(
    track: Track, grid: Grid, frame: LocalFrame | None
) -> tuple[Series, list[tuple[float, float] | None]]:
    xy: list[tuple[float, float] | None] = []
    for k in track.known:
        if frame is None or k is None or k.lat is None or k.lon is None:
            xy.append(None)
        else:
            xy.append(frame.to_local(k.lat, k.lon))
    known = track.known

    def column(name: str, digits: int) -> list[float | None]:
        return [None if k is None else _round(getattr(k, name), digits) for k in known]

    ages = [
        None if seen is None else _round(max(grid.unix_s(i) - seen, 0.0), 1)
        for i, seen in enumerate(track.last_seen_unix_s)
    ]
    series = Series(
        id=track.aircraft_id,
        member=track.member,
        x_m=[None if p is None else _round(p[0], 1) for p in xy],
        y_m=[None if p is None else _round(p[1], 1) for p in xy],
        alt_m=column("alt_m", 1),
        heading_deg=column("heading_deg", 0),
        airspeed_mps=column("airspeed_mps", 1),
        groundspeed_mps=column("groundspeed_mps", 1),
        last_seen_s=ages,
        mode=_changes(None if k is None else k.mode for k in known),
        armed=_changes(None if k is None else k.armed for k in known),
        control=_changes(None if k is None else k.control for k in known),
    )
    return series, xy


def build_timeline(
    setting: Setting, grid: Grid, tracks: Sequence[Track], commands: Sequence[CommandHistory]
) -> Timeline:
    """The flight's timeline (see the module docstring): every track on `grid`, the commands'
    rows, the overlay's changes, and the figures of each sample."""
    origin, origin_source = _origin_of(setting, tracks)
    frame = None if origin is None else LocalFrame(origin.lat, origin.lon)
    ordered = sorted(tracks, key=lambda t: t.aircraft_id)
    built = [_series(t, grid, frame) for t in ordered]
    flights = flights_in_effect(commands)
    flight_times = [t for t, _ in flights]
    monitor = SeparationMonitor(setting.safe_distance_m, setting.vertical_separation_m)
    minimums = (setting.safe_distance_m, setting.vertical_separation_m)
    figures: list[InstantFigures] = []
    figure_command: list[int | None] = []
    for k in range(grid.count):
        t_s, now = grid.t_s(k), grid.unix_s(k)
        j = bisect.bisect_right(flight_times, t_s)
        flight = flights[j - 1][1] if j else None
        ids: list[int] = []
        rows: list[tuple[float, float, float]] = []
        velocities: list[tuple[float, float]] = []
        swarm: list[bool] = []
        for track, (_, xy) in zip(ordered, built, strict=True):
            known, seen, p = track.known[k], track.last_seen_unix_s[k], xy[k]
            if not track.member or known is None or p is None or not known.armed or known.alt_msl_m is None:
                continue
            if seen is None or now - seen > LINK_TIMEOUT_S:
                continue  # stale: the position is the one it had when it fell silent
            ids.append(track.aircraft_id)
            rows.append((p[0], p[1], known.alt_msl_m))
            velocities.append(ground_velocity(known.groundspeed_mps, known.heading_deg))
            swarm.append(known.control in (None, "swarm"))
        positions = np.array(rows, dtype=float).reshape(-1, 3)
        v = np.array(velocities, dtype=float).reshape(-1, 2)
        pairs = monitor.observe(t_s, ids, positions)
        closest = instant_figures(ids, positions, v, None, pairs, *minimums)
        if flight is not None and flight.formation is not None:
            flown = np.array([i in flight.members and s for i, s in zip(ids, swarm, strict=True)], dtype=bool)
            flown_ids = [i for i, f in zip(ids, flown, strict=True) if f]
            shape = instant_figures(flown_ids, positions[flown], v[flown], flight.formation, None, *minimums)
            closest = replace(
                closest,
                formation_error_max_m=shape.formation_error_max_m,
                formation_error_rms_m=shape.formation_error_rms_m,
            )
        figures.append(closest)
        figure_command.append(None if flight is None else flight.command_id)
    return Timeline(
        setting=setting,
        grid=grid,
        origin=origin,
        origin_source=origin_source,
        aircraft=[series for series, _ in built],
        commands=list(commands),
        overlays=overlay_changes(setting.overlay, commands),
        figures=figures,
        figure_command=figure_command,
    )


# ---------------------------------------------------------------------- a run folder's commands
_TERMINAL = frozenset(
    s.value for s in (CommandState.DONE, CommandState.FAILED, CommandState.SUPERSEDED, CommandState.CANCELLED)
)


@dataclass(frozen=True, slots=True)
class ReportedCommand:
    """One entry of report.json's `commands` (swarm/report.py), the fields a replay uses."""

    command: str
    status: str
    reason: str = ""
    comm_rounds: int | None = None
    members: tuple[int, ...] = ()
    started_at_s: float | None = None
    completed_at_s: float | None = None

    @staticmethod
    def from_json(entry: Mapping[str, Any]) -> ReportedCommand:
        """The entry as report.json has it; a field missing or of another type reads as unknown."""
        rounds, members = entry.get("comm_rounds"), entry.get("members")
        return ReportedCommand(
            command=str(entry.get("command")),
            status=str(entry.get("status")),
            reason=str(entry.get("reason") or ""),
            comm_rounds=rounds if isinstance(rounds, int) and not isinstance(rounds, bool) else None,
            members=tuple(m for m in members if isinstance(m, int)) if isinstance(members, list) else (),
            started_at_s=_float(entry.get("started_at_s")),
            completed_at_s=_float(entry.get("completed_at_s")),
        )


def run_commands(
    reported: Sequence[ReportedCommand],
    sim_time_s: float,
    entries: Sequence[CommandSpec] | None = None,
    scenario_id: str | None = None,
) -> list[CommandHistory]:
    """The commands of a `swarm run` folder from report.json's `commands` (those that were
    issued, in issue order) and, when the scenario is known, its expanded timeline
    (`station.ground.timeline_of`: `entries`, the network faults first when it has them).

    The report keeps no intermediate states, so each command is `queued` (behind the one before
    it) from 0, then in its state at the end of the run (`executing` while it would be final) from
    `started_at_s`, then final from `completed_at_s` (a superseded or cancelled one: from the next
    command's start). With the scenario the ids are the ground station's (the `start` record 1,
    then the entries in order) and the start record, the faults command and entries never
    issued are rows too; without it the reported commands are numbered from 1 and no formation
    is known."""
    if entries is None:
        matched: list[tuple[CommandSpec | None, ReportedCommand | None, str]] = [
            (None, c, c.command) for c in reported
        ]
        first_id = 1
    else:
        matched = _match(reported, entries)
        first_id = 2
    starts = [None if c is None else c.started_at_s for _, c, _ in matched]
    out: list[CommandHistory] = []
    previous: int | None = None
    for k, (spec, c, kind) in enumerate(matched):
        command_id = first_id + k
        rows = [CommandRow(0.0, CommandState.QUEUED.value, queued_behind=previous)]
        if isinstance(spec, Faults):  # the lockstep medium takes it at once
            rows.append(CommandRow(0.0, CommandState.DONE.value))
        elif c is not None:
            rows += _reported_rows(c, _next_start(starts, k), sim_time_s)
        out.append(CommandHistory(command_id, kind, scenario_id, tuple(rows), spec))
        if not isinstance(spec, Faults):
            previous = command_id
    if entries is not None:
        out.insert(0, _start_record(out, scenario_id))
    return out


def _float(value: Any) -> float | None:
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    return float(value) if ok else None


def _next_start(starts: Sequence[float | None], k: int) -> float | None:
    mine = starts[k]
    return next((s for s in starts[k + 1 :] if s is not None and (mine is None or s >= mine)), None)


def _match(
    reported: Sequence[ReportedCommand], entries: Sequence[CommandSpec]
) -> list[tuple[CommandSpec | None, ReportedCommand | None, str]]:
    """Each timeline entry with its reported command (the report lists the issued ones, in issue
    order: an entry never issued has none)."""
    out: list[tuple[CommandSpec | None, ReportedCommand | None, str]] = []
    left = list(reported)
    for spec in entries:
        c = None
        if not isinstance(spec, Faults) and left and left[0].command == spec.command:
            c = left.pop(0)
        out.append((spec, c, spec.command))
    return out


def _reported_rows(c: ReportedCommand, next_start: float | None, end_s: float) -> list[CommandRow]:
    started = c.started_at_s
    final = CommandRow(
        0.0,
        c.status,
        reason=c.reason,
        comm_rounds=c.comm_rounds,
        members=c.members,
        reporting_aircraft=len(c.members) if c.members else None,
    )
    rows: list[CommandRow] = []
    if started is not None:
        running = CommandState.EXECUTING.value if c.status in _TERMINAL else c.status
        rows.append(CommandRow(started, running, members=c.members))
    if c.status in _TERMINAL:
        ended = c.completed_at_s
        if ended is None:
            ended = next_start if next_start is not None else end_s
        rows.append(replace(final, t_s=max(ended, started or 0.0)))
    elif started is None and c.status != CommandState.QUEUED:
        rows.append(final)
    return rows


def _start_record(entries: Sequence[CommandHistory], scenario_id: str | None) -> CommandHistory:
    """The `start` record (id 1): executing from 0 until every entry has ended, then done, or
    failed with the first failed entry's reason (station.ground)."""
    rows = [CommandRow(0.0, CommandState.EXECUTING.value)]
    finals = [c.rows[-1] for c in entries]
    if entries and all(r.status in _TERMINAL for r in finals):
        failed = [(c, r) for c, r in zip(entries, finals, strict=True) if r.status == CommandState.FAILED]
        ended = max(r.t_s for r in finals)
        if failed:
            c, r = failed[0]
            reason = f"command {c.id} ({c.kind}): {r.reason}"
            rows.append(CommandRow(ended, CommandState.FAILED.value, reason=reason))
        else:
            rows.append(CommandRow(ended, CommandState.DONE.value))
    return CommandHistory(1, "start", scenario_id, tuple(rows))
