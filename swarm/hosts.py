"""A swarm spread over hosts (`swarm up --host-file F --host NAME`): which aircraft run on
which host, where the ground station and a Zenoh router run, and the bus between them.

One file describes the whole swarm and every host reads the same file, so one command per
host brings the swarm up (docs/multihost.md shows the format). Pure: parsing and checks only.
"""

from __future__ import annotations

import ipaddress
from pathlib import Path
from typing import Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from vehicle.ports import BUS_PORT, MAX_AIRCRAFT_ID, ZENOH_ROUTER_PORT

MAX_HOST_FILE_BYTES = 1 << 20


class HostFileError(ValueError):
    """The host file cannot be used; the message is one line for the user."""


class HostSpec(BaseModel):
    """One host: the address the others reach it on, and what runs there."""

    model_config = ConfigDict(extra="forbid")

    name: str = Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,62}$")
    address: str = Field(description="IPv4 address the other hosts reach this one on; vehicles serve here")
    aircraft: list[int] = Field(default_factory=list, description="ids whose vehicle and companion run here")
    gcs: bool = Field(default=False, description="the ground station runs here")
    router: bool = Field(default=False, description="a Zenoh router runs here (bus transport zenoh)")

    @field_validator("address")
    @classmethod
    def _ipv4(cls, value: str) -> str:
        return str(ipaddress.IPv4Address(value))

    @field_validator("aircraft")
    @classmethod
    def _ids(cls, value: list[int]) -> list[int]:
        bad = [i for i in value if not 1 <= i <= MAX_AIRCRAFT_ID]
        if bad:
            raise ValueError(f"aircraft ids are 1..{MAX_AIRCRAFT_ID}, not {bad}")
        return value


class BusSpec(BaseModel):
    """The swarm bus between the hosts."""

    model_config = ConfigDict(extra="forbid")

    transport: Literal["udp", "zenoh"] = "udp"
    port: int = Field(default=BUS_PORT, ge=1, le=65535, description="udp: the bus port")
    broadcast: str | None = Field(default=None, description="udp: the segment's broadcast address")
    zenoh_mode: Literal["peer", "client"] = Field(
        default="peer", description="zenoh: peers (scouting, or through the router) or clients of the router"
    )
    router_port: int = Field(
        default=ZENOH_ROUTER_PORT, ge=1, le=65535, description="zenoh: the router's TCP port"
    )

    @field_validator("broadcast")
    @classmethod
    def _broadcast(cls, value: str | None) -> str | None:
        return None if value is None else str(ipaddress.IPv4Address(value))


class HostFile(BaseModel):
    """The whole swarm's placement; every aircraft on exactly one host, one ground station."""

    model_config = ConfigDict(extra="forbid")

    epoch_s: float = Field(
        default=0.0, ge=0, description="the swarm clock's anchor, Unix s: the same on every host"
    )
    bus: BusSpec = Field(default_factory=BusSpec)
    hosts: list[HostSpec] = Field(min_length=1)

    @model_validator(mode="after")
    def _consistent(self) -> HostFile:
        names = [h.name for h in self.hosts]
        if len(set(names)) != len(names):
            raise ValueError(f"host names must differ: {names}")
        ids = sorted(i for h in self.hosts for i in h.aircraft)
        if ids != list(range(1, len(ids) + 1)):
            raise ValueError(f"the hosts' aircraft must be 1..N, each on one host (got {ids})")
        if sum(h.gcs for h in self.hosts) != 1:
            raise ValueError("exactly one host runs the ground station (gcs: true)")
        routers = sum(h.router for h in self.hosts)
        if routers > 1:
            raise ValueError("at most one host runs the Zenoh router")
        if self.bus.transport == "udp" and self.bus.broadcast is None:
            raise ValueError("bus.broadcast: the segment's broadcast address is needed with udp")
        if self.bus.transport == "udp" and routers:
            raise ValueError("router: true needs bus.transport zenoh")
        if self.bus.transport == "zenoh" and self.bus.zenoh_mode == "client" and not routers:
            raise ValueError("bus.zenoh_mode client needs a host with router: true")
        return self

    @property
    def aircraft_count(self) -> int:
        return sum(len(h.aircraft) for h in self.hosts)

    @property
    def gcs_host(self) -> HostSpec:
        return next(h for h in self.hosts if h.gcs)

    def host(self, name: str) -> HostSpec:
        for spec in self.hosts:
            if spec.name == name:
                return spec
        raise HostFileError(
            f"no host {name!r} in the host file (hosts: {', '.join(h.name for h in self.hosts)})"
        )

    def vehicle_address(self, aircraft_id: int) -> str:
        return next(h.address for h in self.hosts if aircraft_id in h.aircraft)

    def router_endpoint(self) -> str | None:
        """tcp/ADDRESS:PORT of the router, if a host runs one."""
        routers = [h for h in self.hosts if h.router]
        return f"tcp/{routers[0].address}:{self.bus.router_port}" if routers else None


def load_host_file(path: Path) -> HostFile:
    """The host file at `path` (YAML or JSON); HostFileError (one line) if it cannot be used."""
    try:
        if path.stat().st_size > MAX_HOST_FILE_BYTES:
            raise HostFileError(f"{path}: larger than {MAX_HOST_FILE_BYTES} bytes")
        data = yaml.safe_load(path.read_text())
        return HostFile.model_validate(data)
    except OSError as exc:
        raise HostFileError(f"{path}: {exc.strerror or exc}") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise HostFileError(f"{path}: not YAML: {str(exc).splitlines()[0]}") from None
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "the file"
        raise HostFileError(f"{path}: {where}: {first['msg']}") from None
