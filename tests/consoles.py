"""Consoles on the far side of a vehicle's link, for the live tests: a UDP console that answers
as QGroundControl does, and MAVProxy as a child process."""

from __future__ import annotations

import contextlib
import queue
import re
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

M = mavlink2


class UdpConsole:
    """One UDP link's receiving and answering side, as QGroundControl runs it (`key`: signed)."""

    def __init__(self, sock: socket.socket, system_id: int = 255, key: bytes | None = None) -> None:
        self.sock = sock
        self.mav = M.MAVLink(None, system_id, 190)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = int((time.time() - 1_420_070_400) * 100_000)
        self.parser = M.MAVLink(None)
        self.peers: dict[int, tuple[str, int]] = {}  # system id -> address its frames come from

    def receive(self, seconds: float) -> list[M.MAVLink_message]:
        deadline = time.monotonic() + seconds
        messages = []
        while time.monotonic() < deadline:
            try:
                data, addr = self.sock.recvfrom(65536)
            except TimeoutError:
                continue
            for msg in self.parser.parse_buffer(data) or []:
                self.peers.setdefault(msg.get_srcSystem(), addr)
                messages.append(msg)
        return messages

    def send(self, msg: M.MAVLink_message) -> None:
        data = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) & 0xFF
        for addr in set(self.peers.values()):
            self.sock.sendto(data, addr)

    def command(
        self,
        msg: M.MAVLink_command_long_message,
        tries: int = 4,
        ack_wait_s: float = 1.5,
        settle_s: float = 1.0,
    ) -> list[M.MAVLink_message]:
        """Send a COMMAND_LONG as the MAVLink command protocol has a console do it: again, with
        `confirmation` counting the resends, while its target has not acked it within
        `ack_wait_s`; then `settle_s` more for what follows the ack. Everything received is returned."""
        received: list[M.MAVLink_message] = []
        for confirmation in range(tries):
            msg.confirmation = confirmation
            self.send(msg)
            window = self.receive(ack_wait_s)
            received += window
            if any(acks_of(window, msg.target_system, msg.command)):
                return received + self.receive(settle_s)
        return received


def answers(messages: list[M.MAVLink_message], kind: str) -> set[int]:
    return {m.get_srcSystem() for m in messages if m.get_type() == kind}


def acks_of(messages: list[M.MAVLink_message], system_id: int, command: int) -> list[M.MAVLink_message]:
    """The COMMAND_ACKs of `command` that came from `system_id`."""
    return [
        m
        for m in messages
        if m.get_type() == "COMMAND_ACK" and m.get_srcSystem() == system_id and m.command == command
    ]


class MavproxyConsole:
    """MAVProxy as a child process; lines from its stdout are awaited with timeouts."""

    def __init__(self, args: list[str], cwd: Path) -> None:
        self.proc = subprocess.Popen(
            args, cwd=cwd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        self.lines: queue.Queue[str] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line.rstrip("\n"))

    def send(self, command: str) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(self, pattern: str, timeout_s: float = 30.0) -> str:
        regex = re.compile(pattern)
        while True:
            try:
                line = self.lines.get(timeout=timeout_s)
            except queue.Empty:
                raise AssertionError(f"MAVProxy never printed {pattern!r}; saw: {self.seen[-20:]}") from None
            self.seen.append(line)
            if regex.search(line):
                return line

    def printed(self, pattern: str, timeout_s: float) -> bool:
        """Whether a line matching `pattern` comes within `timeout_s` (lines before it are consumed)."""
        with contextlib.suppress(AssertionError):
            self.expect(pattern, timeout_s)
            return True
        return False

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.communicate(timeout=10)


def mavproxy(master: str, state_dir: Path, modules: str) -> MavproxyConsole:
    """MAVProxy headless on `master`, its state and tlog in `state_dir`, with only `modules`."""
    mavproxy = str(Path(sys.executable).with_name("mavproxy.py"))
    return MavproxyConsole(
        [
            sys.executable,
            mavproxy,
            f"--master={master}",
            f"--state-basedir={state_dir}",
            f"--logfile={state_dir / 'mav.tlog'}",
            f"--default-modules={modules}",
        ],
        state_dir,
    )


def never_prints(console: MavproxyConsole, pattern: str, seconds: float) -> None:
    """No line matching `pattern` for `seconds`."""
    deadline = time.monotonic() + seconds
    while (left := deadline - time.monotonic()) > 0:
        try:
            line = console.lines.get(timeout=left)
        except queue.Empty:
            return
        console.seen.append(line)
        assert not re.search(pattern, line), f"MAVProxy printed {line!r}"
