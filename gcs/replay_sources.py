"""Where replays come from: the flights this ground station recorded (each scenario start in its
store, with its tlogs) and a `swarm run` output folder (report.json, scenario.json, tlogs/).

Both list their flights (`FlightEntry`) and build a flight's timeline (`station.replay`) as
JSON bytes in a worker thread, never on the event loop. A built timeline is kept for the next
request while the files it was read from are unchanged (a finished flight is built once; the
flight still being flown is built again as it grows). One build at a time per source: a second
request for the same flight waits for the first and gets its result.

The ground station's flight is the span from one scenario start to the next (the newest: to
its newest telemetry or command change), its commands those with ids from its `start` record
up to the next start's, their states from the store's `command_states`. Its tlog files are
opened on the event loop, where the links write and rotate them (gcs.api.routes.logs.snapshot),
and read up to the sizes they had.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import gzip
import json
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO, Protocol

from fastapi.concurrency import run_in_threadpool

from companion.net.commands import CommandError, CommandSpec, spec_of
from companion.net.kinds import BUS_KINDS, CommandKind
from gcs.api.routes.logs import Snapshot, close, snapshot, tlog_dir
from gcs.api.routes.telemetry import strict_json
from gcs.replay_read import read_track
from gcs.scenario_input import ScenarioInputError, validate_scenario
from gcs.state import GcsState
from gcs.store import CommandRecord, Store
from station.ground import timeline_of
from station.replay import (
    CommandHistory,
    CommandRow,
    Grid,
    ReportedCommand,
    Setting,
    Source,
    Track,
    build_timeline,
    run_commands,
)
from station.scenario import Scenario, ScenarioError, parse_scenario
from vehicle.mavlink.tlog_read import tlog_files, walk

REPORT_FILE = "report.json"
SCENARIO_FILE = "scenario.json"
TLOG_DIR = "tlogs"
RUN_FLIGHT = "run"
START_FLIGHT = re.compile(r"start-(\d{1,18})")
GZIP_LEVEL = 5  # the timeline's numbers shrink about 3x; level 5 is most of level 9's gain at half its time
KEPT_TIMELINES = 3  # built timelines kept per source
TAIL_BYTES = 2048  # the end of a file read for its newest record
_TLOG = re.compile(r"aircraft-(\d{1,3})\.tlog(?:\.\d+)?")


class RunFolderError(ValueError):
    """A directory that is not a `swarm run` output folder (one line: what is missing or bad)."""


@dataclass(frozen=True, slots=True)
class FlightEntry:
    """One flight that can be replayed: its id, what it was, its wall-clock span and the
    aircraft that have telemetry in it. `first_command`/`next_command`: the ids of its commands
    (the ground station's: from its start record up to the next start's)."""

    flight: str
    name: str
    source: Source
    start_unix_s: float
    end_unix_s: float
    aircraft: tuple[int, ...]
    scenario_id: str | None = None
    first_command: int = 0
    next_command: int | None = None

    def to_json(self) -> dict[str, Any]:
        return {
            "flight": self.flight,
            "name": self.name,
            "source": self.source,
            "scenario_id": self.scenario_id,
            "start_unix_s": self.start_unix_s,
            "end_unix_s": self.end_unix_s,
            "duration_s": self.end_unix_s - self.start_unix_s,
            "aircraft": list(self.aircraft),
        }


@dataclass(frozen=True, slots=True)
class TimelineBlob:
    """A built timeline: its JSON, gzipped (browsers take it so), and what it cost."""

    raw: bytes
    gzipped: bytes
    build_s: float
    samples: int  # aircraft-samples


class ReplaySource(Protocol):
    """What the replay routes serve from."""

    async def flights(self) -> list[FlightEntry]: ...

    async def timeline(self, flight: str) -> TimelineBlob | None:
        """The flight's timeline; None for a flight this source does not have."""
        ...


@dataclass(frozen=True, slots=True)
class ReplayService:
    """The app's replay: its source and the token its routes require."""

    source: ReplaySource
    token: str


