"""Shared test helpers and fixtures (test modules never import each other; they import these).

`paper_run(name)` flies a shipped paper scenario once per session with `swarm run` (real
JSBSim, real bus, a subprocess as a user runs it) and hands every test its report and output
folder, so the targets test and the preview-is-the-flight test share one flight.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "paper"
PaperRun = Callable[[str], tuple[dict[str, Any], Path]]


def swarm_run(scenario: Path, out: Path, *extra: str) -> dict[str, Any]:
    """`swarm run SCENARIO --out OUT --hold 60 EXTRA...` as a user runs it; its report."""
    proc = subprocess.run(
        [sys.executable, "-m", "swarm", "run", str(scenario), "--out", str(out), "--hold", "60", *extra],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return report


@pytest.fixture(scope="session")
def paper_run(tmp_path_factory: pytest.TempPathFactory) -> PaperRun:
    """name -> (report, output folder) of `swarm run` of scenarios/paper/<name>.yaml, flown once."""
    flown: dict[str, tuple[dict[str, Any], Path]] = {}

    def run(name: str) -> tuple[dict[str, Any], Path]:
        if name not in flown:
            out = tmp_path_factory.mktemp(name)
            flown[name] = (swarm_run(PAPER / f"{name}.yaml", out), out)
        return flown[name]

    return run
