"""Lanes and per-UAV transit paths through (or around) the area, in the travel frame.

A sub-formation flies its channel as a line abreast: lane k is the channel centreline offset
sideways by its slot, lanes `lane_spacing_m` apart (d, or tighter when eq. 15 packs more, never
under the separation). Hull lanes follow the centreline after string pulling (kept at least
safety + half width + the arc's corner cut from every obstacle), strip lanes are straight and
centred as near the members as the band allows, fly-around lanes run outside the area's side
wall, past every obstacle by the safety distance. A UAV reaches its lane with a dogleg from its
start; a transit path ends on the lane at a common downstream x (the exit line), heading +x.
"""

from __future__ import annotations

import math

import numpy as np

from companion.planning.obstacles.capacity import lane_count, lane_offsets_m, lane_spacing_m
from companion.planning.obstacles.channels import Channel
from companion.planning.obstacles.clearance import flown_clearance_m
from companion.planning.obstacles.model import Scene
from companion.planning.obstacles.paths import (
    aligning_dogleg,
    dogleg,
    drop_collinear,
    flyable_problems,
    offset_polyline,
    shortcut,
)
from companion.planning.types import FloatArray, Kinematics


def corner_cut_m(kin: Kinematics) -> float:
    """How far the arc of the sharpest allowed turn passes inside its corner: R (sec(b/2) - 1)."""
    return kin.turn_radius_m * (1.0 / math.cos(math.radians(kin.max_turn_deg) / 2.0) - 1.0)


def flown_clear(path: FloatArray, circles: FloatArray, kin: Kinematics, safety_m: float) -> bool:
    """Whether the flown path (arcs included) keeps safety_m from every circle edge."""
    return flown_clearance_m(path, circles, kin.turn_radius_m) >= safety_m - 1e-6


def max_lanes(channel: Channel, spacing_m: float, safety_m: float, separation_m: float) -> int:
    """Lanes the channel's narrowest gate holds (eq. 15 capped by the separation)."""
    return lane_count(channel.narrowest_m, channel.capacity, spacing_m, safety_m, separation_m)


def hull_lanes(
    channel: Channel,
    lanes: int,
    circles: FloatArray,
    kin: Kinematics,
    spacing_m: float,
    safety_m: float,
) -> list[FloatArray] | None:
    """`lanes` lane polylines (low y to high y) for a hull channel, or None if any is unsafe."""
    gap = lane_spacing_m(channel.narrowest_m, lanes, spacing_m, safety_m)
    offsets = lane_offsets_m(lanes, gap)
    half = float(offsets[-1]) if lanes > 1 else 0.0
    c = channel.centreline  # first and last legs run along +x: keep them, pull the middle
    mid = shortcut(c[1:-1], circles, safety_m + half + corner_cut_m(kin))
    line = np.vstack([c[:1], mid, c[-1:]])
    out = []
    for off in offsets:
        lane = drop_collinear(offset_polyline(line, float(off)))
        if flyable_problems(lane, kin) or not flown_clear(lane, circles, kin, safety_m):
            return None
        out.append(lane)
    return out


def straight_lanes(y_m: FloatArray, x_from_m: float, x_to_m: float) -> list[FloatArray]:
    """Horizontal lanes at the given lateral positions."""
    return [np.array([[x_from_m, y], [x_to_m, y]]) for y in np.asarray(y_m, dtype=float)]


def strip_lane_y(channel: Channel, members_y: FloatArray, spacing_m: float, safety_m: float) -> FloatArray:
    """Lane positions in a strip: a line abreast centred on the members, kept inside the band."""
    assert channel.band_m is not None
    lo, hi = channel.band_m
    n = len(members_y)
    gap = lane_spacing_m(hi - lo, n, spacing_m, safety_m)
    offsets = lane_offsets_m(n, gap)
    half = float(offsets[-1]) if n > 1 else 0.0
    centre = float(np.clip(np.mean(members_y), lo + safety_m + half, hi - safety_m - half))
    return np.asarray(centre + offsets, dtype=float)


