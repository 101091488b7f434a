"""The crossing: which UAV takes which channel (or flies around), and its path to the exit line.

Options across the travel direction: fly around low, strip low, hull channels by entry, strip
high, fly around high. Capacities start at what each channel's lanes safely hold; the swarm is
split (split.py), every member joins its lane with a dogleg, and each transit path is checked
as flown (arcs included) for obstacle clearance and, all together, for separation. A failing
option loses one place and the split is redone; this ends because capacities only shrink and
the fly-around options, which never shrink, are built clear of every obstacle. Travel frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.planning.obstacles.channels import Channel, hull_channels, strip_channels
from companion.planning.obstacles.clearance import close_pairs, flown_clearance_m
from companion.planning.obstacles.gates import build_gates
from companion.planning.obstacles.model import Scene
from companion.planning.obstacles.split import Option, split_by_capacity
from companion.planning.obstacles.transit import (
    approach_part,
    around_lane_y,
    exit_line_m,
    extend_to,
    flown_clear,
    hull_lanes,
    join_lane,
    max_lanes,
    straight_lanes,
    strip_lane_y,
)
from companion.planning.types import FloatArray, Kinematics


class AvoidanceInfeasible(ValueError):
    """No safe crossing exists (even flying around the area); says why."""


@dataclass(frozen=True, slots=True)
class Params:
    """Spacing d between lanes, safety distance d_safe (obstacles and UAVs), eq. 15's omega, check step."""

    spacing_m: float
    safety_m: float
    omega: float
    step_m: float

    @property
    def separation_m(self) -> float:
        """Least distance between UAVs: the safety distance."""
        return self.safety_m


@dataclass(frozen=True, slots=True)
class Group:
    """One sub-formation of the crossing: kind, members (lateral order), centreline (travel frame)."""

    kind: str
    members: list[int]
    centreline: FloatArray


@dataclass(frozen=True, slots=True)
class Crossing:
    """Sub-formations, each UAV's transit path (to the exit line), and the channels found."""

    groups: list[Group]
    paths: list[FloatArray]
    x_exit_m: float
    channels: list[Channel]


def _slot(ch: Channel | None, side: int, scene: Scene, p: Params, cap: int) -> Option:
    if ch is None:
        y = scene.y_max_m + p.safety_m if side > 0 else scene.y_min_m - p.safety_m
        return Option(y, y, -1)
    if ch.band_m is not None:
        return Option(ch.band_m[0] + p.safety_m, ch.band_m[1] - p.safety_m, cap)
    return Option(ch.entry_y_m, ch.entry_y_m, cap)


class _Builder:
    """Builds lanes and transit paths for one split; remembers what could not be built."""

    def __init__(
        self, xy: FloatArray, off: FloatArray, scene: Scene, kin: Kinematics, p: Params, verify: bool
    ) -> None:
        self.xy, self.off, self.scene, self.kin, self.p, self.verify = xy, off, scene, kin, p, verify
        self._hull_cache: dict[tuple[int, int], list[FloatArray] | None] = {}
        self.why = ""  # what the last failed build could not do, for the user

    def hull(self, index: int, ch: Channel, k: int) -> list[FloatArray] | None:
        key = (index, k)
        if key not in self._hull_cache:
            circ = self.scene.circles
            p = self.p
            self._hull_cache[key] = hull_lanes(ch, k, circ, self.kin, p.spacing_m, p.safety_m)
        return self._hull_cache[key]

    def lanes(self, index: int, ch: Channel | None, side: int, members: list[int]) -> list[FloatArray] | None:
        sc, p = self.scene, self.p
        if ch is None:
            x_range = (float(self.xy[:, 0].min()), sc.x_max_m + 4.0 * self.kin.min_leg_m)
            gap = max(p.spacing_m, p.separation_m)
            y = around_lane_y(side, len(members), sc, gap, p.safety_m, x_range)
            return straight_lanes(y, sc.x_min_m, sc.x_max_m)
        if ch.band_m is not None:
            y = strip_lane_y(ch, self.xy[members, 1], p.spacing_m, p.safety_m)
            return straight_lanes(y, sc.x_min_m, sc.x_max_m)
        return self.hull(index, ch, len(members))

    def unsafe(self, path: FloatArray) -> bool:
        """True when the flown path comes closer than the safety distance to an obstacle."""
        return not flown_clear(path, self.scene.circles, self.kin, self.p.safety_m)

    def paths(self, lanes: list[FloatArray], members: list[int]) -> list[FloatArray] | None:
        out = []
        for m, lane in zip(members, lanes, strict=True):
            path = join_lane(self.xy[m], lane, self.kin, float(self.off[m]))
            if path is None:
                ahead = self.scene.x_min_m - float(self.xy[m, 0])
                self.why = f"start {m} ({ahead:.0f} m before the area) has no room to turn onto its lane"
                return None
            approach = approach_part(path, lane, self.kin)
            if self.verify and self.unsafe(approach):  # lanes are clear
                clear = flown_clearance_m(approach, self.scene.circles, self.kin.turn_radius_m)
                self.why = f"the approach of start {m} passes {clear:.0f} m from an obstacle edge"
                return None
            out.append(path)
        return out


