"""The port plan (vehicle/ports.py): one port per owner for every swarm size, one id limit everywhere."""

from __future__ import annotations

import pytest
from pydantic import TypeAdapter, ValidationError

from companion.net.commands import BusId
from companion.net.messages import GCS_ID, Beacon, MessageError
from station.scenario import Aircraft
from vehicle.ports import (
    BUS_PORT,
    CONSOLE_PORTS,
    GCS_HTTP_PORT,
    MAX_AIRCRAFT_ID,
    ZENOH_ROUTER_PORT,
    port_collisions,
    port_plan,
    tcp_port,
    udp_port,
    zenoh_peer_port,
)

ALL_IDS = range(1, MAX_AIRCRAFT_ID + 1)


def test_the_contract_numbers() -> None:
    assert (MAX_AIRCRAFT_ID, GCS_HTTP_PORT, BUS_PORT, CONSOLE_PORTS, GCS_ID) == (
        250,
        8400,
        47474,
        (14550, 14551),
        255,
    )
    assert (tcp_port(1), tcp_port(2), udp_port(1), udp_port(2)) == (5760, 5770, 14601, 14602)
    assert (ZENOH_ROUTER_PORT, zenoh_peer_port(0), zenoh_peer_port(250)) == (7447, 17447, 17697)


def test_every_port_of_the_largest_swarm_is_its_own_and_a_port_number() -> None:
    plan = port_plan(ALL_IDS)
    # per aircraft: vehicle TCP and UDP, companion Zenoh; the ground station's HTTP and Zenoh,
    # the bus, the Zenoh router and the consoles
    assert len(plan) == 3 * MAX_AIRCRAFT_ID + 4 + len(CONSOLE_PORTS)
    assert port_collisions(plan) == []


def test_the_check_finds_a_collision_with_the_old_ground_station_port() -> None:
    """A ground station on 8000 would share aircraft 225's TCP port (negative control)."""
    assert tcp_port(225) == 8000
    problems = port_collisions(port_plan(ALL_IDS, gcs_http_port=8000))
    assert problems == ["port 8000 is gcs/http and vehicle-225/tcp"]


def test_the_check_finds_a_port_out_of_range_and_a_console_clash() -> None:
    assert port_collisions(port_plan([1], bus_port=70000)) == ["bus/udp: port 70000 outside 1..65535"]
    assert port_collisions(port_plan([1], bus_port=CONSOLE_PORTS[0])) == [
        "port 14550 is bus/udp and console-1/udp"
    ]


def test_aircraft_ids_stop_at_the_one_limit_on_the_bus_and_in_scenarios() -> None:
    beacon = dict(
        time_s=0.0, x_m=0.0, y_m=0.0, alt_m=0.0, vx_mps=0.0, vy_mps=0.0, heading_deg=0.0, plan_id=0, round=0
    )
    assert Beacon(aircraft_id=MAX_AIRCRAFT_ID, **beacon).aircraft_id == MAX_AIRCRAFT_ID
    with pytest.raises(MessageError):
        Beacon(aircraft_id=MAX_AIRCRAFT_ID + 1, **beacon)
    launch = {"point": [0, 0]}
    assert Aircraft(count=MAX_AIRCRAFT_ID, launch=launch).count == MAX_AIRCRAFT_ID
    with pytest.raises(ValidationError, match=f"less than or equal to {MAX_AIRCRAFT_ID}"):
        Aircraft(count=MAX_AIRCRAFT_ID + 1, launch=launch)
    bus_id = TypeAdapter[int](BusId)
    assert [bus_id.validate_python(i) for i in (1, MAX_AIRCRAFT_ID, GCS_ID)] == [1, MAX_AIRCRAFT_ID, GCS_ID]
    with pytest.raises(ValidationError, match="neither an aircraft id"):
        bus_id.validate_python(MAX_AIRCRAFT_ID + 1)
