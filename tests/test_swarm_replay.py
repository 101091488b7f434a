"""`swarm replay DIR` as a user runs it: a DIR that is not a run folder is one line and exit 2;
a run folder flown in the test is served by `python -m gcs --replay` on a free loopback port
(the URL printed with the token in its fragment), answers the replay API with that token, and
Ctrl-C (SIGINT) stops it and its server."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import httpx
import pytest
from gcs_support import free_socket
from replay_support import make_run_folder

ROOT = Path(__file__).resolve().parents[1]


def swarm(*args: str) -> list[str]:
    return [sys.executable, "-m", "swarm", *args]


@pytest.mark.parametrize("what", ["missing", "empty", "no-tlogs"])
def test_a_dir_that_is_not_a_run_folder_is_one_line_and_exit_2(tmp_path: Path, what: str) -> None:
    directory = tmp_path / "out"
    if what != "missing":
        directory.mkdir()
    if what == "no-tlogs":
        (directory / "report.json").write_text("{}")
    done = subprocess.run(
        swarm("replay", str(directory)), capture_output=True, text=True, timeout=60, cwd=ROOT
    )
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("swarm replay: error: "), done.stderr
    assert "Traceback" not in done.stderr and done.stdout == ""


def test_a_run_folder_is_served_until_ctrl_c(tmp_path: Path) -> None:
    out = tmp_path / "out"
    make_run_folder(out)
    with free_socket() as sock:
        port = sock.getsockname()[1]
    base = f"http://127.0.0.1:{port}"
    command = swarm("replay", str(out), "--port", str(port))
    with subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT
    ) as child:
        try:
            assert child.stdout is not None
            printed = [
                child.stdout.readline() for _ in range(2)
            ]  # the server's line, then ours once it listens
            line = next((p for p in printed if p.startswith(f"replay of {out}: ")), "")
            assert line.startswith(f"replay of {out}: http://127.0.0.1:{port}/#replay=run&token="), printed
            token = parse_qs(urlsplit(line.split(": ", 1)[1].split()[0]).fragment)["token"][0]
            assert httpx.get(f"{base}/api/replay/flights").status_code == 401
            flights = httpx.get(f"{base}/api/replay/flights", headers={"Authorization": f"Bearer {token}"})
            assert flights.status_code == 200
            assert [(f["flight"], f["name"], f["aircraft"]) for f in flights.json()] == [
                ("run", "replay-test", [1, 2, 3, 4])
            ]
            assert 'data-replay="run"' in httpx.get(f"{base}/").text
            child.send_signal(signal.SIGINT)
            assert child.wait(30) == 0
        finally:
            if child.poll() is None:
                child.kill()
            child.communicate(timeout=30)
    with pytest.raises(httpx.TransportError):
        httpx.get(f"{base}/api/replay/flights", timeout=2)  # its server went with it
