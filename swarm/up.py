"""`swarm up`: a whole swarm as local processes on loopback, driven through the ground station.

Checks everything it can before starting anything (scenario, -n, swarm key, every port),
then starts N vehicles, N companions and one ground station on one swarm clock (epoch =
now, `--speedup`) and one swarm key, waits until the ground station sees every aircraft,
uploads the scenario and starts it over the REST API (the ground station runs its timeline),
prints the map URL, the token and every aircraft's MAVLink ports, and shows each command's
status as it changes. With `--mavlink-signing` it first writes a fresh MAVLink signing
passphrase (0600) into the data dir, hands its path to every child and prints the path (never
the passphrase). SIGINT or SIGTERM stops every child (their process groups), waits for them and
removes `<data dir>/swarm.json` (and the passphrase file). Errors are one line on stderr: exit 2
for bad input, 1 when the swarm cannot start or a child dies.
"""

from __future__ import annotations

import json
import os
import secrets
import signal
import sys
import threading
import time
import urllib.error
import urllib.request
from collections.abc import Callable
from pathlib import Path
from types import FrameType
from typing import Any, TextIO

from companion.net.keys import MissingKeyError, resolve_key
from station.scenario import Scenario
from swarm.files import write_atomic
from swarm.up_plan import (
    MAX_LOCAL_COUNT,
    Placement,
    UpError,
    UpOptions,
    check_options,
    check_watch,
    loopback_placement,
    mavlink_key_path,
    ports_in_use_plan,
    process_specs,
    resolve_placement,
    resolve_scenario,
    vehicle_ports,
    write_scenario,
)
from swarm.up_procs import Children, Stopped, check_ports
from vehicle.ports import MAX_AIRCRAFT_ID

READY_TIMEOUT_S = 180.0  # wall seconds for the vehicles to load and the ground station to see them
POLL_S = 0.2
POST_TIMEOUT_S = 60.0  # a ground station starting beside 2N processes on 2 cores can take a while
PROGRESS_EVERY_S = 2.0  # wall seconds between looks at the command statuses


class GcsApi:
    """The few REST calls swarm up makes (stdlib HTTP, loopback)."""

    def __init__(self, url: str, token: str) -> None:
        self.url = url
        self.token = token

    def call(self, method: str, path: str, body: Any = None, timeout_s: float = 5.0) -> Any:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(self.url + path, data=data, method=method)
        request.add_header("Content-Type", "application/json")
        if method == "POST":
            request.add_header("Authorization", f"Bearer {self.token}")
        try:
            with urllib.request.urlopen(request, timeout=timeout_s) as response:
                return json.loads(response.read())
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode(errors="replace")[:300]
            raise UpError(f"ground station answered {exc.code} to {method} {path}: {detail}") from None

    def post(self, path: str, body: Any = None) -> Any:
        """A POST the launch cannot go on without; UpError when it is not answered in time."""
        try:
            return self.call("POST", path, body, timeout_s=POST_TIMEOUT_S)
        except (OSError, ValueError) as exc:
            raise UpError(
                f"the ground station did not answer POST {path} within {POST_TIMEOUT_S:g} s ({exc}); "
                "see logs/gcs.log"
            ) from None

    def started(self) -> dict[str, Any]:
        """The start the ground station queued before its API opened (`--autostart`)."""
        starts = [c for c in self.call("GET", "/api/commands") if c["kind"] == "start"]
        if not starts:
            raise UpError("the ground station did not start the scenario; see logs/gcs.log")
        newest = starts[0]
        return {"scenario_id": newest["scenario_id"], "command_id": newest["id"], "status": newest["status"]}

    def reachable(self) -> bool:
        try:
            return bool(self.call("GET", "/healthz"))
        except (OSError, ValueError):
            return False

    def aircraft_with_fix(self) -> int:
        try:
            rows = self.call("GET", "/api/aircraft")
        except (OSError, ValueError):
            return 0
        return sum(1 for row in rows if row.get("x_m") is not None)


def _wait(predicate: Callable[[], bool], what: str, children: Children, stop: threading.Event) -> None:
    deadline = time.monotonic() + READY_TIMEOUT_S
    while not predicate():
        for notice in children.check():  # while the swarm starts, any child gone stops it
            raise UpError(notice.split(";")[0])
        if stop.is_set():
            raise Stopped
        if time.monotonic() > deadline:
            raise UpError(f"timed out after {READY_TIMEOUT_S:g} s waiting for {what}")
        stop.wait(POLL_S)


