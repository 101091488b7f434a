"""The swarm key: where it comes from, and refusing to run without one.

Order: `--key-file FILE` (first line of the file, surrounding whitespace removed), else the
SWARM_KEY environment variable, else, only when explicitly run insecure for a demo, a fixed
public demo key (every demo node still signs and verifies, but anyone can forge). Without
any of these the process must not start: `resolve_key` raises MissingKeyError with a
message that says what to do.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

ENV_VAR = "SWARM_KEY"
MIN_KEY_BYTES = 16
INSECURE_DEMO_KEY = b"fixedwing-swarm-INSECURE-demo-key"


class MissingKeyError(RuntimeError):
    """No usable swarm key: the message says how to provide one."""


def resolve_key(
    key_file: str | os.PathLike[str] | None = None,
    *,
    env: Mapping[str, str] | None = None,
    insecure: bool = False,
) -> bytes:
    """The swarm key from --key-file, else SWARM_KEY, else the demo key if `insecure`.

    `env` defaults to os.environ (pass a dict in tests).
    """
    env = os.environ if env is None else env
    if key_file is not None:
        path = Path(key_file)
        try:
            text = path.read_bytes()
        except OSError as exc:
            raise MissingKeyError(f"cannot read swarm key file {path}: {exc.strerror or exc}") from exc
        lines = text.strip().splitlines()
        return _checked(lines[0].strip() if lines else b"", f"key file {path}")
    value = env.get(ENV_VAR, "")
    if value.strip():
        return _checked(value.strip().encode(), ENV_VAR)
    if insecure:
        return INSECURE_DEMO_KEY
    raise MissingKeyError(
        f"no swarm key: set {ENV_VAR}=<secret of at least {MIN_KEY_BYTES} bytes> or pass "
        "--key-file FILE (the same key on every node); for a demo only, run with --insecure "
        "to use a public key that anyone can forge"
    )


def _checked(key: bytes, source: str) -> bytes:
    if len(key) < MIN_KEY_BYTES:
        raise MissingKeyError(f"swarm key from {source} is {len(key)} bytes; use at least {MIN_KEY_BYTES}")
    return key
