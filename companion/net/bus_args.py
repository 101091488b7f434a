"""The bus-transport flags every live node takes (companion, ground station, bus tools):
`--bus udp|zenoh` and the Zenoh endpoints, parsed into one typed BusConfig.

Every flag defaults to None so a caller that layers flags over other settings (the ground
station's environment) can tell "not given" from a default.
"""

from __future__ import annotations

import argparse
import re
from collections.abc import Callable, Sequence
from typing import Literal, TypeVar, get_args

from companion.net.udp import UdpBusConfig
from companion.net.zenoh_bus import DEFAULT_KEY, ZenohBusConfig

BusKind = Literal["udp", "zenoh"]
BusConfig = UdpBusConfig | ZenohBusConfig
ZENOH_ENDPOINT = re.compile(r"^[a-z0-9]+/[^\s,/]+:\d{1,5}(#\S*)?$")  # proto/host:port[#metadata]
T = TypeVar("T")
ZENOH_KEY = re.compile(r"^[A-Za-z0-9_\-]+(/[A-Za-z0-9_\-]+)*$")  # a plain key: no wildcards


def zenoh_endpoints(text: str) -> tuple[str, ...]:
    """ENDPOINT[,ENDPOINT...] as Zenoh writes them, e.g. tcp/10.0.0.1:7447; ValueError if not."""
    endpoints = tuple(part.strip() for part in text.split(",") if part.strip())
    for endpoint in endpoints:
        if not ZENOH_ENDPOINT.match(endpoint):
            raise ValueError(f"{endpoint!r} is not a Zenoh endpoint like tcp/10.0.0.1:7447")
    return endpoints


def zenoh_key(text: str) -> str:
    if not ZENOH_KEY.match(text):
        raise ValueError(f"{text!r}: a Zenoh key of plain words separated by '/'")
    return text


def flag_type(parse: Callable[[str], T]) -> Callable[[str], T]:
    """`parse` for argparse, which shows an ArgumentTypeError's message as it is."""

    def parsed(text: str) -> T:
        try:
            return parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    return parsed


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """`--bus` and the Zenoh flags (the UDP port and addresses stay each command's own)."""
    parser.add_argument(
        "--bus",
        choices=get_args(BusKind),
        default=None,
        help="swarm bus transport: udp (broadcast on one segment, the default) or zenoh (routed networks)",
    )
    parser.add_argument(
        "--zenoh-mode",
        choices=("peer", "client"),
        default=None,
        help="zenoh: peer (finds peers by multicast scouting or --zenoh-connect; default) or client"
        " (through the router of --zenoh-connect)",
    )
    for flag, example in (("connect to", "tcp/10.0.0.1:7447"), ("listen on", "tcp/0.0.0.0:7447")):
        parser.add_argument(
            f"--zenoh-{flag.split()[0]}",
            type=flag_type(zenoh_endpoints),
            default=None,
            metavar="ENDPOINT[,ENDPOINT...]",
            help=f"zenoh: endpoints to {flag}, e.g. {example}",
        )
    parser.add_argument(
        "--zenoh-key",
        type=flag_type(zenoh_key),
        default=None,
        help=f"zenoh: the bus's key expression (default {DEFAULT_KEY})",
    )


def bus_config(
    kind: BusKind | None,
    udp: UdpBusConfig,
    *,
    mode: Literal["peer", "client"] | None = None,
    connect: Sequence[str] | None = None,
    listen: Sequence[str] | None = None,
    key: str | None = None,
) -> BusConfig:
    """The transport chosen (UDP unless `kind` is zenoh); ValueError for a contradiction."""
    if kind != "zenoh":
        if any(value is not None for value in (mode, connect, listen, key)):
            raise ValueError("the --zenoh-* flags need --bus zenoh")
        return udp
    zenoh_mode = mode or "peer"
    if zenoh_mode == "client" and not connect:
        raise ValueError("--zenoh-mode client needs --zenoh-connect (the router's endpoint)")
    return ZenohBusConfig(zenoh_mode, tuple(connect or ()), tuple(listen or ()), key or DEFAULT_KEY)


def bus_config_of(args: argparse.Namespace, udp: UdpBusConfig) -> BusConfig:
    """bus_config from the flags add_bus_arguments added."""
    return bus_config(
        args.bus,
        udp,
        mode=args.zenoh_mode,
        connect=args.zenoh_connect,
        listen=args.zenoh_listen,
        key=args.zenoh_key,
    )