def _feasible_lanes(b: _Builder, index: int, ch: Channel, p: Params) -> int:
    k = max_lanes(ch, p.spacing_m, p.safety_m, p.separation_m)
    if ch.band_m is None:
        while k > 0 and b.hull(index, ch, k) is None:
            k -= 1
    return k


def plan_crossing(
    xy: FloatArray,
    scene: Scene,
    kin: Kinematics,
    p: Params,
    verify: bool = True,
    headings_deg: FloatArray | None = None,
) -> Crossing:
    """Split the swarm (start positions xy, travel frame, heading +x) over channels and fly-arounds.

    headings_deg: each start's heading off +x (compass sense, + = right; default 0), which its
    first leg keeps. verify=False skips the flown-path checks of approaches and of separation
    (lanes are still built clear): the construction alone, as the paper times it; plan_avoidance
    always verifies.
    """
    n = len(xy)
    off = np.zeros(n) if headings_deg is None else np.asarray(headings_deg, dtype=float)
    channels = hull_channels(build_gates(scene), scene, p.spacing_m, p.safety_m, p.omega)
    channels += strip_channels(scene, p.spacing_m, p.safety_m, p.omega)
    channels.sort(key=lambda c: c.entry_y_m if c.band_m is None else 0.5 * sum(c.band_m))
    b = _Builder(xy, off, scene, kin, p, verify)
    slots: list[Channel | None] = [None, *channels, None]
    caps = [-1] + [_feasible_lanes(b, i, ch, p) for i, ch in enumerate(channels)] + [-1]
    ref = float(np.mean(xy[:, 1]))
    why = ""
    for _ in range(sum(max(c, 0) for c in caps) + 2):
        options = [_slot(ch, 1 if j else -1, scene, p, caps[j]) for j, ch in enumerate(slots)]
        split = split_by_capacity(xy[:, 1], options, ref)
        paths: dict[int, FloatArray] = {}
        lines: dict[int, FloatArray] = {}
        failed = None
        for j, members in enumerate(split):
            if not members:
                continue
            lanes = b.lanes(j - 1, slots[j], 1 if j else -1, members)
            built = None if lanes is None else b.paths(lanes, members)
            if lanes is None or built is None:
                failed = j
                why = b.why if built is None else "no safe lanes"
                break
            paths.update(zip(members, built, strict=True))
            lines[j] = _centreline(slots[j], lanes, built)
        if failed is None:
            x_exit = exit_line_m(list(paths.values()), scene, kin, p.safety_m)
            ordered = [extend_to(paths[i], x_exit) for i in range(n)]
            if not b.verify:
                pairs = np.zeros((0, 2), dtype=int)
            else:
                pairs, least = close_pairs(ordered, kin.turn_radius_m, 2.0 * p.step_m, p.separation_m)
                ext = [np.vstack([paths[i][-1], ordered[i][-1]]) for i in range(n)]
                tails = [i for i, e in enumerate(ext) if e[1, 0] > e[0, 0] + 1e-6 and b.unsafe(e)]
                if tails:
                    c = flown_clearance_m(ext[tails[0]], scene.circles, kin.turn_radius_m)
                    why = f"the path of start {tails[0]} past the area passes {c:.0f} m from an obstacle edge"
                elif len(pairs):
                    why = f"starts {pairs[0, 0]} and {pairs[0, 1]} come within {least[0]:.0f} m of each other"
                pairs = np.vstack([np.array([[i, i] for i in tails], dtype=int).reshape(-1, 2), pairs])
            if len(pairs) == 0:
                groups = [Group(_kind(slots[j], j), split[j], lines[j]) for j in sorted(lines)]
                return Crossing(groups, ordered, x_exit, channels)
            failed = _blame(pairs, split, caps)
        if failed is None or caps[failed] < 0:
            raise AvoidanceInfeasible(
                f"no safe crossing, not even around the area: {why} (safety distance {p.safety_m:g} m)"
            )
        caps[failed] = len(split[failed]) - 1
    raise AvoidanceInfeasible("no safe split found")  # unreachable: capacities only shrink


def _blame(pairs: FloatArray, split: list[list[int]], caps: list[int]) -> int | None:
    """The channel option to shrink for the first conflict (never a fly-around); (i, i): UAV i alone."""
    owner = {m: j for j, members in enumerate(split) for m in members}
    for a, b in pairs:
        choices = [owner[int(a)], owner[int(b)]]
        choices = [j for j in choices if caps[j] >= 0]
        if choices:
            return min(choices, key=lambda j: len(split[j]))
    return None


def _kind(ch: Channel | None, j: int) -> str:
    if ch is None:
        return "around_high" if j else "around_low"
    return ch.kind


def _centreline(ch: Channel | None, lanes: list[FloatArray], paths: list[FloatArray]) -> FloatArray:
    """A sub-formation's channel: its lanes' mean line, or for a fly-around its middle detour."""
    if ch is None:
        return paths[len(paths) // 2].copy()
    return np.mean(np.stack(lanes), axis=0)
