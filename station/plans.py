"""What the swarm planned for a command, as its members reported it (pure, no I/O).

Each member's latest Progress carries the route it flies for the agreed plan (waypoints in the
local plane, flown with tangent arcs of the turn radius) and the slot that route ends at. The
map draws these and nothing else: a route the ground station has not been told is not shown,
never guessed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.planning.geometry import sample_flown_path
from station.director import Tracked

PATH_STEP_M = 25.0  # spacing of the points drawn along a flown route


@dataclass(frozen=True, slots=True)
class MemberRoute:
    """One member's planned route: its waypoints, where it ends, and when it arrives (swarm s)."""

    aircraft_id: int
    waypoints: tuple[tuple[float, float], ...]
    slot: tuple[float, float] | None
    planned_arrival_s: float | None

    def path(self, turn_radius_m: float, step_m: float = PATH_STEP_M) -> list[tuple[float, float]]:
        """Points along the route as it is flown (arcs included), at most `step_m` apart."""
        if len(self.waypoints) < 2:
            return list(self.waypoints)
        points = sample_flown_path(np.asarray(self.waypoints, dtype=float), turn_radius_m, step_m)
        return [(float(x), float(y)) for x, y in points]


@dataclass(frozen=True, slots=True)
class CommandPlan:
    """A command's plan as reported: the members it was sent to, the latest planned arrival,
    and the route of every member that has reported one (ascending ids)."""

    command_id: int
    members: tuple[int, ...]
    planned_arrival_s: float | None
    routes: tuple[MemberRoute, ...]


def plan_of(tracked: Tracked) -> CommandPlan:
    """The plan of one tracked command from its members' latest reports."""
    routes = tuple(
        MemberRoute(ident, tuple(report.route), report.slot, report.planned_arrival_s)
        for ident, report in sorted(tracked.reports.items())
        if report.route
    )
    return CommandPlan(tracked.command_id, tuple(sorted(tracked.members)), tracked.planned_arrival_s, routes)
