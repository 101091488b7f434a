"""Command request bodies: a scenario timeline entry without its `command` key (DESIGN.md).

Until swarm/scenario.py lands these mirror the DESIGN.md scenario fields; they forbid
unknown keys so a typo is a 422 naming the field, never a silently ignored value.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field


def _finite(value: float) -> float:
    if not math.isfinite(value):
        raise ValueError("must be a finite number")
    return value


Metres = Annotated[float, AfterValidator(_finite)]
Point = tuple[Metres, Metres]
Shape = Literal["v", "inverted_v", "line_abreast", "column", "echelon_left", "echelon_right", "custom"]


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Formation(Strict):
    shape: Shape
    spacing_m: float = Field(gt=0, le=10_000, description="the paper's interval in x direction")
    half_angle_deg: float = Field(default=45.0, gt=0, lt=90)
    offsets: list[Point] | None = Field(
        default=None, max_length=254, description="custom only: (along, lateral) m per slot"
    )


class Area(Strict):
    center: Point
    length_m: float = Field(gt=0, le=1_000_000)
    width_m: float = Field(gt=0, le=1_000_000)


class Obstacle(Strict):
    center: Point
    radius_m: float = Field(gt=0, le=100_000)


class FormationCommand(Strict):
    formation: Formation


class AvoidCommand(Strict):
    area: Area
    obstacles: list[Obstacle] = Field(min_length=1, max_length=256)
    reform: Formation | None = None


class DropCommand(Strict):
    aircraft: list[Annotated[int, Field(ge=1, le=254)]] = Field(min_length=1, max_length=254)
    at_s: float | None = Field(default=None, ge=0, description="scenario time; now when absent")


class FaultsCommand(Strict):
    loss: float = Field(default=0.0, ge=0, le=1, description="broadcast loss probability")
    delay_ms: float = Field(default=0.0, ge=0, le=60_000)
    loss_by_round: list[Annotated[float, Field(ge=0, le=1)]] = Field(default_factory=list, max_length=1000)
