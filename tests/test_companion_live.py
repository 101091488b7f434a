"""Live swarm on loopback: 4 vehicle and 4 companion processes on UDP broadcast complete a formation
switch; one companion is killed with SIGKILL mid-switch and the other three reform. A process
without the key injects forged, replayed and mutated frames throughout; none is accepted.
Formation offsets are checked through independent pymavlink connections to the vehicles."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import SPEEDUP, positions_over_mavlink

from companion.live import tick_wall_s_at
from companion.net.bus import SwarmBus
from companion.net.clock import SwarmClock
from companion.net.messages import Beacon, Command, Progress
from companion.net.udp import UdpBusConfig
from companion.planning.formations import FormationSpec
from station.figures import formation_errors
from vehicle.geo import LocalFrame

IDS = (41, 42, 43, 44)
KEY = "live-test-swarm-key-0123456789"
ORIGIN = (47.0, 8.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def swarm(tmp_path: Path) -> Iterator[dict]:
    frame = LocalFrame(*ORIGIN)
    epoch = time.time()
    port = _free_udp_port()
    env = {**os.environ, "SWARM_KEY": KEY}
    procs: dict[str, subprocess.Popen[bytes]] = {}
    logs = contextlib.ExitStack()
    try:
        for k, i in enumerate(IDS):
            lat, lon = frame.to_geodetic(0.0, 250.0 * k)
            log = logs.enter_context((tmp_path / f"vehicle-{i}.log").open("wb"))
            args = ["--id", str(i), "--lat", str(lat), "--lon", str(lon), "--heading", "90"]
            args += ["--airborne-alt", "300", "--speedup", str(SPEEDUP), "--status-every", "0"]
            procs[f"vehicle-{i}"] = subprocess.Popen(
                [sys.executable, "-m", "vehicle", *args], stdout=log, stderr=subprocess.STDOUT
            )
        for i in IDS:
            log = logs.enter_context((tmp_path / f"companion-{i}.log").open("wb"))
            args = ["--id", str(i), "--origin", f"{ORIGIN[0]},{ORIGIN[1]}", "--bus-port", str(port)]
            args += ["--speedup", str(SPEEDUP), "--epoch", repr(epoch)]
            procs[f"companion-{i}"] = subprocess.Popen(
                [sys.executable, "-m", "companion", *args], stdout=log, stderr=subprocess.STDOUT, env=env
            )
        yield {"procs": procs, "port": port, "epoch": epoch, "frame": frame, "logs": tmp_path}
    finally:
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        logs.close()


FAULTS_ID, SWITCH_ID, CLEAR_ID = 1, 2, 3
FORGED_ID = 99  # the command id the attacker forges (tests/bus_attacker.py)
FLIGHT_TIMEOUT_S = 240  # launch-free: beacons, faults, the switch and the re-form, all told
REFORM_WITHIN_S = 60.0  # wall seconds from the kill to every survivor reporting done


async def _fly(ctx: dict) -> dict:
    """Play the ground station on the bus: wait for every beacon, set the paper's 6.3.2 link
    losses (18 % then 9 % by round), command a switch, lift the losses and kill one companion
    mid-switch."""
    clock = SwarmClock(ctx["epoch"], SPEEDUP)
    gcs = await SwarmBus.live(node_id=255, key=KEY.encode(), config=UdpBusConfig(ctx["port"]), clock=clock)
    attacker = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("bus_attacker.py")), str(ctx["port"]), "25"],
        stdout=subprocess.PIPE,
        env={k: v for k, v in os.environ.items() if k != "SWARM_KEY"},
    )
    seen: set[int] = ctx.setdefault("seen", set())
    status: dict[int, Progress] = ctx.setdefault("status", {})
    accepted: list[tuple[int, int, int]] = []  # (sender, epoch, counter) of every frame accepted
    forged_seen: list[object] = []  # anything about the attacker's forged command that got in
    killed_at: float | None = None
    replanned: set[int] = set()
    done_after_kill: set[int] = set()
    survivors = IDS[:3]
    try:
        async with asyncio.timeout(FLIGHT_TIMEOUT_S):
            sent_command = sent_faults = False
            faults_done: set[int] = set()
            while done_after_kill < set(survivors):
                now = clock()
                for env in gcs.receive(now):
                    m = env.message
                    accepted.append((env.sender_id, env.epoch, env.counter))
                    if getattr(m, "command_id", None) == FORGED_ID:
                        forged_seen.append(m)
                    if isinstance(m, Beacon):
                        seen.add(m.aircraft_id)
                    elif isinstance(m, Progress) and m.command_id == FAULTS_ID and m.status == "done":
                        faults_done.add(m.aircraft_id)
                    elif isinstance(m, Progress) and m.command_id == SWITCH_ID:
                        status[m.aircraft_id] = m
                        if killed_at is not None and m.aircraft_id in survivors:
                            if m.status == "planning":
                                replanned.add(m.aircraft_id)
                            elif m.status == "done" and m.aircraft_id in replanned:
                                done_after_kill.add(m.aircraft_id)
                if not sent_faults and seen >= set(IDS):  # the paper's 6.3.2 losses, live
                    gcs.send(Command(FAULTS_ID, "faults", {"loss_by_round": [0.18, 0.09]}, now), now)
                    sent_faults = True
                if not sent_command and faults_done >= set(IDS):
                    switch = {"formation": {"shape": "v", "spacing_m": 100.0}}
                    gcs.send(Command(SWITCH_ID, "switch", switch, now), now)
                    sent_command = True
                if killed_at is None and all(i in status and status[i].status == "executing" for i in IDS):
                    # lift the losses (the re-plan after a lost peer is the next part), kill 44 mid-switch
                    gcs.send(Command(CLEAR_ID, "faults", {"loss_by_round": []}, now), now)
                    ctx["procs"]["companion-44"].send_signal(signal.SIGKILL)
                    killed_at = now
                    ctx["killed_wall_s"] = time.monotonic()
                await asyncio.sleep(0.02)
    finally:
        if "killed_wall_s" in ctx:
            ctx["reform_wall_s"] = time.monotonic() - ctx["killed_wall_s"]
        attack_frames = int(attacker.communicate(timeout=60)[0] or 0)
        stats = gcs.stats.detail()
        gcs.close()
    return {
        "status": status,
        "attack_frames": attack_frames,
        "stats": stats,
        "replanned": replanned,
        "accepted": accepted,
        "forged_seen": forged_seen,
    }


@pytest.mark.slow
def test_live_swarm_switches_and_reforms_after_a_companion_is_killed(swarm: dict) -> None:
    try:
        result = asyncio.run(_fly(swarm))
    except TimeoutError:
        logs = "\n".join(
            f"--- {p.name}\n{p.read_text()[-1500:]}" for p in sorted(swarm["logs"].glob("*.log"))
        )
        seen = {i: (p.status, p.comm_rounds) for i, p in swarm.get("status", {}).items()}
        pytest.fail(f"the live swarm did not reform in time: beacons {swarm.get('seen')}, {seen}\n{logs}")
    survivors = IDS[:3]
    print(f"re-formed {swarm['reform_wall_s']:.1f} wall s after the kill")  # shown with -s
    assert swarm["reform_wall_s"] <= REFORM_WITHIN_S, swarm["reform_wall_s"]
    assert result["replanned"] >= set(survivors)
    for i in survivors:
        assert result["status"][i].status == "done"
    # the faults command reached every companion (each reported it done before the switch went
    # out; the dropping itself is checked deterministically in tests/test_companion_faults_live.py)
    # None of the attacker's frames was accepted by the ground station's node: its forged command
    # never got in (nor did any companion report on it), and no frame was accepted twice (a
    # replay); an altered frame cannot pass the tag. Some were seen and refused.
    stats = result["stats"]
    assert result["attack_frames"] > 50
    assert result["forged_seen"] == []
    assert len(set(result["accepted"])) == len(result["accepted"])
    assert stats["rejected"] > 0, stats
    # Formation offsets of the three survivors, through independent MAVLink connections.
    xy = positions_over_mavlink(survivors, swarm["frame"])
    errors = formation_errors(xy, FormationSpec("v", 100.0, 45.0), 90.0)
    assert float(errors.max()) <= 10.0, (xy, errors)
    # the companions rejected the attacker too, and kept running
    for i in survivors:
        assert swarm["procs"][f"companion-{i}"].poll() is None


@pytest.mark.parametrize(
    ("speedup", "tick_s"), [(0.5, 0.1), (1.0, 0.1), (2.0, 0.05), (5.0, 0.02), (10.0, 0.02)]
)
def test_the_agent_steps_every_tenth_of_a_swarm_second_within_20_to_100_ms_of_wall_time(
    speedup: float, tick_s: float
) -> None:
    assert tick_wall_s_at(speedup) == pytest.approx(tick_s)
