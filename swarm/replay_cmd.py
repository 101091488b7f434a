"""`swarm replay DIR`: the map page replaying a `swarm run` output folder, in the browser.

Starts `python -m gcs --replay DIR --host H --port P` as a child process (the swarm shell never
imports the ground station's) with a fresh token in SWARM_GCS_TOKEN, waits until it listens,
prints the page's URL with the token in its fragment, and stops it on Ctrl-C. A DIR without
report.json or tlogs/ is one line and exit 2, before anything starts; whatever else the child
finds wrong (an unreadable report, a port in use) is its own one line and exit code.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

STARTUP_S = 30.0  # the child must listen by then
STOP_S = 10.0  # after Ctrl-C, the child's graceful shutdown before it is killed


def folder_problem(directory: Path) -> str | None:
    """Why `directory` is not a run folder `swarm run` wrote, or None."""
    if not directory.is_dir():
        return f"{directory}: not a directory"
    if not (directory / "report.json").is_file():
        return f"{directory}: no report.json (not a swarm run output folder)"
    tlogs = directory / "tlogs"
    if not tlogs.is_dir() or not any(tlogs.glob("aircraft-*.tlog*")):
        return f"{directory}: no tlogs/aircraft-<id>.tlog (not a swarm run output folder)"
    return None


def replay_command(directory: Path, host: str, port: int) -> list[str]:
    return [sys.executable, "-m", "gcs", "--replay", str(directory), "--host", host, "--port", str(port)]


def _listening(host: str, port: int) -> bool:
    target = "127.0.0.1" if host in ("0.0.0.0", "") else host
    try:
        with socket.create_connection((target, port), timeout=0.5):
            return True
    except OSError:
        return False


def run_replay(directory: Path, host: str, port: int, say: Callable[[str], None] = print) -> int:
    """Serve the replay until Ctrl-C (or the child ends); the exit code (2: not a run folder)."""
    problem = folder_problem(directory)
    if problem is not None:
        print(f"swarm replay: error: {problem}", file=sys.stderr)
        return 2
    token = secrets.token_urlsafe(24)
    env = {**os.environ, "SWARM_GCS_TOKEN": token}
    child = subprocess.Popen(replay_command(directory.absolute(), host, port), env=env)
    try:
        deadline = time.monotonic() + STARTUP_S
        while not _listening(host, port):
            if child.poll() is not None:
                return child.returncode
            if time.monotonic() > deadline:
                print(
                    f"swarm replay: error: the replay server did not listen within {STARTUP_S:.0f} s",
                    file=sys.stderr,
                )
                return 1
            time.sleep(0.1)
        shown = "127.0.0.1" if host in ("0.0.0.0", "") else host
        say(f"replay of {directory}: http://{shown}:{port}/#replay=run&token={token}  (Ctrl-C stops it)")
        return child.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        _stop(child)


def _stop(child: subprocess.Popen[bytes]) -> None:
    """Stop the child: SIGINT (uvicorn's graceful shutdown, as Ctrl-C gives it), then a kill."""
    if child.poll() is not None:
        return
    child.send_signal(signal.SIGINT)
    try:
        child.wait(STOP_S)
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