def around_lane_y(
    side: int, n: int, scene: Scene, spacing_m: float, safety_m: float, x_range_m: tuple[float, float]
) -> FloatArray:
    """Lateral positions of n fly-around lanes beyond the side wall (side +1 high, -1 low).

    The line abreast starts safety_m outside the wall and moves out past every obstacle that
    would come within safety_m of it over x_range_m.
    """
    width = (n - 1) * spacing_m
    circ = scene.circles
    reach = circ[:, 2] + safety_m
    near = circ[(circ[:, 0] + reach > x_range_m[0]) & (circ[:, 0] - reach < x_range_m[1])]
    if side > 0:
        inner = scene.y_max_m + safety_m
        for c in near[np.argsort(near[:, 1] - near[:, 2])]:
            if c[1] - c[2] - safety_m < inner + width and c[1] + c[2] + safety_m > inner:
                inner = c[1] + c[2] + safety_m
        y = inner + np.arange(n) * spacing_m
    else:
        inner = scene.y_min_m - safety_m
        for c in near[np.argsort(-(near[:, 1] + near[:, 2]))]:
            if c[1] + c[2] + safety_m > inner - width and c[1] - c[2] - safety_m < inner:
                inner = c[1] - c[2] - safety_m
        y = inner - np.arange(n)[::-1] * spacing_m
    return np.asarray(y, dtype=float)


ALIGNED_DEG = 1e-7  # a start heading this close to +x flies the plain dogleg


def join_lane(
    start_xy: FloatArray, lane: FloatArray, kin: Kinematics, off_deg: float = 0.0
) -> FloatArray | None:
    """Start (heading off_deg off +x, + = right) -> dogleg -> lane; None when the dogleg does not
    fit before the lane turns."""
    start = np.asarray(start_xy, dtype=float)
    rest = lane[1:]  # lane[0] is the upstream end of the lane's first, straight (+x) leg
    if abs(off_deg) > ALIGNED_DEG:
        bent = aligning_dogleg(start, float(lane[0, 1] - start[1]), off_deg, kin)
        if bent[-1, 0] >= rest[0, 0] - 1e-6:
            return None
        joined = drop_collinear(np.vstack([start, bent, rest]))
        return None if flyable_problems(joined, kin) else joined
    turns = dogleg(start, float(lane[0, 1] - start[1]), kin)
    reach = float(turns[-1, 0]) if len(turns) else float(start[0])
    if reach >= rest[0, 0] - 1e-6:
        return None
    pts = np.vstack([start, turns, rest])
    if len(turns) and abs(lane[0, 1] - start[1]) > 1e-3:
        # the dogleg is flyable by construction (dogleg()) and the lane was checked when it was
        # built; only the joint leg, dogleg end -> first lane vertex, can be too short
        theta = math.atan2(abs(turns[1, 1] - turns[0, 1]), turns[1, 0] - turns[0, 0])
        need = kin.turn_radius_m * math.tan(theta / 2.0)
        if len(rest) > 1:
            need = max(need, kin.min_leg_m)
        return pts if rest[0, 0] - reach >= need - 1e-6 else None
    pts = drop_collinear(pts)
    return None if flyable_problems(pts, kin) else pts


def approach_part(path: FloatArray, lane: FloatArray, kin: Kinematics) -> FloatArray:
    """The part of a joined path before its lane: start, dogleg, and the leg onto the lane.

    The last leg is cut at R + d_s (more than any tangent), so its corner arcs are the flown
    ones; what follows is the lane, whose clearance its builder has already checked.
    """
    hit = np.flatnonzero(np.all(np.abs(path - lane[1]) < 1e-6, axis=1))
    if len(hit) == 0:
        return path
    i = int(hit[0])
    leg = path[i] - path[i - 1]
    length = float(np.hypot(*leg))
    cut = path[i - 1] + leg * min(1.0, (kin.turn_radius_m + kin.min_leg_m) / length)
    return np.vstack([path[:i], cut])


def extend_to(path: FloatArray, x_exit_m: float) -> FloatArray:
    """Continue the path's last leg (heading +x) to the exit line."""
    if x_exit_m <= path[-1, 0] + 1e-6:
        return path
    return drop_collinear(np.vstack([path, [x_exit_m, path[-1, 1]]]))


def exit_line_m(paths: list[FloatArray], scene: Scene, kin: Kinematics, safety_m: float) -> float:
    """A common exit x: past the area, >= d_s past every path's last turn, and past every
    obstacle that starts within 2 d_s of it (so re-forming begins in open air)."""
    last_turn = [p[-2, 0] for p in paths if len(p) > 2]
    x = max([scene.x_max_m, *(t + kin.min_leg_m for t in last_turn)])
    c = scene.circles
    while True:
        lo, hi = c[:, 0] - c[:, 2] - safety_m, c[:, 0] + c[:, 2] + safety_m
        blocking = (lo < x + 2.0 * kin.min_leg_m) & (hi > x)
        if not np.any(blocking):
            return float(x)
        x = float(hi[blocking].max())
