"""`python -m vehicle` argument handling: --help, and one clear line plus a non-zero exit on bad input."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "vehicle", *args], cwd=ROOT, capture_output=True, text=True, timeout=60
    )


def test_help_lists_the_options() -> None:
    done = _run("--help")
    assert done.returncode == 0
    for option in (
        "--id",
        "--speedup",
        "--bind",
        "--lat",
        "--lon",
        "--alt",
        "--heading",
        "--speed",
        "--airborne-alt",
        "--params-file",
        "--out",
    ):
        assert option in done.stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--id", "0"], "--id must be 1..250"),
        (["--id", "3", "--speedup", "-2"], "--speedup"),
        (["--id", "3", "--lat", "91"], "--lat"),
        (["--id", "3", "--lon", "nan"], "--lon must be a finite number"),
        (["--id", "3", "--out", "tcp:1.2.3.4:5"], "udp:HOST:PORT"),
        (["--id", "3", "--out", "udp:no-such-host.invalid:14550"], "cannot resolve"),
        (["--id", "x"], "invalid int value"),
        (["--speedup", "2"], "--id"),
        (["--id", "3", "--params-file", "/nonexistent/dir/p.json"], "does not exist"),
    ],
)
def test_bad_arguments_one_line_nonzero(args: list[str], needle: str) -> None:
    done = _run(*args)
    assert done.returncode == 2
    assert "Traceback" not in done.stderr
    last = done.stderr.strip().splitlines()[-1]
    assert needle in last and "error" in last
