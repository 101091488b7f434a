"""The pilot's word wins, and a vehicle whose companion dies fails safe: `swarm up -n 4`.

A console on aircraft 3's own UDP port puts it in LOITER: the vehicle says the console has it,
the ground station shows `console`, and a switch posted next is flown by the other three
(aircraft 3 stays in LOITER). Released over REST, it is the swarm's again. Then aircraft 2's
companion is SIGKILLed: its vehicle is in RTL or LOITER under its failsafe within 30 swarm
seconds, and the next switch is done without it.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import socket
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import SPEEDUP
from consoles import M, UdpConsole, acks_of
from test_swarm_up import AUTH, command_done, run_swarm_up, swarm_up, wait_for

from vehicle.geo import LocalFrame
from vehicle.mavlink.authority import MIN_SILENCE_S
from vehicle.ports import udp_port

__all__ = ["swarm_up"]  # the fixture, shared with test_swarm_up

# 30 swarm s, or the failsafe's floor on the runtime's clock at this speedup if that is longer
FAILSAFE_WITHIN_SWARM_S = max(30.0, MIN_SILENCE_S * SPEEDUP)


def aircraft(client: httpx.Client, ident: int) -> dict[str, Any]:
    row: dict[str, Any] = client.get(f"/api/aircraft/{ident}").json()
    return row


def wait_assembled(client: httpx.Client, up: Any) -> None:
    """Until the startup assembly is done (the swarm is in formation)."""

    def assembled() -> dict[str, Any] | None:
        try:
            commands = client.get("/api/commands").json()
        except httpx.TransportError:
            return None
        return next((c for c in commands if c["kind"] == "assemble" and c["status"] == "done"), None)

    wait_for(assembled, 240, "the startup assembly done", up)


def with_logs(ctx: dict[str, Any], flight: Any) -> None:
    """Fly `flight(ctx, up)`; a failed assertion carries the tail of every process log."""
    try:
        flight(ctx, ctx["up"])
    except AssertionError as exc:
        logs = "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-1500:]}"
            for p in sorted((ctx["data"] / "logs").glob("*.log"))
        )
        raise AssertionError(f"{exc}\n{logs}") from None


def switch(client: httpx.Client, shape: str) -> dict[str, Any]:
    posted: dict[str, Any] = client.post("/api/commands/switch", json={"formation": {"shape": shape}}).json()
    return posted


@pytest.mark.slow
def test_a_console_takeover_and_a_dead_companion(swarm_up: dict[str, Any]) -> None:
    with_logs(swarm_up, fly)


def fly(ctx: dict[str, Any], up: Any) -> None:
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:
        wait_assembled(client, up)
        assert all(aircraft(client, i)["control"] == "swarm" for i in range(1, 5))

        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(0.05)
            console = UdpConsole(sock)
            console.peers[3] = ("127.0.0.1", udp_port(3))
            loiter = M.MAVLink_command_long_message(
                3, 1, M.MAV_CMD_DO_SET_MODE, 0, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 12, 0, 0, 0, 0, 0
            )
            received = console.command(loiter)
        acks = acks_of(received, 3, M.MAV_CMD_DO_SET_MODE)
        assert acks and acks[-1].result == M.MAV_RESULT_ACCEPTED, [m.get_type() for m in received]
        assert any(m.get_type() == "STATUSTEXT" and "takeover" in m.text for m in received)
        wait_for(lambda: aircraft(client, 3)["control"] == "console", 20, "aircraft 3 under the console", up)

        column = switch(client, "column")
        wait_for(lambda: command_done(client, column["id"]), 120, "the column without aircraft 3", up)
        assert aircraft(client, 3)["mode"] == "LOITER"  # the companion did not take it back

        released = client.post("/api/aircraft/3/release")
        assert released.status_code == 200, released.text
        wait_for(lambda: aircraft(client, 3)["control"] == "swarm", 20, "aircraft 3 released", up)

        pids = json.loads((ctx["data"] / "swarm.json").read_text())["pids"]
        os.kill(pids["companion-2"], signal.SIGKILL)
        killed = time.monotonic()

        def failsafe() -> bool:
            row = aircraft(client, 2)
            return row["control"] == "failsafe" and row["mode"] in ("RTL", "LOITER")

        wait_for(
            failsafe, FAILSAFE_WITHIN_SWARM_S / SPEEDUP + 5.0, "aircraft 2 in RTL or LOITER, failsafe", up
        )
        # the slack: the telemetry's own latency (a heartbeat a wall second or so)
        seen_after_swarm_s = (time.monotonic() - killed) * SPEEDUP
        print(f"failsafe seen {seen_after_swarm_s:.1f} swarm s after the companion was killed")
        assert seen_after_swarm_s <= FAILSAFE_WITHIN_SWARM_S + 3.0 * SPEEDUP  # + telemetry latency
        line = switch(client, "line_abreast")
        record = wait_for(lambda: command_done(client, line["id"]), 120, "the line without aircraft 2", up)
        assert record["metrics"]["reporting_aircraft"] <= 3, record


def _pairs_apart_m(rows: list[dict[str, Any]]) -> float:
    """The least altitude difference between two aircraft (m)."""
    alts = sorted(float(r["alt_m"]) for r in rows)
    return min(b - a for a, b in itertools.pairwise(alts))


@pytest.mark.slow
def test_hold_then_rtl_from_rest(swarm_up: dict[str, Any]) -> None:
    """`swarm up -n 4`: after the assembly, POST /api/commands/hold ends `done` with every
    aircraft circling in LOITER a layer apart; POST /api/commands/rtl then ends `done` with
    every aircraft in RTL circling its home, still a layer apart."""
    with_logs(swarm_up, hold_then_rtl)


def hold_then_rtl(ctx: dict[str, Any], up: Any) -> None:
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:
        wait_assembled(client, up)
        ids = range(1, 5)
        for kind, mode in (("hold", "LOITER"), ("rtl", "RTL")):
            posted = client.post(f"/api/commands/{kind}")
            assert posted.status_code == 202, posted.text
            command_id = posted.json()["id"]
            wait_for(lambda c=command_id: command_done(client, c), 120, f"the {kind} done", up)
            rows = [aircraft(client, i) for i in ids]
            assert [r["mode"] for r in rows] == [mode] * 4, rows
            assert all(r["control"] == "swarm" for r in rows)  # the swarm's own command, no failsafe
            # FS_LAYER_M (30 m) apart, less a few metres of altitude tracking
            assert _pairs_apart_m(rows) >= 25.0, [r["alt_m"] for r in rows]
        home = [(float(r["x_m"]), float(r["y_m"])) for r in rows]
        # circling its home: within LOITER_RADIUS (200 m) and the tracking of the circle
        assert all(x * x + y * y <= 300.0**2 for x, y in home), home


# The default start (4 aircraft from the catapult at (0, 0) eastbound, assembled at (0, 2000))
# inside a fence that leaves the formation minutes of slot line to the east.
FENCED = {
    "name": "fenced-4",
    "aircraft": {"count": 4, "launch": {}},
    "geofence": {"polygon": [[-4000, -3000], [25000, -3000], [25000, 6000], [-4000, 6000]], "action": "rtl"},
    "timeline": [{"command": "assemble", "point": [0.0, 2000.0], "formation": {"shape": "inverted_v"}}],
}


@pytest.fixture
def fenced_swarm(tmp_path: Path) -> Iterator[dict[str, Any]]:
    scenario = tmp_path / "fenced.json"
    scenario.write_text(json.dumps(FENCED))
    yield from run_swarm_up(tmp_path, "--scenario", str(scenario))


@pytest.mark.slow
def test_a_console_goto_out_of_the_fence_is_stopped_by_the_vehicle(fenced_swarm: dict[str, Any]) -> None:
    """Aircraft 3 sent by a console 12 km south (a takeover: the swarm leaves it alone) breaches
    the fence: its vehicle says so (STATUSTEXT) and flies RTL under its failsafe."""
    with_logs(fenced_swarm, breach_by_console)


def breach_by_console(ctx: dict[str, Any], up: Any) -> None:
    frame = LocalFrame(47.0, 8.0)
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:
        wait_assembled(client, up)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            sock.settimeout(0.05)
            console = UdpConsole(sock)
            console.peers[3] = ("127.0.0.1", udp_port(3))
            lat, lon = frame.to_geodetic(0.0, -10_000.0)
            goto = M.MAVLink_command_int_message(
                3,
                1,
                M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                M.MAV_CMD_DO_REPOSITION,
                0,
                0,
                -1,
                M.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
                0,
                0,
                round(lat * 1e7),
                round(lon * 1e7),
                300.0,
            )
            console.send(goto)
            received = console.receive(2.0)
            assert any(m.get_type() == "STATUSTEXT" and "takeover" in m.text for m in received)
            wait_for(
                lambda: aircraft(client, 3)["control"] == "console", 20, "aircraft 3 under the console", up
            )

            def breached() -> bool:
                row = aircraft(client, 3)
                return row["control"] == "failsafe" and row["mode"] == "RTL"

            wait_for(breached, 60, "aircraft 3 in RTL under its fence failsafe", up)
            row = aircraft(client, 3)
            assert row["y_m"] < -2900.0, row  # it got to the fence line (3000 m south of the origin)
        # what it announced (STATUSTEXT), as its log has every announcement
        log = (ctx["data"] / "logs" / "vehicle-3.log").read_text()
        assert "takeover: GUIDED by 255/190" in log and "fence breach" in log and "; RTL" in log, log
        others = [aircraft(client, i) for i in (1, 2, 4)]
        assert all(r["control"] == "swarm" for r in others), others  # nobody else breached
