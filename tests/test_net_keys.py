"""Swarm key resolution: file beats environment, insecure only on request, clear refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from companion.net.__main__ import main
from companion.net.keys import INSECURE_DEMO_KEY, MIN_KEY_BYTES, MissingKeyError, resolve_key

SECRET = "s3cret-swarm-key-for-tests"


def test_key_file_first_line_is_the_key_and_beats_the_environment(tmp_path: Path) -> None:
    path = tmp_path / "swarm.key"
    path.write_bytes(b"  file-key-0123456789abcdef \n# comment\n")
    assert resolve_key(path, env={"SWARM_KEY": SECRET}) == b"file-key-0123456789abcdef"


def test_environment_key_when_no_file() -> None:
    assert resolve_key(None, env={"SWARM_KEY": f" {SECRET}\n"}) == SECRET.encode()


def test_refuses_to_start_without_a_key() -> None:
    for env in ({}, {"SWARM_KEY": ""}, {"SWARM_KEY": "   "}):
        with pytest.raises(MissingKeyError, match=r"SWARM_KEY.*--key-file.*--insecure"):
            resolve_key(None, env=env)


def test_insecure_demo_key_only_when_asked_and_never_over_a_real_key() -> None:
    assert resolve_key(None, env={}, insecure=True) == INSECURE_DEMO_KEY
    assert resolve_key(None, env={"SWARM_KEY": SECRET}, insecure=True) == SECRET.encode()


def test_unreadable_empty_or_short_keys_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(MissingKeyError, match="cannot read swarm key file"):
        resolve_key(tmp_path / "missing.key", env={"SWARM_KEY": SECRET})
    empty = tmp_path / "empty.key"
    empty.write_bytes(b"\n\n")
    with pytest.raises(MissingKeyError, match="0 bytes"):
        resolve_key(empty, env={})
    with pytest.raises(MissingKeyError, match=f"at least {MIN_KEY_BYTES}"):
        resolve_key(None, env={"SWARM_KEY": "short"})


def test_bus_monitor_refuses_to_start_without_a_key(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("SWARM_KEY", raising=False)
    assert main(["listen", "--timeout", "0.01"]) == 2
    assert "no swarm key" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ("{bad", "bad --fields"),
        ("[1, 2]", "JSON object"),
        ('{"command_id": 1, "kind": "takeoff"}', "takeoff"),
        ('{"command_id": 1}', "bad --fields"),
    ],
)
def test_bus_sender_refuses_bad_fields_clearly(
    fields: str, message: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setenv("SWARM_KEY", SECRET)
    assert main(["send", "--id", "255", "--type", "Command", "--fields", fields]) == 2
    assert message in capsys.readouterr().err
