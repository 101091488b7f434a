"""Background tasks that come back: a ground-station task (a MAVLink link, the telemetry
broadcaster, the command runner, the bus receiver) that raises is logged, counted and started
again after a pause, so one bug in one of them does not stop the others or the API.

In strict mode (`vehicle.strict`, set by the test suite) the exception is raised instead.
"""

from __future__ import annotations

import asyncio
import logging
from collections import Counter
from collections.abc import Awaitable, Callable

from vehicle.strict import strict

RESTART_PAUSE_S = 1.0  # before a task that raised runs again (a bug that raises at once does not spin)

log = logging.getLogger(__name__)


async def supervised(
    name: str, run: Callable[[], Awaitable[None]], restarts: Counter[str], pause_s: float = RESTART_PAUSE_S
) -> None:
    """Run `run()` until cancelled; whenever it raises, log it, count it in `restarts[name]`, wait
    `pause_s` and run it again. A return ends the supervision (the task's work is done)."""
    while True:
        try:
            await run()
            return
        except asyncio.CancelledError:
            raise
        except Exception:
            if strict():
                raise
            restarts[name] += 1
            log.exception("ground station task %s failed (restart %d)", name, restarts[name])
        await asyncio.sleep(pause_s)
