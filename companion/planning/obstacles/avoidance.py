"""Formation obstacle avoidance (paper section 4, Algorithms 1-3): the `avoid` command's plan.

plan_avoidance takes the swarm's start poses (headings within HEADING_TOL_DEG of their circular
mean, the travel direction; upstream of the area), the
rectangular area, its circular obstacles and the formation to re-form after it. It finds the
channels through the obstacles (Delaunay gates, hull entries and exits, A*), the bands along
the side walls, splits the swarm by channel capacity (eq. 15-16), sends the excess around the
area, and re-assembles everyone into `reform` beyond the area with synchronised arrival: each
UAV's transit path is its offset for routes.plan_synchronised_routes, so all full routes have
the same flown length. Every route is checked as flown (arcs of radius R) for clearance from
every obstacle edge and for separation between UAVs flying together; the plan reports both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from companion.planning.formations import FormationSpec
from companion.planning.obstacles.clearance import min_clearance_m
from companion.planning.obstacles.crossing import AvoidanceInfeasible, Params, plan_crossing
from companion.planning.obstacles.model import (
    Area,
    Circle,
    TravelFrame,
    circles_array,
    make_scene,
    travel_heading_deg,
)
from companion.planning.obstacles.reform import reform_after_crossing
from companion.planning.types import FloatArray, Kinematics, Pose, Route

__all__ = ["AvoidanceInfeasible", "AvoidancePlan", "SubFormation", "plan_avoidance"]

# A start may head this far off the swarm's mean heading (see docs/obstacles.md): 5x the few
# degrees a swarm flying straight reports, while a UAV still turning (say in an excursion) is
# refused; the initial turn back onto the travel direction then leaves >= 75 of the 90 deg
# maximum turn for the dogleg onto the lane.
HEADING_TOL_DEG = 15.0


@dataclass(frozen=True, slots=True)
class SubFormation:
    """UAVs (indices into starts) crossing together, and the line they follow (k x 2, local m)."""

    id: int
    members: list[int]
    channel: FloatArray
    kind: str = "hull"  # "hull", "strip_low", "strip_high", "open", "around_low", "around_high"


@dataclass(frozen=True, slots=True)
class AvoidancePlan:
    """Full routes (start -> area -> re-formed), sub-formations and the safety figures, metres."""

    routes: list[Route]
    subformations: list[SubFormation]
    common_length_m: float
    min_clearance_m: float  # along the flown routes, from every obstacle edge (inf: no obstacle)
    min_separation_m: float  # between UAVs flying their routes together (sampled every step)
    obstacle_violations: int  # routes that come closer than safety_m to an obstacle
    separation_violations: int  # 1 if some pair comes closer than safety_m, else 0
    channels_found: int  # passages through or beside the obstacles (before the split)
    passable: bool  # False: no channel, everyone flies around
    notes: list[str] = field(default_factory=list)


def _check_inputs(
    starts: Sequence[Pose], kin: Kinematics, spacing_m: float, safety_m: float, heading_deg: float | None
) -> float:
    if not starts:
        raise ValueError("plan_avoidance needs at least one start pose")
    if not (kin.turn_radius_m > 0 and 0 < kin.max_turn_deg < 180 and kin.speed_mps > 0):
        raise ValueError("kinematics need turn_radius_m > 0, 0 < max_turn_deg < 180, speed_mps > 0")
    if not (math.isfinite(spacing_m) and spacing_m > 0):
        raise ValueError(f"spacing_m must be positive, got {spacing_m!r}")
    if not (math.isfinite(safety_m) and safety_m > 0):
        raise ValueError(f"safety_m must be positive, got {safety_m!r}")
    for i, p in enumerate(starts):
        if not (math.isfinite(p.x_m) and math.isfinite(p.y_m) and math.isfinite(p.heading_deg)):
            raise ValueError(f"start {i} is not a finite pose: {p}")
    heading = travel_heading_deg(starts) if heading_deg is None else heading_deg % 360.0
    tol = min(HEADING_TOL_DEG, kin.max_turn_deg / 2.0)
    offsets = heading_offsets_deg(starts, heading)
    worst = int(np.argmax(np.abs(offsets)))
    if abs(offsets[worst]) > tol:
        raise ValueError(
            f"start {worst} heads {starts[worst].heading_deg:.2f} deg, {abs(offsets[worst]):.2f} deg off "
            f"the swarm's mean heading {heading:.2f} deg (at most {tol:g} deg): avoidance plans from a "
            "swarm on a common heading; fly a formation command first"
        )
    return heading


def _check_room(starts: Sequence[Pose], obstacles: Sequence[Circle], safety_m: float) -> None:
    """Starts already closer than the safety distance to each other or to an obstacle have no safe plan."""
    xy = np.array([p.xy for p in starts], dtype=float)
    if len(xy) > 1:
        d = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        d[np.diag_indices(len(xy))] = np.inf
        i, j = np.unravel_index(int(np.argmin(d)), d.shape)
        if d[i, j] < safety_m:
            raise ValueError(
                f"starts {min(i, j)} and {max(i, j)} are {d[i, j]:.1f} m apart, closer than the safety "
                f"distance {safety_m:g} m"
            )
    circ = circles_array(obstacles)
    if len(circ):
        gap = (
            np.hypot(xy[:, None, 0] - circ[None, :, 0], xy[:, None, 1] - circ[None, :, 1]) - circ[None, :, 2]
        )
        i, k = np.unravel_index(int(np.argmin(gap)), gap.shape)
        if gap[i, k] < safety_m:
            where = (
                f"inside obstacle {k}"
                if gap[i, k] < 0
                else f"{gap[i, k]:.1f} m from the edge of obstacle {k}, closer than the safety "
                f"distance {safety_m:g} m"
            )
            raise AvoidanceInfeasible(f"start {i} is {where}")


def heading_offsets_deg(starts: Sequence[Pose], heading_deg: float) -> FloatArray:
    """Each start's heading minus the travel heading, wrapped to (-180, 180] (+ = right of travel)."""
    h = np.array([p.heading_deg for p in starts], dtype=float)
    return np.asarray(180.0 - (180.0 - (h - heading_deg)) % 360.0, dtype=float)


