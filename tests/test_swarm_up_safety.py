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
from typing import Any

import httpx
import pytest
from conftest import SPEEDUP
from consoles import M, UdpConsole, acks_of
from test_swarm_up import AUTH, command_done, swarm_up, wait_for

from vehicle.mavlink.authority import MIN_SILENCE_S
from vehicle.ports import udp_port

__all__ = ["swarm_up"]  # the fixture, shared with test_swarm_up

# 30 swarm s, or the failsafe's floor on the runtime's clock at this speedup if that is longer
FAILSAFE_WITHIN_SWARM_S = max(30.0, MIN_SILENCE_S * SPEEDUP)


def aircraft(client: httpx.Client, ident: int) -> dict[str, Any]:
    row: dict[str, Any] = client.get(f"/api/aircraft/{ident}").json()
    return row


def switch(client: httpx.Client, shape: str) -> dict[str, Any]:
    posted: dict[str, Any] = client.post("/api/commands/switch", json={"formation": {"shape": shape}}).json()
    return posted


@pytest.mark.slow
def test_a_console_takeover_and_a_dead_companion(swarm_up: dict[str, Any]) -> None:
    up = swarm_up["up"]
    try:
        fly(swarm_up, up)
    except AssertionError as exc:
        logs = "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-1500:]}"
            for p in sorted((swarm_up["data"] / "logs").glob("*.log"))
        )
        raise AssertionError(f"{exc}\n{logs}") from None


def fly(ctx: dict[str, Any], up: Any) -> None:
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:

        def assembled() -> dict[str, Any] | None:
            try:
                commands = client.get("/api/commands").json()
            except httpx.TransportError:
                return None
            return next((c for c in commands if c["kind"] == "assemble" and c["status"] == "done"), None)

        wait_for(assembled, 240, "the startup assembly done", up)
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
    up = swarm_up["up"]
    try:
        hold_then_rtl(swarm_up, up)
    except AssertionError as exc:
        logs = "\n".join(
            f"--- {p.name}\n{p.read_text(errors='replace')[-1500:]}"
            for p in sorted((swarm_up["data"] / "logs").glob("*.log"))
        )
        raise AssertionError(f"{exc}\n{logs}") from None


def hold_then_rtl(ctx: dict[str, Any], up: Any) -> None:
    with httpx.Client(base_url=ctx["url"], headers=AUTH, timeout=10) as client:

        def assembled() -> dict[str, Any] | None:
            try:
                commands = client.get("/api/commands").json()
            except httpx.TransportError:
                return None
            return next((c for c in commands if c["kind"] == "assemble" and c["status"] == "done"), None)

        wait_for(assembled, 240, "the startup assembly done", up)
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
