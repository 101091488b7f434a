"""`swarm sweep` on local Ray with 2 workers: its rows are the reports of separate `swarm run`s,
the same whatever the worker count; a point that cannot plan or that hangs is a row and the
sweep finishes; Ctrl-C keeps the rows and --resume flies only the rest, then nothing; a bad
SPEC is one line and exit 2."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from io import StringIO
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
import ray
from rich.console import Console

from swarm.sweep_output import JOURNAL, Journal
from swarm.sweep_row import RunRow, flatten, without_wall_clock
from swarm.sweep_run import SweepOptions, SweepResult, start_ray, sweep
from swarm.sweep_spec import load_sweep

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
START = [[0, 0], [0, 250], [0, 500], [0, 750]]


def _scenario(name: str, shape: str) -> dict[str, Any]:
    return {
        "name": name,
        "aircraft": {"count": 4, "initial": {"positions": START}},
        "timeline": [{"command": "switch", "formation": {"shape": shape, "spacing_m": 100}}],
    }


def _write(folder: Path, spec: dict[str, Any]) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "four-v.yaml").write_text(json.dumps(_scenario("four-v", "v")))
    (folder / "four-echelon.yaml").write_text(json.dumps(_scenario("four-echelon", "echelon_right")))
    path = folder / "spec.yaml"
    path.write_text(json.dumps(spec))
    return path


SMALL = {  # 2 scenarios x 2 seeds x 2 loss levels, real JSBSim
    "scenarios": ["four-v.yaml", "four-echelon.yaml"],
    "seeds": 2,
    "axes": {"network.loss": [0.0, 0.2]},
    "run": {"hold_s": 10, "max_time_s": 400},
    "timeout_s": 300,
}


def _quiet() -> Console:
    return Console(file=StringIO(), width=200)


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """One local Ray of 2 CPUs for the in-process sweeps (started as `swarm sweep` starts it)."""
    start_ray(SweepOptions(tmp_path_factory.mktemp("ray"), workers=2))
    yield
    ray.shutdown()


@pytest.fixture(scope="module")
def small_sweep(local_ray: None, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SweepResult]:
    folder = tmp_path_factory.mktemp("small")
    plan = load_sweep(_write(folder, SMALL))
    return folder, sweep(plan, SweepOptions(folder / "out", workers=2, keep_runs=True), _quiet())


def _swarm_run(spec_dir: Path, row: RunRow, out: Path) -> dict[str, Any]:
    (loss,) = (v for p, v in row.point.overrides if p == "network.loss")
    data = json.loads((spec_dir / row.point.scenario).read_text())
    data["network"] = {"loss": loss}
    scenario = out.with_suffix(".yaml")
    scenario.write_text(json.dumps(data))
    cmd = [
        sys.executable,
        "-m",
        "swarm",
        "run",
        str(scenario),
        "--out",
        str(out),
        "--seed",
        str(row.point.seed),
    ]
    proc = subprocess.run(
        [*cmd, "--hold", "10", "--max-time", "400"], capture_output=True, text=True, env=ENV
    )
    assert proc.returncode == 0, proc.stdout[-1000:] + proc.stderr[-1000:]
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return report


def test_rows_equal_separate_swarm_runs(small_sweep: tuple[Path, SweepResult], tmp_path: Path) -> None:
    folder, result = small_sweep
    assert result.code == 0 and len(result.rows) == 8 and result.flown == 8
    assert [r.point.key for r in result.rows] == [
        pp.point.key for pp in load_sweep(folder / "spec.yaml").points
    ]
    assert all(r.state == "done" and r.outcome is not None and r.outcome.success for r in result.rows)
    assert {r.figures["network.dropped"] > 0 for r in result.rows} == {True, False}  # the loss axis bites
    with ThreadPoolExecutor(2) as pool:
        reports = list(pool.map(lambda k: _swarm_run(folder, result.rows[k], tmp_path / f"run{k}"), range(8)))
    for row, report in zip(result.rows, reports, strict=True):
        alone = without_wall_clock(flatten({k: v for k, v in report.items() if k != "wall_time_s"}))
        assert without_wall_clock(row.figures) == alone, row.point
        kept = json.loads((folder / "out" / "runs" / row.point.folder / "report.json").read_text())
        assert without_wall_clock(flatten(kept)) == without_wall_clock(flatten(report))
    table = pq.read_table(folder / "out" / "runs.parquet").to_pylist()
    assert [(r["scenario"], r["seed"], r["network.loss"]) for r in table] == [
        (r.point.scenario, r.point.seed, r.point.overrides[0][1]) for r in result.rows
    ]
    assert all(r["report.commands.0.status"] == "done" for r in table)
    figures = sorted(p.name for p in (folder / "out" / "figures").iterdir())
    assert figures == ["formation_error_cdf.png", "rounds_hist.png", "success_vs_network_loss.png"]
    assert (folder / "out" / "summary.csv").read_text().count("\n") == 1 + 4


def test_same_rows_whatever_the_worker_count(small_sweep: tuple[Path, SweepResult]) -> None:
    folder, two = small_sweep
    one = sweep(load_sweep(folder / "spec.yaml"), SweepOptions(folder / "one", workers=1), _quiet())
    assert [r.point for r in one.rows] == [r.point for r in two.rows]
    for a, b in zip(one.rows, two.rows, strict=True):
        assert a.comparable() == b.comparable(), a.point


def test_a_point_that_cannot_plan_or_hangs_is_a_row(local_ray: None, tmp_path: Path) -> None:
    """Two offsets for four aircraft cannot be planned: the command fails with the reason and
    the run ends; a 5000 s hold outlasts the wall-time budget."""
    too_few = {"shape": "custom", "offsets": [[0, 0], [-100, 100]]}
    spec = {
        "scenarios": ["four-v.yaml"],
        "seeds": [1],
        "axes": {"timeline.0.formation": [{"shape": "v"}, too_few], "run.hold_s": [5, 5000]},
        "run": {"airframe": "kinematic", "max_time_s": 6000},
        "timeout_s": 12,
    }
    result = sweep(load_sweep(_write(tmp_path, spec)), SweepOptions(tmp_path / "out", workers=2), _quiet())
    assert result.code == 0
    assert [r.state for r in result.rows] == ["done", "timeout", "failed", "timeout"]
    failed, late = result.rows[2], result.rows[1]
    assert failed.exception is None and failed.outcome is not None and not failed.outcome.success
    assert any("2 offsets for 4 UAVs" in str(v) for v in failed.figures.values()), failed.figures
    assert late.exception is not None and late.exception.type == "RunTimeout" and late.outcome is None
    assert len(Journal(tmp_path / "out" / JOURNAL).read()) == 4
    summary = (tmp_path / "out" / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 4 and all(",1,0,0.0," in line for line in summary[2:])  # runs 1, success 0


def _cli(*args: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "swarm", "sweep", *args]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=ENV)


def test_ctrl_c_keeps_the_rows_and_resume_flies_the_rest_then_nothing(tmp_path: Path) -> None:
    spec = {
        **SMALL,
        "scenarios": ["four-v.yaml"],
        "seeds": 2,
        "run": {"airframe": "kinematic", "hold_s": 200},
    }
    path, out = _write(tmp_path, spec), tmp_path / "out"
    journal = Journal(out / JOURNAL)
    first = _cli(str(path), "--out", str(out), "--workers", "1")
    deadline = time.monotonic() + 120
    while not journal.read() and time.monotonic() < deadline and first.poll() is None:
        time.sleep(0.2)
    first.send_signal(signal.SIGINT)
    text, _ = first.communicate(timeout=120)
    kept = journal.read()
    assert first.returncode == 130, text
    assert 1 <= len(kept) < 4 and "--resume goes on" in text
    assert pq.read_table(out / "runs.parquet").num_rows == len(kept)
    second = _cli(str(path), "--out", str(out), "--workers", "2", "--resume")
    text, _ = second.communicate(timeout=300)
    assert (
        second.returncode == 0 and f"{len(kept)} already in" in text and f"{4 - len(kept)} to fly" in text
    ), text
    assert [r.point for r in journal.read()][: len(kept)] == [r.point for r in kept]
    lines = (out / JOURNAL).read_text()
    third = _cli(str(path), "--out", str(out), "--resume")
    text, _ = third.communicate(timeout=120)
    assert third.returncode == 0 and "4 already in" in text and "0 to fly" in text, text
    assert (out / JOURNAL).read_text() == lines
    assert pq.read_table(out / "runs.parquet").num_rows == 4
    again = _cli(str(path), "--out", str(out))  # the rows are never overwritten by accident
    text, _ = again.communicate(timeout=120)
    assert again.returncode == 2 and "pass --resume" in text


def test_a_bad_spec_exits_2_with_one_line(tmp_path: Path) -> None:
    path = _write(tmp_path, {**SMALL, "axes": {"network.los": [0.1]}})
    proc = _cli(str(path), "--out", str(tmp_path / "out"))
    text, _ = proc.communicate(timeout=120)
    assert proc.returncode == 2
    assert text.strip().count("\n") == 0 and "network.los: Extra inputs are not permitted" in text, text
    assert not (tmp_path / "out" / JOURNAL).exists()
