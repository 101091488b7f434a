"""The files of a sweep folder: the journal rows arrive in, and the tables rebuilt from it.

DIR/runs.jsonl gets one RunRow per line as each run ends (flushed), so an interrupted sweep
keeps every finished run and --resume knows what is left. runs.parquet and summary.csv are
rebuilt from the journal's rows, in grid order, and replaced atomically: a reader never sees
half a file.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterable
from pathlib import Path

from pydantic import ValidationError
from rich.table import Table

from swarm.sweep_results import GroupSummary, columns, record
from swarm.sweep_row import RunRow

JOURNAL = "runs.jsonl"
PARQUET = "runs.parquet"
SUMMARY = "summary.csv"


class Journal:
    """The append-only JSON-lines file of a sweep's rows."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def read(self) -> list[RunRow]:
        """Rows written so far; a line cut short by an interrupted write is skipped."""
        if not self.path.exists():
            return []
        rows = []
        for line in self.path.read_text(encoding="utf-8").splitlines():
            try:
                rows.append(RunRow.model_validate_json(line))
            except ValidationError:
                continue
        return rows

    def append(self, row: RunRow) -> None:
        with self.path.open("a", encoding="utf-8") as out:
            if out.tell() and not self.path.read_bytes().endswith(b"\n"):
                out.write("\n")  # after a cut line, start a fresh one
            out.write(row.model_dump_json() + "\n")
            out.flush()


def _replace(path: Path, data: bytes) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)


def write_parquet(rows: Iterable[RunRow], path: Path) -> None:
    """runs.parquet: one row per run (swarm.sweep_results.record); columns whose cells mix types
    that Arrow cannot hold in one column are written as text."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for name, cells in columns([record(r) for r in rows]).items():
        try:
            arrays[name] = pa.array(cells)
        except (pa.ArrowInvalid, pa.ArrowTypeError):
            arrays[name] = pa.array([None if c is None else str(c) for c in cells], pa.string())
    buf = io.BytesIO()
    pq.write_table(pa.table(arrays), buf)
    _replace(path, buf.getvalue())


def write_summary(groups: list[GroupSummary], path: Path) -> None:
    records = [g.as_record() for g in groups]
    text = io.StringIO()
    if records:
        names = list(dict.fromkeys(k for r in records for k in r))
        writer = csv.DictWriter(text, names, lineterminator="\n")
        writer.writeheader()
        writer.writerows(records)
    _replace(path, text.getvalue().encode())


def _fmt(value: float | None, digits: int = 1) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def summary_table(groups: list[GroupSummary], axes: list[str]) -> Table:
    """The printed table: one line per scenario and axes' values."""
    table = Table(show_edge=False, pad_edge=False, caption="med/p95: median and 95th percentile (sep: p5)")
    heads = ("scenario", *axes, "runs", "success % [95 % CI]", "errors", "form. err m", "spread s", "rounds")
    for name in (*heads, "min sep m", "sep. viol. runs"):
        table.add_column(name, justify="left" if name == "scenario" else "right", no_wrap=True)
    for g in groups:
        rate = f"{100 * g.success_rate:.0f} [{100 * g.success_lo:.0f}, {100 * g.success_hi:.0f}]"
        table.add_row(
            Path(g.scenario).stem,
            *(str(v) for _, v in g.axes),
            str(g.runs),
            rate,
            str(g.errors),
            f"{_fmt(g.formation_error_median_m)}/{_fmt(g.formation_error_p95_m)}",
            f"{_fmt(g.arrival_spread_median_s, 2)}/{_fmt(g.arrival_spread_p95_s, 2)}",
            f"{_fmt(g.rounds_median, 0)}/{_fmt(g.rounds_p95, 0)}",
            f"{_fmt(g.min_separation_median_m)}/{_fmt(g.min_separation_p5_m)}",
            str(g.violation_runs),
        )
    return table
