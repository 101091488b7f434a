"""INTERIM scenario model, used only until swarm/scenario.py (the one schema) lands.

It mirrors the DESIGN.md scenario fields the ground station reads (name, origin, timeline
commands); everything else passes through unchecked. Delete it once `swarm.scenario` exists.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field

from gcs.api.bodies import AvoidCommand, DropCommand, FaultsCommand, FormationCommand, Point, Strict
from gcs.settings import Origin


class Assemble(FormationCommand):
    command: Literal["assemble"]
    point: Point


class Switch(FormationCommand):
    command: Literal["switch", "formation"]


class Avoid(AvoidCommand):
    command: Literal["avoid"]


class Drop(DropCommand):
    command: Literal["drop"]


class Faults(FaultsCommand):
    command: Literal["faults"]


TimelineEntry = Annotated[Assemble | Switch | Avoid | Drop | Faults, Field(discriminator="command")]


class Scenario(Strict):
    model_config = ConfigDict(extra="allow")
    name: str = Field(min_length=1, max_length=200)
    origin: Origin
    aircraft: dict[str, Any]
    network: dict[str, Any] = Field(default_factory=dict)
    timeline: list[TimelineEntry] = Field(default_factory=list, max_length=1000)
