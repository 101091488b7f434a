"""A ground-station background task that raises is logged, counted and started again; the API
and the other tasks go on. In strict mode (the suite's default) it raises instead."""

from __future__ import annotations

import asyncio
from collections import Counter
from pathlib import Path

import httpx
import pytest
from gcs_support import ServedApp, wait_until

from gcs.api.routes import telemetry
from gcs.app import create_app
from gcs.settings import AircraftEndpoint, GcsSettings
from gcs.supervise import supervised


def test_a_task_that_raises_is_restarted_and_counted(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("SWARM_STRICT", "0")
    calls: list[int] = []

    async def flaky() -> None:
        calls.append(1)
        if len(calls) < 3:
            raise RuntimeError("a bug")

    restarts: Counter[str] = Counter()
    asyncio.run(supervised("flaky", flaky, restarts, pause_s=0.0))
    assert len(calls) == 3 and restarts == {"flaky": 2}


def test_strict_mode_raises_and_cancellation_is_not_a_failure(monkeypatch: pytest.MonkeyPatch) -> None:
    async def broken() -> None:
        raise RuntimeError("a bug")

    monkeypatch.setenv("SWARM_STRICT", "1")
    with pytest.raises(RuntimeError):
        asyncio.run(supervised("broken", broken, Counter(), pause_s=0.0))

    async def cancel_it() -> Counter[str]:
        restarts: Counter[str] = Counter()
        task = asyncio.create_task(supervised("idle", lambda: asyncio.sleep(60), restarts))
        await asyncio.sleep(0.01)
        task.cancel()
        with pytest.raises(asyncio.CancelledError):
            await task
        return restarts

    assert asyncio.run(cancel_it()) == Counter()


def test_the_broadcaster_failing_once_comes_back_and_rest_keeps_serving(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("SWARM_STRICT", "0")
    real = telemetry.broadcast_frames
    failures: list[int] = []

    async def fails_once(state: object) -> None:
        if not failures:
            failures.append(1)
            raise RuntimeError("a bug in the broadcaster")
        await real(state)  # type: ignore[arg-type]

    monkeypatch.setattr(telemetry, "broadcast_frames", fails_once)
    settings = GcsSettings(data_dir=tmp_path, aircraft=[AircraftEndpoint(id=1)])
    with ServedApp(create_app(settings, token="t")) as served, httpx.Client(base_url=served.url) as client:
        health = wait_until(
            lambda: (h := client.get("/healthz").json())["task_restarts"].get("telemetry") == 1 and h,
            what="the broadcaster's restart",
        )
        assert health["status"] == "ok" and set(health["task_restarts"]) == {"telemetry"}
        assert client.get("/api/aircraft").status_code == 200
