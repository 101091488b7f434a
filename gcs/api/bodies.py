"""Command request bodies: a scenario timeline entry without its `command` key (docs/architecture.md).

Built from the one set of command models (`companion.net.commands`): the same Formation,
Area, Obstacle and Network models, the same fields as Switch, Avoid and Drop less `command`
(a test keeps them in step); `to_spec()` gives the typed command the ground station queues.
Unknown keys are refused and non-finite numbers too, so a typo or a NaN is a 422 naming the
field, never a silently stored value.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from companion.net.commands import (
    MAX_TIME_S,
    AircraftId,
    Area,
    Avoid,
    Drop,
    Faults,
    Formation,
    Hold,
    Network,
    Obstacle,
    Rtl,
    Switch,
)


class FiniteBody(BaseModel):
    """Unknown keys and non-finite numbers are refused (a 422 naming the field), as in every command model."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Preemptable(FiniteBody):
    preempt: bool = Field(
        default=False, description="supersede the running command instead of queueing behind it"
    )


class FormationCommand(Preemptable):
    """Switch to a formation (the timeline's `switch` entry)."""

    formation: Formation

    def to_spec(self) -> Switch:
        return Switch(formation=self.formation)


class AvoidCommand(Preemptable):
    """Cross an area with obstacles in sub-formations, then reform (`avoid`)."""

    area: Area
    obstacles: list[Obstacle] = Field(default_factory=list)
    reform: Formation

    def to_spec(self) -> Avoid:
        return Avoid(area=self.area, obstacles=self.obstacles, reform=self.reform)


class DropCommand(Preemptable):
    """Aircraft lost (ids 1..MAX_AIRCRAFT_ID) at a scenario time; the rest re-plan (`drop`)."""

    aircraft: list[AircraftId] = Field(min_length=1)
    at_s: float = Field(default=0.0, ge=0, le=MAX_TIME_S)
    formation: Formation | None = Field(default=None, description="reform into this; default: last formation")

    def to_spec(self) -> Drop:
        return Drop(aircraft=self.aircraft, at_s=self.at_s, formation=self.formation)


class FaultsCommand(Network, FiniteBody):
    """Change the swarm bus's fault injection: the scenario's `network` section.

    Only the fields given change (the bus applies them over its current faults), so the route
    forwards exactly the fields that were set. The one schema validates them (`Network`).
    """

    def to_spec(self) -> Faults:
        """Only the fields given, so the bus changes just those."""
        return Faults.model_validate(self.model_dump(exclude_unset=True, by_alias=True))


class RtlCommand(FiniteBody):
    """Every member home, circling on its own altitude layer (`rtl`); always preempts."""

    def to_spec(self) -> Rtl:
        return Rtl()


class HoldCommand(FiniteBody):
    """Every member circles where it is, on its own altitude layer (`hold`); always preempts."""

    def to_spec(self) -> Hold:
        return Hold()


CommandBody = FormationCommand | AvoidCommand | DropCommand | FaultsCommand | RtlCommand | HoldCommand