class _Kept:
    """The last few built timelines, by flight, each with the state of the files it was read from."""

    def __init__(self) -> None:
        self._blobs: dict[str, tuple[Any, TimelineBlob]] = {}

    def get(self, flight: str, key: Any) -> TimelineBlob | None:
        kept = self._blobs.get(flight)
        return kept[1] if kept is not None and kept[0] == key else None

    def put(self, flight: str, key: Any, blob: TimelineBlob) -> None:
        self._blobs.pop(flight, None)
        self._blobs[flight] = (key, blob)
        while len(self._blobs) > KEPT_TIMELINES:
            del self._blobs[next(iter(self._blobs))]


# ---------------------------------------------------------------------- files
def tlog_ids(directory: Path) -> list[int]:
    """The aircraft ids that have a tlog (current or rotated) in `directory`, ascending."""
    if not directory.is_dir():
        return []
    ids = {int(m.group(1)) for p in directory.iterdir() if (m := _TLOG.fullmatch(p.name)) and p.is_file()}
    return sorted(ids)


def _first_stamp_s(file: BinaryIO, size: int) -> float | None:
    file.seek(0)
    records, _ = walk(file.read(min(TAIL_BYTES, size)), final=True)
    return records[0][0] / 1e6 if records else None


def _last_stamp_s(file: BinaryIO, size: int) -> float | None:
    offset = max(size - TAIL_BYTES, 0)
    file.seek(offset)
    records, _ = walk(file.read(size - offset), final=True)
    return records[-1][0] / 1e6 if records else None


def span_of(opened: Snapshot) -> tuple[float, float] | None:
    """(first, last) record stamps of an aircraft's files (oldest first), Unix s; None if empty."""
    first = next((s for f, n in opened if (s := _first_stamp_s(f, n)) is not None), None)
    last = next((s for f, n in reversed(opened) if (s := _last_stamp_s(f, n)) is not None), None)
    return None if first is None or last is None else (first, last)


def _open(paths: Sequence[Path]) -> Snapshot:
    opened: Snapshot = []
    try:
        for path in paths:
            file = path.open("rb")
            opened.append((file, path.stat().st_size))
    except BaseException:
        close(opened)
        raise
    return opened


def _blob(build: Callable[[], dict[str, Any]]) -> TimelineBlob:
    began = time.perf_counter()
    document = build()
    raw = strict_json(document).encode()
    packed = gzip.compress(raw, GZIP_LEVEL, mtime=0)
    samples = document["count"] * len(document["aircraft"])
    return TimelineBlob(raw, packed, time.perf_counter() - began, samples)


def _setting_of(
    scenario: Scenario | None, flight: str, name: str, source: Source, swarm_clock: bool
) -> Setting:
    """The flight's origin, overlay and separation minimums from its scenario (defaults without)."""
    if scenario is None:
        return Setting(flight, name, source, None, swarm_clock=swarm_clock)
    ac = scenario.aircraft
    return Setting(
        flight=flight,
        name=name,
        source=source,
        origin=scenario.origin,
        overlay=validate_scenario(scenario.model_dump(mode="json")).overlay,
        safe_distance_m=ac.safe_distance_m,
        vertical_separation_m=ac.vertical_separation_m,
        swarm_clock=swarm_clock,
    )


# ---------------------------------------------------------------------- a swarm run folder
def run_folder_problem(directory: Path) -> str | None:
    """Why `directory` is not a `swarm run` output folder, or None."""
    if not directory.is_dir():
        return f"{directory}: not a directory"
    if not (directory / REPORT_FILE).is_file():
        return f"{directory}: no {REPORT_FILE} (not a swarm run output folder)"
    if not tlog_ids(directory / TLOG_DIR):
        return f"{directory}: no {TLOG_DIR}/aircraft-<id>.tlog (not a swarm run output folder)"
    return None


