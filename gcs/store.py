"""Durable ground-station state: scenarios and command history in SQLite (WAL mode).

Plain sqlite3 behind a lock; the async routes call it through `asyncio.to_thread`, so a slow
disk never blocks the event loop. Everything survives a restart of the ground station.

Besides each command as it stands (`commands`), `command_states` keeps every row the Commands
panel showed of it, with the time it changed (a replay shows the panel as it stood at any
instant): a change record adds one only when the panel's fields differ from the last one kept.
"""

from __future__ import annotations

import dataclasses
import json
import sqlite3
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from companion.net.kinds import TERMINAL_STATES
from station.ground import CommandChange
from station.replay import CommandRow

SCHEMA = """
CREATE TABLE IF NOT EXISTS scenarios (
    id TEXT PRIMARY KEY,
    name TEXT NOT NULL,
    body TEXT NOT NULL,
    created_unix_s REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS scenario_starts (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    scenario_id TEXT NOT NULL REFERENCES scenarios(id),
    command_id INTEGER NOT NULL,
    started_unix_s REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS commands (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    kind TEXT NOT NULL,
    body TEXT NOT NULL,
    status TEXT NOT NULL,
    comm_rounds INTEGER,
    metrics TEXT NOT NULL DEFAULT '{}',
    scenario_id TEXT,
    created_unix_s REAL NOT NULL,
    updated_unix_s REAL NOT NULL,
    reason TEXT NOT NULL DEFAULT '',
    queued_behind INTEGER,
    deadline_s REAL,
    planned_arrival_s REAL,
    plan_complete INTEGER NOT NULL DEFAULT 0,
    members TEXT NOT NULL DEFAULT '[]'
);
CREATE TABLE IF NOT EXISTS command_states (
    command_id INTEGER NOT NULL,
    unix_s REAL NOT NULL,
    status TEXT NOT NULL,
    reason TEXT NOT NULL DEFAULT '',
    queued_behind INTEGER,
    comm_rounds INTEGER,
    planned_arrival_s REAL,
    members TEXT NOT NULL DEFAULT '[]',
    reporting_aircraft INTEGER
);
CREATE INDEX IF NOT EXISTS command_states_by_command ON command_states (command_id, unix_s);
"""
# Columns added since the first store format: a store written before them gains them at open.
ADDED_COLUMNS = {
    "reason": "TEXT NOT NULL DEFAULT ''",
    "queued_behind": "INTEGER",
    "deadline_s": "REAL",
    "planned_arrival_s": "REAL",
    "plan_complete": "INTEGER NOT NULL DEFAULT 0",
    "members": "TEXT NOT NULL DEFAULT '[]'",
}
TERMINAL = tuple(sorted(TERMINAL_STATES))


@dataclass(slots=True, frozen=True)
class ScenarioRecord:
    id: str
    name: str
    body: dict[str, Any]
    created_unix_s: float
    started_unix_s: list[float]


@dataclass(slots=True, frozen=True)
class ScenarioEntry:
    """A stored scenario without its body: what a listing shows (no body is parsed for it)."""

    id: str
    name: str
    created_unix_s: float
    started_unix_s: list[float]


@dataclass(slots=True, frozen=True)
class StartRecord:
    """One scenario start: the scenario, its `start` command and when it was recorded."""

    id: int
    scenario_id: str
    name: str
    command_id: int
    started_unix_s: float


@dataclass(slots=True, frozen=True)
class CommandRecord:
    id: int
    kind: str
    body: dict[str, Any]
    status: str
    comm_rounds: int | None
    metrics: dict[str, Any]
    scenario_id: str | None
    created_unix_s: float
    updated_unix_s: float
    reason: str = ""  # why it failed, was superseded or cancelled
    queued_behind: int | None = None  # while queued: the command it waits for
    deadline_s: float | None = None  # swarm time by which it ends, once sent
    planned_arrival_s: float | None = None  # the latest arrival its members planned
    plan_complete: bool = False  # every member that planned did so from every pose
    members: list[int] = field(default_factory=list)  # the aircraft it was sent to

    def panel(self, t_s: float) -> CommandRow:
        """The command as the Commands panel shows it now, stamped `t_s`."""
        reporting = self.metrics.get("reporting_aircraft")
        return CommandRow(
            t_s,
            self.status,
            self.reason,
            self.queued_behind,
            self.comm_rounds,
            self.planned_arrival_s,
            tuple(self.members),
            None if reporting is None else int(reporting),
        )