def plan_avoidance(
    starts: Sequence[Pose],
    area: Area,
    obstacles: Sequence[Circle],
    reform: FormationSpec,
    kin: Kinematics,
    *,
    spacing_m: float = 100.0,
    safety_m: float = 50.0,
    omega: float = 1.0,
    step_m: float = 10.0,
    heading_deg: float | None = None,
) -> AvoidancePlan:
    """Plan the swarm through (and around) the obstacle area and back into `reform`.

    starts: one pose per UAV, upstream of the area, headings within HEADING_TOL_DEG (or half the
    max turn) of their circular mean, the direction of travel; each route's first leg leaves along
    its own start heading. spacing_m: d, the lateral interval of UAVs in a channel (eq. 15). safety_m:
    d_safe, the least distance from any obstacle edge and between UAVs. omega: eq. 15's
    scale in (0, 1]. step_m: half the sampling step of the separation checks. heading_deg: the
    direction of travel, if not the starts' circular mean. Raises ValueError for
    bad input and AvoidanceInfeasible when not even flying around the area is safe. Every
    route arrives at its slot at the same moment (equal flown lengths, same speed).
    """
    heading = _check_inputs(starts, kin, spacing_m, safety_m, heading_deg)
    frame = TravelFrame(heading)
    scene = make_scene(area, obstacles, frame, safety_m)
    xy = frame.to_travel(np.array([p.xy for p in starts], dtype=float))
    past = int(np.argmax(xy[:, 0]))
    if xy[past, 0] >= scene.x_min_m:
        raise ValueError(
            f"start {past} is {xy[past, 0] - scene.x_min_m:.0f} m past the area's upstream edge "
            f"(along the swarm's heading {heading:.2f} deg): every start must be upstream of the area"
        )
    _check_room(starts, obstacles, safety_m)
    params = Params(spacing_m, safety_m, omega, step_m)
    crossing = plan_crossing(xy, scene, kin, params, headings_deg=heading_offsets_deg(starts, heading))
    circles = circles_array(obstacles)
    ref_y = float(np.mean(xy[:, 1]))
    routes, common, sep, offsets, notes = reform_after_crossing(
        crossing.paths, frame, reform, kin, circles, ref_y, safety_m, step_m
    )
    owner = {m: g for g, grp in enumerate(crossing.groups) for m in grp.members}
    for i, r in enumerate(routes):
        r.meta.update(subformation=owner[i], transit_m=float(offsets[i]))
    clear = [min_clearance_m([r.waypoints], circles, kin.turn_radius_m) for r in routes]
    subs = [
        SubFormation(g, list(grp.members), frame.to_local(grp.centreline), grp.kind)
        for g, grp in enumerate(crossing.groups)
    ]
    passable = any(not s.kind.startswith("around") for s in subs) or bool(crossing.channels)
    if not crossing.channels:
        notes.append("no passage through or beside the obstacles: the whole swarm flies around the area")
    return AvoidancePlan(
        routes=routes,
        subformations=subs,
        common_length_m=common,
        min_clearance_m=float(min(clear)) if clear else math.inf,
        min_separation_m=sep,
        obstacle_violations=int(sum(c < safety_m - 1e-6 for c in clear)),
        separation_violations=int(sep < safety_m),
        channels_found=len(crossing.channels),
        passable=passable,
        notes=notes,
    )