class RunFolder:
    """A `swarm run` output folder; RunFolderError (one line) when it is not one."""

    def __init__(self, directory: Path) -> None:
        problem = run_folder_problem(directory)
        if problem is not None:
            raise RunFolderError(problem)
        self.directory = directory
        try:
            report = json.loads((directory / REPORT_FILE).read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RunFolderError(f"{directory / REPORT_FILE}: not readable JSON ({exc})") from None
        if not isinstance(report, dict):
            raise RunFolderError(f"{directory / REPORT_FILE}: not a report (expected an object)")
        epoch, sim_time = report.get("epoch_unix_s"), report.get("sim_time_s")
        if not isinstance(epoch, int | float) or not isinstance(sim_time, int | float) or sim_time < 0:
            raise RunFolderError(f"{directory / REPORT_FILE}: no epoch_unix_s and sim_time_s")
        if not isinstance(report.get("commands", []), list):
            raise RunFolderError(f"{directory / REPORT_FILE}: commands is not a list")
        self.report = report
        self.scenario = self._scenario()
        self.ids = tuple(tlog_ids(directory / TLOG_DIR))
        self.entry = FlightEntry(
            RUN_FLIGHT,
            str(report.get("scenario") or directory.name),
            "run",
            float(epoch),
            float(epoch) + float(sim_time),
            self.ids,
        )

    def _scenario(self) -> Scenario | None:
        """The flown scenario (scenario.json, which `swarm run` writes); None in a folder without it."""
        path = self.directory / SCENARIO_FILE
        if not path.is_file():
            return None
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
            return parse_scenario(data, str(path))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RunFolderError(f"{path}: not readable JSON ({exc})") from None
        except ScenarioError as exc:
            raise RunFolderError(str(exc)) from None

    def sizes(self) -> tuple[tuple[int, int], ...]:
        return tuple(
            (i, sum(p.stat().st_size for p in tlog_files(self.directory / TLOG_DIR, i))) for i in self.ids
        )

    def document(self) -> dict[str, Any]:
        """The run's timeline document (blocking: reads every tlog)."""
        entry, scenario = self.entry, self.scenario
        grid = Grid.spanning(entry.start_unix_s, entry.end_unix_s, len(self.ids))
        tracks: list[Track] = []
        for ident in self.ids:
            opened = _open(tlog_files(self.directory / TLOG_DIR, ident))
            try:
                tracks.append(read_track(opened, ident, grid))
            finally:
                close(opened)
        entries = None if scenario is None else [e.spec for e in timeline_of(scenario)]
        reported = [
            ReportedCommand.from_json(c) for c in self.report.get("commands", []) if isinstance(c, dict)
        ]
        commands = run_commands(reported, grid.t_s(grid.count - 1), entries)
        setting = _setting_of(scenario, RUN_FLIGHT, entry.name, "run", swarm_clock=True)
        return build_timeline(setting, grid, tracks, commands).to_json()


class RunFolderSource:
    """A run folder as a replay source: its one flight, built once."""

    def __init__(self, folder: RunFolder) -> None:
        self.folder = folder
        self._kept = _Kept()
        self._lock = asyncio.Lock()

    async def flights(self) -> list[FlightEntry]:
        return [self.folder.entry]

    async def timeline(self, flight: str) -> TimelineBlob | None:
        if flight != RUN_FLIGHT:
            return None
        async with self._lock:
            key = await run_in_threadpool(self.folder.sizes)
            blob = self._kept.get(flight, key)
            if blob is None:
                blob = await run_in_threadpool(_blob, self.folder.document)
                self._kept.put(flight, key, blob)
            return blob


# ---------------------------------------------------------------------- the ground station's flights
def station_commands(
    records: Sequence[CommandRecord], states: dict[int, list[CommandRow]], start_unix_s: float
) -> list[CommandHistory]:
    """The flight's commands with their rows (scenario s from `start_unix_s`). A command the
    store has no state records of (written before it kept them) shows its first state from when
    it was stored and its present one from its last change."""
    out: list[CommandHistory] = []
    for r in records:
        kept = states.get(r.id, [])
        if kept:
            rows = tuple(dataclasses.replace(s, t_s=s.t_s - start_unix_s) for s in kept)
        else:
            first = "executing" if r.kind == CommandKind.START else "queued"
            now = r.panel(max(r.updated_unix_s, r.created_unix_s) - start_unix_s)
            rows = (CommandRow(r.created_unix_s - start_unix_s, first), now)
        out.append(CommandHistory(r.id, r.kind, r.scenario_id, rows, _spec(r)))
    return out


def _spec(record: CommandRecord) -> CommandSpec | None:
    if record.kind not in BUS_KINDS:
        return None
    with contextlib.suppress(CommandError):
        return spec_of(record.kind, record.body)
    return None


class StationSource:
    """The ground station's recorded flights (see the module docstring)."""

    def __init__(self, state: GcsState) -> None:
        self.state = state
        self._kept = _Kept()
        self._lock = asyncio.Lock()

    async def flights(self) -> list[FlightEntry]:
        opened = self._open_all()
        try:
            return await run_in_threadpool(self._entries, opened)
        finally:
            for files in opened.values():
                close(files)

    def _open_all(self) -> dict[int, Snapshot]:
        """Every aircraft's tlog files, opened now (on the event loop, see the module docstring)."""
        opened: dict[int, Snapshot] = {}
        try:
            for ident in tlog_ids(tlog_dir(self.state.settings)):
                files = snapshot(self.state, ident)
                if files:
                    opened[ident] = files
        except BaseException:
            for files in opened.values():
                close(files)
            raise
        return opened

    def _entries(self, opened: dict[int, Snapshot]) -> list[FlightEntry]:
        store: Store = self.state.store
        starts = store.list_starts()
        spans = {i: s for i, files in opened.items() if (s := span_of(files)) is not None}
        entries: list[FlightEntry] = []
        for k, start in enumerate(starts):
            record = store.get_command(start.command_id)
            begin = (
                start.started_unix_s if record is None else min(start.started_unix_s, record.created_unix_s)
            )
            following = starts[k + 1] if k + 1 < len(starts) else None
            if following is not None:
                end = following.started_unix_s
            else:
                commands = store.commands_between(start.command_id)
                newest = [s[1] for s in spans.values()] + [c.updated_unix_s for c in commands]
                end = max([begin, *newest])
            ids = tuple(i for i, (first, last) in sorted(spans.items()) if first <= end and last >= begin)
            entries.append(
                FlightEntry(
                    flight=f"start-{start.command_id}",
                    name=start.name,
                    source="ground-station",
                    start_unix_s=begin,
                    end_unix_s=max(end, begin),
                    aircraft=ids,
                    scenario_id=start.scenario_id,
                    first_command=start.command_id,
                    next_command=None if following is None else following.command_id,
                )
            )
        return entries

    async def timeline(self, flight: str) -> TimelineBlob | None:
        if START_FLIGHT.fullmatch(flight) is None:
            return None
        async with self._lock:
            entry = next((e for e in await self.flights() if e.flight == flight), None)
            if entry is None:
                return None
            opened = {i: snapshot(self.state, i) for i in entry.aircraft}
            key = (entry.end_unix_s, tuple((i, tuple(n for _, n in files)) for i, files in opened.items()))
            blob = self._kept.get(flight, key)
            if blob is not None:
                for files in opened.values():
                    close(files)
                return blob
            blob = await run_in_threadpool(_blob, lambda: self._document(entry, opened))
            self._kept.put(flight, key, blob)
            return blob

    def _document(self, entry: FlightEntry, opened: dict[int, Snapshot]) -> dict[str, Any]:
        """The flight's timeline document (blocking; closes the files)."""
        try:
            store, settings = self.state.store, self.state.settings
            scenario = None
            record = None if entry.scenario_id is None else store.get_scenario(entry.scenario_id)
            if record is not None:
                with contextlib.suppress(ScenarioInputError):
                    scenario = validate_scenario(record.body).scenario
            grid = Grid.spanning(entry.start_unix_s, entry.end_unix_s, len(opened))
            watched = {a.id for a in settings.watch}
            tracks = [
                read_track(files, i, grid, member=i not in watched) for i, files in sorted(opened.items())
            ]
            records = store.commands_between(entry.first_command, entry.next_command)
            states = store.command_states(entry.first_command, entry.next_command)
            commands = station_commands(records, states, entry.start_unix_s)
            # the swarm clock's seconds are not the flight's (its epoch, its speedup): arrivals stay absolute
            setting = _setting_of(scenario, entry.flight, entry.name, "ground-station", swarm_clock=False)
            return build_timeline(setting, grid, tracks, commands).to_json()
        finally:
            for files in opened.values():
                close(files)