def new_id() -> str:
    """A scenario id: uuid4 hex, so ids never collide across restarts or data directories."""
    return uuid.uuid4().hex


class Store:
    """Scenario and command tables in one SQLite file under the data directory."""

    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._lock = threading.Lock()
        self._db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")
        self._db.executescript(SCHEMA)
        present = {row[1] for row in self._db.execute("PRAGMA table_info(commands)")}
        for name, declaration in ADDED_COLUMNS.items():
            if name not in present:
                self._db.execute(f"ALTER TABLE commands ADD COLUMN {name} {declaration}")
        # One name per command kind: a store that called a switch "formation" is read as the rest are.
        self._db.execute("UPDATE commands SET kind = 'switch' WHERE kind = 'formation'")
        self._shown: dict[int, CommandRow] = {}  # command id -> its last command_states row (t_s 0)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def journal_mode(self) -> str:
        with self._lock:
            return str(self._db.execute("PRAGMA journal_mode").fetchone()[0])

    # scenarios
    def add_scenario(self, name: str, body: dict[str, Any]) -> ScenarioRecord:
        record = ScenarioRecord(new_id(), name, body, time.time(), [])
        with self._lock:
            self._db.execute(
                "INSERT INTO scenarios (id, name, body, created_unix_s) VALUES (?, ?, ?, ?)",
                (record.id, name, json.dumps(body), record.created_unix_s),
            )
        return record

    def get_scenario(self, scenario_id: str) -> ScenarioRecord | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM scenarios WHERE id = ?", (scenario_id,)).fetchone()
            if row is None:
                return None
            starts = self._db.execute(
                "SELECT started_unix_s FROM scenario_starts WHERE scenario_id = ? ORDER BY id",
                (scenario_id,),
            ).fetchall()
        return _scenario(row, [s[0] for s in starts])

    def list_scenarios(self) -> list[ScenarioEntry]:
        """Every stored scenario, oldest first, without reading a body (200 bodies of 164 KB
        took 2.2 s to parse for a listing that shows none of them)."""
        with self._lock:
            rows = self._db.execute(
                "SELECT id, name, created_unix_s FROM scenarios ORDER BY created_unix_s"
            ).fetchall()
            starts = self._db.execute(
                "SELECT scenario_id, started_unix_s FROM scenario_starts ORDER BY id"
            ).fetchall()
        by_id: dict[str, list[float]] = {}
        for sid, started in starts:
            by_id.setdefault(sid, []).append(started)
        return [
            ScenarioEntry(row["id"], row["name"], row["created_unix_s"], by_id.get(row["id"], []))
            for row in rows
        ]

    def record_start(self, scenario_id: str, command_id: int) -> float:
        started = time.time()
        with self._lock:
            self._db.execute(
                "INSERT INTO scenario_starts (scenario_id, command_id, started_unix_s) VALUES (?, ?, ?)",
                (scenario_id, command_id, started),
            )
        return started

    # commands
    def add_command(
        self, kind: str, body: dict[str, Any], scenario_id: str | None = None, status: str = "queued"
    ) -> CommandRecord:
        """Store a new command (`queued`); its id is the integer the swarm bus carries."""
        now = time.time()
        with self._lock:
            cursor = self._db.execute(
                "INSERT INTO commands (kind, body, status, comm_rounds, metrics, scenario_id,"
                " created_unix_s, updated_unix_s) VALUES (?, ?, ?, NULL, '{}', ?, ?, ?)",
                (kind, json.dumps(body), status, scenario_id, now, now),
            )
            assert cursor.lastrowid is not None
            self._keep_state(cursor.lastrowid, CommandRow(now, status))
        return CommandRecord(cursor.lastrowid, kind, body, status, None, {}, scenario_id, now, now)

    def update_command(
        self,
        command_id: int,
        status: str,
        comm_rounds: int | None = None,
        metrics: dict[str, Any] | None = None,
        reason: str = "",
        queued_behind: int | None = None,
    ) -> CommandRecord | None:
        """Set a command's status, reason and place in the queue (and, when given, rounds and metrics)."""
        with self._lock:
            self._db.execute(
                "UPDATE commands SET status = ?, comm_rounds = COALESCE(?, comm_rounds),"
                " metrics = COALESCE(?, metrics), reason = ?, queued_behind = ?, updated_unix_s = ?"
                " WHERE id = ?",
                (
                    status,
                    comm_rounds,
                    None if metrics is None else json.dumps(metrics),
                    reason,
                    queued_behind,
                    time.time(),
                    command_id,
                ),
            )
            row = self._db.execute("SELECT * FROM commands WHERE id = ?", (command_id,)).fetchone()
            if row is not None:
                self._keep_state(command_id, _command(row).panel(row["updated_unix_s"]))
        return self.get_command(command_id)

    def next_command_id(self) -> int:
        """The id after the highest stored (ids never repeat across restarts)."""
        with self._lock:
            row = self._db.execute("SELECT MAX(id) FROM commands").fetchone()
        return int(row[0] or 0) + 1

    def write(self, changes: list[CommandChange]) -> None:
        """Write the ground station's change records in their order, in one transaction."""
        now = time.time()
        with self._lock:
            self._db.execute("BEGIN")
            try:
                for c in changes:
                    if c.new is not None:
                        self._db.execute(
                            "INSERT INTO commands (id, kind, body, status, comm_rounds, metrics, scenario_id,"
                            " created_unix_s, updated_unix_s) VALUES (?, ?, ?, ?, NULL, '{}', ?, ?, ?)",
                            (
                                c.command_id,
                                c.kind.value,
                                json.dumps(c.new.body),
                                c.state.value,
                                c.new.scenario_id,
                                now,
                                now,
                            ),
                        )
                        self._keep_state(c.command_id, CommandRow(now, c.state.value))
                        continue
                    self._db.execute(
                        "UPDATE commands SET status = ?, comm_rounds = COALESCE(?, comm_rounds), metrics = ?,"
                        " reason = ?, queued_behind = ?, deadline_s = ?, planned_arrival_s = ?,"
                        " plan_complete = ?, members = ?, updated_unix_s = ? WHERE id = ?",
                        (
                            c.state.value,
                            c.comm_rounds,
                            json.dumps(c.metrics),
                            c.reason,
                            c.queued_behind,
                            c.deadline_s,
                            c.planned_arrival_s,
                            int(c.plan_complete),
                            json.dumps(list(c.members)),
                            now,
                            c.command_id,
                        ),
                    )
                    reporting = c.metrics.get("reporting_aircraft")
                    shown = CommandRow(
                        now,
                        c.state.value,
                        c.reason,
                        c.queued_behind,
                        c.comm_rounds,
                        c.planned_arrival_s,
                        tuple(c.members),
                        None if reporting is None else int(reporting),
                    )
                    self._keep_state(c.command_id, shown)
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                self._shown.clear()  # what was rolled back was never kept: write the next one again
                raise

    def _keep_state(self, command_id: int, shown: CommandRow) -> None:
        """A command_states row (stamped `shown.t_s`, Unix s) when the panel's fields changed
        (call it holding the lock)."""
        fields = dataclasses.replace(shown, t_s=0.0)
        if self._shown.get(command_id) == fields:
            return
        self._shown[command_id] = fields
        self._db.execute(
            "INSERT INTO command_states (command_id, unix_s, status, reason, queued_behind, comm_rounds,"
            " planned_arrival_s, members, reporting_aircraft) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                command_id,
                shown.t_s,
                shown.status,
                shown.reason,
                shown.queued_behind,
                shown.comm_rounds,
                shown.planned_arrival_s,
                json.dumps(list(shown.members)),
                shown.reporting_aircraft,
            ),
        )

    def fail_unfinished(self, reason: str) -> int:
        """End every command not in a final state as `failed` with `reason`; how many there were."""
        marks = ",".join("?" * len(TERMINAL))
        now = time.time()
        with self._lock:
            self._db.execute(
                "INSERT INTO command_states (command_id, unix_s, status, reason, queued_behind, comm_rounds,"
                " planned_arrival_s, members, reporting_aircraft) SELECT id, ?, 'failed', ?, NULL,"
                " comm_rounds, planned_arrival_s, members, CAST(json_extract(metrics, '$.reporting_aircraft')"
                f" AS INTEGER) FROM commands WHERE status NOT IN ({marks})",
                (now, reason, *TERMINAL),
            )
            self._shown.clear()
            cursor = self._db.execute(
                f"UPDATE commands SET status = 'failed', reason = ?, queued_behind = NULL, updated_unix_s = ?"
                f" WHERE status NOT IN ({marks})",
                (reason, now, *TERMINAL),
            )
        return cursor.rowcount

    def get_command(self, command_id: int) -> CommandRecord | None:
        with self._lock:
            row = self._db.execute("SELECT * FROM commands WHERE id = ?", (command_id,)).fetchone()
        return None if row is None else _command(row)

    def list_commands(self, limit: int = 100) -> list[CommandRecord]:
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM commands ORDER BY created_unix_s DESC, id DESC LIMIT ?", (limit,)
            ).fetchall()
        return [_command(row) for row in rows]

    # replay
    def list_starts(self) -> list[StartRecord]:
        """Every scenario start, oldest first, with its scenario's name."""
        with self._lock:
            rows = self._db.execute(
                "SELECT s.id, s.scenario_id, c.name, s.command_id, s.started_unix_s FROM scenario_starts s"
                " JOIN scenarios c ON c.id = s.scenario_id ORDER BY s.id"
            ).fetchall()
        return [StartRecord(*row) for row in rows]

    def commands_between(self, first_id: int, before_id: int | None = None) -> list[CommandRecord]:
        """The commands with ids from `first_id` up to (not including) `before_id`, by id."""
        end = before_id if before_id is not None else 2**63 - 1
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM commands WHERE id >= ? AND id < ? ORDER BY id", (first_id, end)
            ).fetchall()
        return [_command(row) for row in rows]

    def command_states(self, first_id: int, before_id: int | None = None) -> dict[int, list[CommandRow]]:
        """The state records of those commands, each command's in time order (`t_s`: Unix s)."""
        end = before_id if before_id is not None else 2**63 - 1
        with self._lock:
            rows = self._db.execute(
                "SELECT * FROM command_states WHERE command_id >= ? AND command_id < ?"
                " ORDER BY command_id, unix_s, rowid",
                (first_id, end),
            ).fetchall()
        out: dict[int, list[CommandRow]] = {}
        for row in rows:
            out.setdefault(row["command_id"], []).append(
                CommandRow(
                    t_s=row["unix_s"],
                    status=row["status"],
                    reason=row["reason"],
                    queued_behind=row["queued_behind"],
                    comm_rounds=row["comm_rounds"],
                    planned_arrival_s=row["planned_arrival_s"],
                    members=tuple(json.loads(row["members"])),
                    reporting_aircraft=row["reporting_aircraft"],
                )
            )
        return out


def _scenario(row: sqlite3.Row, starts: list[float]) -> ScenarioRecord:
    return ScenarioRecord(row["id"], row["name"], json.loads(row["body"]), row["created_unix_s"], starts)


def _command(row: sqlite3.Row) -> CommandRecord:
    return CommandRecord(
        id=row["id"],
        kind=row["kind"],
        body=json.loads(row["body"]),
        status=row["status"],
        comm_rounds=row["comm_rounds"],
        metrics=json.loads(row["metrics"]),
        scenario_id=row["scenario_id"],
        created_unix_s=row["created_unix_s"],
        updated_unix_s=row["updated_unix_s"],
        reason=row["reason"],
        queued_behind=row["queued_behind"],
        deadline_s=row["deadline_s"],
        planned_arrival_s=row["planned_arrival_s"],
        plan_complete=bool(row["plan_complete"]),
        members=json.loads(row["members"]),
    )
