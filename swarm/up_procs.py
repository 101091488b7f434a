"""The process side of `swarm up`: port checks, children in their own process groups, stopping.

Every child gets its own process group (so a terminal's Ctrl-C reaches only `swarm up`, which
then stops the children in order) and, on Linux, dies with SIGTERM should `swarm up` itself
die (PR_SET_PDEATHSIG), so no child outlives it. Each child writes stdout and stderr to
`<log_dir>/<name>.log`, unbuffered.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import IO

from swarm.up_plan import HOST, ProcessSpec, UpError

PR_SET_PDEATHSIG = 1
STOP_TIMEOUT_S = 15.0


class Stopped(Exception):
    """A SIGINT or SIGTERM asked swarm up to stop."""


def check_ports(wanted: Iterable[tuple[str, str, int]], address: str = HOST) -> None:
    """UpError for the first port something else holds on `address` (the swarm's children would
    fail on it)."""
    for what, proto, port in wanted:
        kind = socket.SOCK_STREAM if proto == "tcp" else socket.SOCK_DGRAM
        with socket.socket(socket.AF_INET, kind) as sock:
            if proto == "tcp":  # as the servers do: a closing connection in TIME_WAIT is no clash
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                # the bus listens on the broadcast address: any socket on its port is another swarm
                sock.bind(("" if what == "the swarm bus" else address, port))
            except OSError as exc:
                if exc.errno == errno.EADDRNOTAVAIL:
                    raise UpError(f"{address} is not an address of this host (the host file's?)") from None
                raise UpError(f"{proto} port {port} for {what} is in use (another swarm running?)") from None


def _die_with_parent() -> Callable[[], None] | None:
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return None

    def preexec() -> None:
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)

    return preexec


COMPANION_PREFIX = "companion-"


class Children:
    """The running children of one `swarm up`, by name, started in order."""

    def __init__(self, log_dir: Path, env: dict[str, str]) -> None:
        self.log_dir = log_dir
        self.env = {**env, "PYTHONUNBUFFERED": "1"}
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self._logs: list[IO[bytes]] = []
        self._preexec = _die_with_parent()
        self._gone: set[str] = set()  # companions that exited, reported

    def spawn(self, spec: ProcessSpec) -> subprocess.Popen[bytes]:
        log = (self.log_dir / f"{spec.name}.log").open("wb")
        self._logs.append(log)
        proc = subprocess.Popen(
            [sys.executable, *spec.args],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=self.env,
            process_group=0,
            preexec_fn=self._preexec,
        )
        self.procs[spec.name] = proc
        return proc

    def check(self) -> list[str]:
        """UpError naming the first vehicle or ground station that has exited, with the last line
        of its log. A companion that exits does not stop the swarm (its vehicle flies its
        companion-loss failsafe, the swarm goes on without it): the lines saying so, once each."""
        notices = []
        for name, proc in self.procs.items():
            code = proc.poll()
            if code is None:
                continue
            if not name.startswith(COMPANION_PREFIX):
                raise UpError(f"{name} exited with code {code}: {self.last_line(name)}")
            if name not in self._gone:
                self._gone.add(name)
                aircraft = name.removeprefix(COMPANION_PREFIX)
                notices.append(
                    f"{name} exited with code {code} ({self.last_line(name)}); aircraft {aircraft}"
                    " flies its companion-loss failsafe, the swarm goes on without it"
                )
        return notices

    def last_line(self, name: str) -> str:
        try:
            lines = (self.log_dir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        except OSError:
            return "(no log)"
        errors = [line for line in lines if "error" in line.lower()]
        return (errors or lines or ["(empty log)"])[-1].strip()

    def stop_all(self, timeout_s: float = STOP_TIMEOUT_S) -> list[str]:
        """Stop the children in waves, the last started kind first (ground station, companions,
        then vehicles, so no vehicle stops under a connected client): SIGTERM each running
        child's group, wait, then SIGKILL what is left. Closes the logs; returns who was killed."""
        waves: dict[str, list[tuple[str, subprocess.Popen[bytes]]]] = {}
        for name, proc in self.procs.items():
            waves.setdefault(name.split("-")[0], []).append((name, proc))
        killed: list[str] = []
        try:
            for wave in reversed(waves.values()):
                killed += _stop_wave(wave, timeout_s)
        finally:
            for log in self._logs:
                log.close()
        return killed


def _stop_wave(procs: list[tuple[str, subprocess.Popen[bytes]]], timeout_s: float) -> list[str]:
    running = [(n, p) for n, p in procs if p.poll() is None]
    for _name, proc in running:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGTERM)
    killed = []
    deadline = time.monotonic() + timeout_s
    for name, proc in running:
        try:
            proc.wait(timeout=max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            killed.append(name)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the group: anything the child started
        proc.wait()
    return killed