def write_signing_key(path: Path) -> None:
    """A fresh random passphrase (URL-safe ASCII, what MAVProxy's `signing key` takes) in a file
    only its owner can read, replaced atomically."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as file:
        file.write(secrets.token_urlsafe(24) + "\n")
    os.replace(tmp, path)


def _summary(
    scenario: Scenario, options: UpOptions, placement: Placement, url: str, token: str, out: TextIO
) -> dict[str, Any]:
    n, here = scenario.aircraft.count, len(placement.aircraft)
    counted = f"{n} aircraft" if here == n else f"{here} of {n} aircraft on {placement.bind}"
    lines = [
        f"swarm up: {counted} ({scenario.name}), speedup {options.speedup:g}, swarm bus "
        f"{placement.bus_description(options.bus_port)}, logs in {options.data_dir / 'logs'}",
    ]
    if placement.gcs:
        lines += [f"ground station: {url}/  API docs: {url}/docs", f"live map: {url}/#token={token}"]
        lines.append(f"API token: {token}")
    if placement.router is not None:
        lines.append(f"Zenoh router: {placement.router}")
    if placement.pushes(options):
        targets = " ".join(f"udp:{host}:{port}" for host, port in placement.pushes(options))
        lines.append(f"MAVLink of every aircraft pushed to {targets} (QGroundControl: just start it)")
    aircraft = []
    for i in placement.aircraft:
        tcp, udp = vehicle_ports(i)
        lines.append(f"aircraft {i}: MAVLink tcp:{placement.bind}:{tcp} udp:{placement.bind}:{udp}")
        aircraft.append({"id": i, "tcp": tcp, "udp": udp})
    key_path = mavlink_key_path(options)
    if key_path is not None:
        lines.append(f"MAVLink signing required on every vehicle; passphrase in {key_path}")
    print("\n".join(lines), file=out, flush=True)
    pushes = [f"{host}:{port}" for host, port in placement.pushes(options)]
    info = {"url": url, "token": token, "bus_port": options.bus_port, "gcs_udp": pushes, "aircraft": aircraft}
    return info | ({} if key_path is None else {"mavlink_signing_key_file": str(key_path)})


def _show_progress(api: GcsApi, shown: dict[int, str], out: TextIO) -> None:
    try:
        commands = api.call("GET", "/api/commands")
    except (OSError, ValueError):
        return
    for c in reversed(commands):
        text = f"{c['status']} (rounds {c['comm_rounds'] or 0})"
        if shown.get(c["id"]) != text:
            shown[c["id"]] = text
            print(f"command {c['id']} {c['kind']}: {text}", file=out, flush=True)


def _install_stop() -> threading.Event:
    stop = threading.Event()

    def handler(signum: int, frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return stop


def prepare(options: UpOptions, env: dict[str, str]) -> tuple[Scenario, Placement]:
    """Everything checked before any process starts; UpError (one line) on the first problem."""
    placement, swarm_count = resolve_placement(options)
    check_options(options, MAX_LOCAL_COUNT if placement is None else MAX_AIRCRAFT_ID)
    scenario = resolve_scenario(options, swarm_count)
    placement = placement or loopback_placement(scenario.aircraft.count, options.bus)
    check_watch(scenario, options)
    try:
        resolve_key(str(options.key_file) if options.key_file else None, env=env, insecure=options.insecure)
    except (MissingKeyError, OSError, ValueError) as exc:
        raise UpError(str(exc).splitlines()[0]) from None
    check_ports(ports_in_use_plan(scenario, options, placement), placement.bind)
    return scenario, placement


def run_up(options: UpOptions, out: TextIO = sys.stdout, err: TextIO = sys.stderr) -> int:
    """The whole `swarm up`; returns the exit code."""
    stop = _install_stop()
    env = dict(os.environ)
    try:
        scenario, placement = prepare(options, env)
        log_dir = options.data_dir / "logs"
        log_dir.mkdir(parents=True, exist_ok=True)
        key_path = mavlink_key_path(options)
        if key_path is not None:
            write_signing_key(key_path)
    except (UpError, OSError) as exc:
        print(f"swarm up: error: {exc}", file=err)
        return 2
    token = env.get("SWARM_GCS_TOKEN") or secrets.token_urlsafe(24)
    env["SWARM_GCS_TOKEN"] = token
    url = f"http://{placement.bind}:{options.gcs_port}"
    api = GcsApi(url, token)
    children = Children(log_dir, env)
    state_file = options.data_dir / "swarm.json"
    code = 0
    try:
        epoch_s = placement.epoch(time.time())
        write_scenario(scenario, options)  # the ground station starts it before its API opens
        for spec in process_specs(scenario, options, epoch_s, placement):
            children.spawn(spec)
        n, here = scenario.aircraft.count, len(placement.aircraft)
        gcs = " and the ground station" if placement.gcs else ""
        print(f"swarm up: starting {here} vehicles, {here} companions{gcs}", file=out, flush=True)
        started: dict[str, Any] = {}
        if placement.gcs:
            _wait(api.reachable, "the ground station", children, stop)
            _wait(lambda: api.aircraft_with_fix() >= n, "telemetry from every aircraft", children, stop)
            started = api.started()
        info = _summary(scenario, options, placement, url, token, out)
        pids = {name: p.pid for name, p in children.procs.items()}
        clock = {"epoch_s": epoch_s, "speedup": options.speedup}
        write_atomic(state_file, json.dumps({**info, **clock, **started, "pids": pids}, indent=2) + "\n")
        shown: dict[int, str] = {}
        while not stop.is_set():
            for notice in children.check():
                print(f"swarm up: {notice}", file=out, flush=True)
            if placement.gcs:
                _show_progress(api, shown, out)
            stop.wait(PROGRESS_EVERY_S)
    except Stopped:
        pass
    except UpError as exc:
        print(f"swarm up: error: {exc}", file=err, flush=True)
        code = 1
    finally:
        print("swarm up: stopping", file=out, flush=True)
        killed = children.stop_all()
        state_file.unlink(missing_ok=True)
        if key_path is not None:
            key_path.unlink(missing_ok=True)
        if killed:
            print(f"swarm up: killed {', '.join(killed)} (did not stop in time)", file=err, flush=True)
        print("swarm up: stopped", file=out, flush=True)
    return code
