"""The app factory: `create_app(settings)` wires store, fleet, MAVLink links, fan-out and routes.

The lifespan owns every background task (one MAVLink link per aircraft, the telemetry
broadcaster, the bus receiver, the command runner) in an asyncio.TaskGroup and cancels
them on shutdown, then closes the tlogs and the store. Nothing is global: two apps in one
process share nothing.
"""

from __future__ import annotations

import asyncio
import time
from collections import Counter
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager
from typing import Any

from fastapi import FastAPI
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.utils import get_openapi
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from companion.net.bus import SwarmBus
from companion.net.clock import SwarmClock
from companion.net.keys import resolve_key
from companion.net.messages import GCS_ID
from companion.net.schedule import Schedule
from gcs import errors
from gcs.api.routes import aircraft, commands, health, logs, page, replay, scenarios, telemetry
from gcs.api.routes.page import LEAFLET_DIR, WEB_DIR
from gcs.autostart import autostart_scenario, run_autostart
from gcs.bus_sink import BusSink
from gcs.fanout import FanOut
from gcs.fleet import Fleet
from gcs.mavlink_client import MavlinkLink
from gcs.middleware import BodyLimit, CountRequests
from gcs.replay_sources import ReplayService, StationSource
from gcs.runner import CommandRunner
from gcs.settings import GcsSettings, resolve_token
from gcs.sink import CommandSink, UnwiredSink
from gcs.state import GcsState
from gcs.store import Store
from gcs.supervise import supervised
from station.director import Timing
from station.scenario import Scenario
from vehicle.mavlink.signing import read_key_file
from vehicle.mavlink.tlog import RotatingTlog

DB_NAME = "gcs.sqlite3"
# How uvicorn serves the app (python -m gcs and the tests alike). No per-message deflate: it
# compressed every telemetry frame once per client (half the ground station's CPU with 20
# clients); a 50-aircraft frame is about 26 kB, a few hundred kB/s per client uncompressed.
SERVER_OPTIONS: dict[str, Any] = {"ws": "websockets-sansio", "ws_per_message_deflate": False}
SWARM_WAIT_WALL_S = 120.0  # a started scenario fails when its swarm is not all heard by then


def swarm_clock(settings: GcsSettings) -> SwarmClock:
    """The companions' swarm clock (`--epoch`, `--speedup`); without an epoch it starts now."""
    return SwarmClock(time.time() if settings.epoch is None else settings.epoch, settings.speedup)


async def open_bus_sink(settings: GcsSettings, clock: SwarmClock) -> BusSink:
    """Join the swarm bus as node 255 on the swarm clock; MissingKeyError without a key."""
    key = resolve_key(settings.key_file, insecure=settings.insecure_demo_key)
    config = settings.bus_config()
    assert config is not None
    bus = await SwarmBus.live(node_id=GCS_ID, key=key, config=config, clock=clock, speedup=clock.speedup)
    return BusSink(bus, clock=clock)


def director_timing(speedup: float) -> Timing:
    """The live companions' schedule at this speedup (`Schedule.live`, as `python -m companion`
    uses), so deadlines follow theirs; the wait for the swarm to be heard is in wall seconds
    (processes start at wall speed), so it scales with the speedup."""
    return Timing(Schedule().live(speedup), swarm_timeout_s=SWARM_WAIT_WALL_S * speedup)


def openapi_with_scenario(app: FastAPI) -> dict[str, Any]:
    """The generated OpenAPI plus the scenario schema the upload route references (built once)."""
    if app.openapi_schema is None:
        spec = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        scenario = Scenario.model_json_schema(ref_template="#/components/schemas/{model}")
        schemas = spec.setdefault("components", {}).setdefault("schemas", {})
        for name, definition in scenario.pop("$defs", {}).items():
            schemas.setdefault(name, definition)
        schemas["Scenario"] = scenario
        app.openapi_schema = spec
    return app.openapi_schema


