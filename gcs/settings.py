"""Ground-station settings: one pydantic-settings model, read from SWARM_GCS_* variables and the CLI.

The bearer token comes from SWARM_GCS_TOKEN; when it is absent `resolve_token` generates one
(the caller prints it), so a ground station is never open by accident.
"""

from __future__ import annotations

import secrets
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from companion.net.bus_args import BusConfig, BusKind, bus_config, zenoh_endpoints, zenoh_key
from companion.net.udp import UdpBusConfig
from station.scenario import Origin
from vehicle.ports import GCS_HTTP_PORT, MAX_AIRCRAFT_ID, tcp_port

__all__ = ["AircraftEndpoint", "GcsSettings", "Origin", "parse_aircraft_list", "resolve_token"]


class AircraftEndpoint(BaseModel):
    """Where the ground station reaches one vehicle's MAVLink TCP server."""

    id: int = Field(ge=1, le=MAX_AIRCRAFT_ID, description="Aircraft id = MAVLink system id")
    host: str = "127.0.0.1"
    port: int = Field(default=0, ge=0, le=65535, description="0 = the docs/architecture.md port for this id")

    def tcp_port(self) -> int:
        return self.port or tcp_port(self.id)


def parse_aircraft_list(text: str) -> list[AircraftEndpoint]:
    """Parse `1,2,3` or `1:127.0.0.1:5760,2` (id[:host[:port]]) into endpoints."""
    endpoints: list[AircraftEndpoint] = []
    for item in filter(None, (part.strip() for part in text.split(","))):
        fields = item.split(":")
        if len(fields) > 3:
            raise ValueError(f"aircraft entry {item!r}: expected id[:host[:port]]")
        try:
            ident = int(fields[0])
            port = int(fields[2]) if len(fields) == 3 else 0
        except ValueError as exc:
            raise ValueError(f"aircraft entry {item!r}: id and port must be integers") from exc
        host = fields[1] if len(fields) >= 2 and fields[1] else "127.0.0.1"
        endpoints.append(AircraftEndpoint(id=ident, host=host, port=port))
    return endpoints


class GcsSettings(BaseSettings):
    """Everything `create_app` needs; defaults are safe (loopback only)."""

    model_config = SettingsConfigDict(env_prefix="SWARM_GCS_", extra="ignore")

    host: str = "127.0.0.1"
    port: int = Field(default=GCS_HTTP_PORT, ge=0, le=65535)
    token: SecretStr | None = None
    data_dir: Path = Path("gcs-data")
    aircraft: Annotated[list[AircraftEndpoint], NoDecode] = Field(default_factory=list)
    watch: Annotated[list[AircraftEndpoint], NoDecode] = Field(
        default_factory=list,
        description="vehicles shown on the map and logged but not in the swarm (a chase plane, a SITL)",
    )
    origin: Origin | None = None
    telemetry_rate_hz: float = Field(default=20.0, gt=0, le=100)  # the most frames a second
    max_body_bytes: int = Field(default=256 * 1024, ge=1024)
    ws_queue_frames: int = Field(default=8, ge=1, description="frames buffered per WS client before drop")
    link_timeout_s: float = Field(default=3.0, gt=0, description="no message for this long = link down")
    reconnect_min_s: float = Field(default=0.2, gt=0)
    reconnect_max_s: float = Field(default=5.0, gt=0)
    tlog_max_bytes: int = Field(default=16 * 1024 * 1024, ge=4096, description="per tlog file")
    swarm_bus_port: int | None = Field(
        default=None,
        ge=1,
        le=65535,
        description="UDP swarm bus port; None = no bus, commands fail as undelivered",
    )
    swarm_bus_broadcast: str = "127.255.255.255"
    bus: BusKind | None = Field(
        default=None, description="swarm bus transport: udp (the default) or zenoh (joins without a port)"
    )
    zenoh_mode: Literal["peer", "client"] | None = None
    zenoh_connect: Annotated[tuple[str, ...] | None, NoDecode] = None
    zenoh_listen: Annotated[tuple[str, ...] | None, NoDecode] = None
    zenoh_key: str | None = None

    @field_validator("zenoh_key")
    @classmethod
    def _plain_key(cls, value: str | None) -> str | None:
        return None if value is None else zenoh_key(value)

    key_file: Path | None = Field(default=None, description="swarm key file; else SWARM_KEY")
    insecure_demo_key: bool = Field(default=False, description="demo only: the public key anyone can forge")
    mavlink_signing_key_file: Path | None = Field(
        default=None, description="MAVLink 2 signing passphrase file: sign to the vehicles, verify them"
    )
    tlog_keep_files: int = Field(default=3, ge=1, description="rotated files kept per aircraft")
    speedup: float = Field(
        default=1.0, gt=0, le=1000, description="swarm clock rate (simulated s per wall s), as the companions"
    )
    epoch: float | None = Field(
        default=None, ge=0, description="swarm clock anchor, Unix s, as the companions; default: start time"
    )
    autostart: str | None = Field(
        default=None,
        description="scenario file to upload and start before the API opens, or 'default'",
    )
    autostart_again: bool = Field(
        default=False,
        description="start it even when a scenario of that name was started before (a fresh swarm, as"
        " swarm up runs); without it a restarted ground station leaves a started scenario alone",
    )
    tile_url: str | None = Field(
        default=None,
        description="basemap tile URL template for the live map ({z}/{x}/{y}); None = no basemap:"
        " the local plane in metres, nothing fetched from outside",
    )

    @field_validator("zenoh_connect", "zenoh_listen", mode="before")
    @classmethod
    def _endpoints_from_text(cls, value: object) -> object:
        return zenoh_endpoints(value) if isinstance(value, str) else value

    def bus_config(self) -> BusConfig | None:
        """The swarm bus to join: UDP with a port, Zenoh when chosen, else None (no bus)."""
        udp = UdpBusConfig(port=self.swarm_bus_port or 0, broadcast_addr=self.swarm_bus_broadcast)
        chosen = bus_config(
            self.bus,
            udp,
            mode=self.zenoh_mode,
            connect=self.zenoh_connect,
            listen=self.zenoh_listen,
            key=self.zenoh_key,
        )
        return None if chosen is udp and self.swarm_bus_port is None else chosen

    @field_validator("aircraft", "watch", mode="before")
    @classmethod
    def _aircraft_from_text(cls, value: object) -> object:
        if isinstance(value, str):
            return parse_aircraft_list(value)
        return value

    @model_validator(mode="after")
    def _bus_is_consistent(self) -> GcsSettings:
        self.bus_config()  # ValueError: --zenoh-* without --bus zenoh, client without a router
        return self

    @model_validator(mode="after")
    def _watched_are_not_members(self) -> GcsSettings:
        both = {a.id for a in self.aircraft} & {a.id for a in self.watch}
        if both:
            raise ValueError(f"aircraft {sorted(both)}: in the swarm and watched; an id is one or the other")
        return self

    def vehicles(self) -> list[AircraftEndpoint]:
        """Every vehicle the ground station connects to: the swarm's, then the watched."""
        return [*self.aircraft, *self.watch]


def resolve_token(settings: GcsSettings) -> tuple[str, bool]:
    """The bearer token and whether it was generated here (so the caller prints it)."""
    if settings.token is not None and settings.token.get_secret_value():
        return settings.token.get_secret_value(), False
    return secrets.token_urlsafe(24), True
