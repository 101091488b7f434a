"""Strict mode: with SWARM_STRICT=1 a handler's exception that flight code counts and swallows
is raised instead.

In flight a handler bug must not take the aircraft or the companion down, so the endpoint's
message handlers and the companion's guarded steps count what they raise and go on. In tests
that turns a new bug into a counter nobody reads: the test suite sets SWARM_STRICT=1 (its
subprocesses inherit it), so the same bug fails the test that meets it.
"""

from __future__ import annotations

import os

STRICT_ENV = "SWARM_STRICT"


def strict() -> bool:
    """Whether swallowed handler exceptions should raise (read at each call: tests may flip it)."""
    return os.environ.get(STRICT_ENV, "") not in ("", "0")
