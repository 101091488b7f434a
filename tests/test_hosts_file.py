"""The host file of a swarm over several hosts and each host's part of it (pure: no processes)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from companion.__main__ import build_parser as companion_parser
from companion.net.bus_args import bus_config_of
from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import ZenohBusConfig
from gcs.__main__ import build_parser as gcs_parser
from gcs.__main__ import settings_from_args
from swarm.hosts import HostFileError, load_host_file
from swarm.up_plan import UpError, UpOptions, process_specs, resolve_placement, resolve_scenario
from vehicle.ports import tcp_port, zenoh_peer_port


def host_file(tmp_path: Path, bus: dict[str, Any], **changes: Any) -> Path:
    hosts = [
        {"name": "alpha", "address": "10.0.0.1", "aircraft": [1, 2]},
        {
            "name": "bravo",
            "address": "10.0.0.2",
            "aircraft": [3, 4],
            "router": bus.get("transport") == "zenoh",
        },
        {"name": "laptop", "address": "10.0.0.9", "gcs": True},
    ]
    path = tmp_path / "hosts.yaml"
    path.write_text(json.dumps({"epoch_s": 1700000000.0, "bus": bus, "hosts": hosts, **changes}))
    return path


def specs_of(tmp_path: Path, path: Path, host: str) -> dict[str, list[str]]:
    options = UpOptions(host_file=path, host_name=host, insecure=True, data_dir=tmp_path)
    placement, count = resolve_placement(options)
    scenario = resolve_scenario(options, count)
    assert placement is not None
    epoch_s = placement.epoch(now_s=1.0)
    return {s.name: list(s.args) for s in process_specs(scenario, options, epoch_s, placement)}


def flag(args: list[str], name: str) -> str:
    return args[args.index(name) + 1]


def test_each_host_starts_its_own_part_over_udp(tmp_path: Path) -> None:
    path = host_file(tmp_path, {"transport": "udp", "broadcast": "10.0.0.255"})
    alpha = specs_of(tmp_path, path, "alpha")
    assert sorted(alpha) == ["companion-1", "companion-2", "vehicle-1", "vehicle-2"]
    assert flag(alpha["vehicle-2"], "--bind") == "10.0.0.1"
    assert flag(alpha["vehicle-2"], "--out") == "udp:10.0.0.9:14550"  # QGroundControl on the laptop
    companion = companion_parser().parse_args(alpha["companion-2"][2:])
    assert (companion.vehicle, companion.epoch) == (f"10.0.0.1:{tcp_port(2)}", 1700000000.0)
    assert bus_config_of(
        companion, UdpBusConfig(companion.bus_port, companion.broadcast, companion.bind)
    ) == (UdpBusConfig(47474, "10.0.0.255", ""))
    laptop = specs_of(tmp_path, path, "laptop")
    assert sorted(laptop) == ["gcs"]
    settings = settings_from_args(gcs_parser().parse_args(laptop["gcs"][2:]))
    assert [(a.id, a.host, a.tcp_port()) for a in settings.aircraft] == [
        (i, f"10.0.0.{1 if i <= 2 else 2}", tcp_port(i)) for i in (1, 2, 3, 4)
    ]
    assert (settings.host, settings.epoch) == ("10.0.0.9", 1700000000.0)
    assert settings.bus_config() == UdpBusConfig(47474, "10.0.0.255")


def test_over_zenoh_peers_listen_on_their_own_ports_and_the_router_host_runs_it(tmp_path: Path) -> None:
    path = host_file(tmp_path, {"transport": "zenoh"})
    bravo = specs_of(tmp_path, path, "bravo")
    assert flag(bravo["zenoh-router"], "--listen") == "tcp/10.0.0.2:7447"
    companion = companion_parser().parse_args(bravo["companion-3"][2:])
    assert bus_config_of(companion, UdpBusConfig()) == ZenohBusConfig(
        "peer", ("tcp/10.0.0.2:7447",), (f"tcp/10.0.0.2:{zenoh_peer_port(3)}",)
    )
    laptop = specs_of(tmp_path, path, "laptop")
    settings = settings_from_args(gcs_parser().parse_args(laptop["gcs"][2:]))
    assert settings.bus_config() == ZenohBusConfig(
        "peer", ("tcp/10.0.0.2:7447",), (f"tcp/10.0.0.9:{zenoh_peer_port(0)}",)
    )
    assert "zenoh-router" not in specs_of(tmp_path, path, "alpha")


@pytest.mark.parametrize(
    ("bus", "changes", "words"),
    [
        ({"transport": "udp"}, {}, "broadcast address is needed"),
        (
            {"transport": "zenoh", "zenoh_mode": "client"},
            {"hosts": [{"name": "a", "address": "10.0.0.1", "aircraft": [1], "gcs": True}]},
            "client needs a host with router",
        ),
        (
            {"transport": "udp", "broadcast": "10.0.0.255"},
            {"hosts": [{"name": "a", "address": "10.0.0.1", "aircraft": [1, 3], "gcs": True}]},
            "must be 1..N",
        ),
        (
            {"transport": "udp", "broadcast": "10.0.0.255"},
            {"hosts": [{"name": "a", "address": "10.0.0.1", "aircraft": [1]}]},
            "exactly one host runs the ground station",
        ),
        (
            {"transport": "udp", "broadcast": "10.0.0.255"},
            {"hosts": [{"name": "a", "address": "10.0.0.300", "aircraft": [1], "gcs": True}]},
            "hosts.0.address",
        ),
        (
            {"transport": "udp", "broadcast": "10.0.0.255"},
            {"hosts": [{"name": "a", "address": "10.0.0.1", "aircraft": [1], "gcs": True, "extra": 1}]},
            "hosts.0.extra",
        ),
    ],
)
def test_a_host_file_that_cannot_work_is_one_line(
    tmp_path: Path, bus: dict[str, Any], changes: dict[str, Any], words: str
) -> None:
    with pytest.raises(HostFileError, match=words) as info:
        load_host_file(host_file(tmp_path, bus, **changes))
    assert "\n" not in str(info.value)


def test_the_command_line_and_the_host_file_must_agree(tmp_path: Path) -> None:
    path = host_file(tmp_path, {"transport": "udp", "broadcast": "10.0.0.255"})
    with pytest.raises(UpError, match="no host 'charlie'"):
        resolve_placement(UpOptions(host_file=path, host_name="charlie"))
    with pytest.raises(UpError, match="the bus is the host file's"):
        resolve_placement(UpOptions(host_file=path, host_name="alpha", bus="zenoh"))
    with pytest.raises(UpError, match="--host names a host of --host-file"):
        resolve_placement(UpOptions(host_name="alpha"))
    with pytest.raises(UpError, match="places 4 aircraft and the scenario has 3"):
        resolve_scenario(UpOptions(count=3), 4)
    (tmp_path / "garbage.yaml").write_text("hosts: [")
    with pytest.raises(UpError, match="not YAML"):
        resolve_placement(UpOptions(host_file=tmp_path / "garbage.yaml", host_name="a"))
    with pytest.raises(UpError, match="No such file"):
        resolve_placement(UpOptions(host_file=tmp_path / "missing.yaml", host_name="a"))