def create_app(settings: GcsSettings, sink: CommandSink | None = None, token: str | None = None) -> FastAPI:
    """Build the ground-station app; `token` overrides settings (the CLI resolves and prints it).

    `settings.autostart` is resolved here: a scenario that cannot be used raises ScenarioError.
    The MAVLink signing key file too: an unusable one raises SigningKeyError.
    `sink` replaces the default (the swarm bus when settings give one, else UnwiredSink);
    a BusSink passed in has its receiver run by the lifespan but is closed by its owner.
    """
    bearer = token if token is not None else resolve_token(settings)[0]
    autostart = autostart_scenario(settings.autostart, len(settings.aircraft)) if settings.autostart else None
    http_requests: Counter[tuple[str, int]] = Counter()
    key_file = settings.mavlink_signing_key_file
    mavlink_key = None if key_file is None else read_key_file(key_file)  # SigningKeyError if unusable

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        store = Store(settings.data_dir / DB_NAME)
        watched = tuple(a.id for a in settings.watch)
        members = [a.id for a in settings.aircraft]
        fleet = Fleet(members, settings.origin, settings.link_timeout_s, mavlink_key, watched)
        clock = swarm_clock(settings)
        try:
            wants_bus = sink is None and settings.bus_config() is not None
            bus_sink = await open_bus_sink(settings, clock) if wants_bus else None
        except BaseException:
            store.close()
            raise
        state = GcsState(
            settings=settings,
            token=bearer,
            store=store,
            fleet=fleet,
            fanout=FanOut(settings.ws_queue_frames),
            sink=sink if sink is not None else bus_sink if bus_sink is not None else UnwiredSink(),
            http_requests=http_requests,
        )
        app.state.gcs = state
        runner = CommandRunner(state, clock, director_timing(clock.speedup))
        app.state.runner = runner
        app.state.replay = ReplayService(StationSource(state), bearer)  # its recorded flights
        tlogs = [
            RotatingTlog(settings.data_dir / "tlogs", a.id, settings.tlog_max_bytes, settings.tlog_keep_files)
            for a in settings.vehicles()
        ]

        def arrived(_aircraft: int, _count: int) -> None:
            state.telemetry_arrived.set()

        links = [
            MavlinkLink(
                a,
                fleet.aircraft[a.id],
                tlog,
                settings.reconnect_min_s,
                settings.reconnect_max_s,
                on_messages=arrived,
            )
            for a, tlog in zip(settings.vehicles(), tlogs, strict=True)
        ]
        state.links = {link.endpoint.id: link for link in links}
        if autostart is not None:  # before the API takes a command: the launch is queued first
            app.state.autostart = await run_autostart(state, runner, autostart)
        try:
            async with asyncio.TaskGroup() as group:
                restarts = state.task_restarts
                jobs: dict[str, Callable[[], Awaitable[None]]] = {
                    f"link-{link.endpoint.id}": link.run for link in links
                }
                jobs["telemetry"] = lambda: telemetry.broadcast_frames(state, clock)
                jobs["runner"] = runner.run
                bus = state.sink
                if isinstance(bus, BusSink):  # ours or the caller's: its receiver runs here
                    jobs["bus"] = lambda: bus.run(runner.on_envelope)
                tasks = [group.create_task(supervised(name, job, restarts)) for name, job in jobs.items()]
                try:
                    yield
                finally:
                    for task in tasks:
                        task.cancel()
        finally:
            for tlog in tlogs:
                tlog.close()
            if bus_sink is not None:
                bus_sink.close()
            store.close()

    app = FastAPI(
        title="fixedwing-swarm ground station",
        version="0.1.0",
        description="Scenarios, formation and obstacle commands, aircraft telemetry and the live map. "
        "Every POST needs `Authorization: Bearer <token>`.",
        lifespan=lifespan,
    )
    app.add_exception_handler(RequestValidationError, errors.validation_error)
    app.add_exception_handler(StarletteHTTPException, errors.http_error)
    routers = [m.router for m in (scenarios, aircraft, commands, logs, telemetry, health, replay, page)]
    for router in routers:
        app.include_router(router)
    app.openapi = lambda: openapi_with_scenario(app)  # type: ignore[method-assign]
    app.state.route_methods = errors.route_methods([r for router in routers for r in router.routes])
    # before /static, which would otherwise take /static/leaflet/... for one of the page's own files
    app.mount("/static/leaflet", StaticFiles(directory=LEAFLET_DIR), name="leaflet")
    app.mount("/static", StaticFiles(directory=WEB_DIR), name="static")
    app.add_middleware(BodyLimit, max_bytes=settings.max_body_bytes)
    app.add_middleware(CountRequests, counter=http_requests)
    return app
