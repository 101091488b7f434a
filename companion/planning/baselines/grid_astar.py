"""The paper's comparison baseline (section 6.4.2, Fig. 24): every UAV plans alone by grid A*.

An occupancy grid covers the area (travel frame, cells of `cell_m`); a cell is blocked when
its centre is within r + safety + the sharpest corner cut + half a cell diagonal of an
obstacle, so a path through free cell centres, flown with arcs, keeps the same clearance as
ours. Each UAV then runs its own A* (8-connected, heapq, heuristic: distance left to the
downstream edge) from where it meets the upstream edge to any cell on the downstream edge;
the cell path is string-pulled and flown on to the exit line. The UAVs ignore each other.
The same synchronised re-forming (routes.plan_synchronised_routes) can follow.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from companion.planning.formations import FormationSpec
from companion.planning.geometry import flown_length
from companion.planning.obstacles.model import Area, Circle, TravelFrame, make_scene, travel_heading_deg
from companion.planning.obstacles.paths import drop_collinear, flyable_problems, shortcut
from companion.planning.obstacles.reform import reform_after_crossing
from companion.planning.obstacles.transit import corner_cut_m
from companion.planning.types import FloatArray, Kinematics, Pose, Route

_SQRT2 = math.sqrt(2.0)
_STEPS = [(1, 0, 1.0), (1, 1, _SQRT2), (1, -1, _SQRT2), (0, 1, 1.0), (0, -1, 1.0)]
_BACK = [(-1, 0, 1.0), (-1, 1, _SQRT2), (-1, -1, _SQRT2)]


@dataclass(frozen=True, slots=True)
class GridPlan:
    """Per-UAV paths (local frame, start -> exit line), flown lengths, and what went wrong."""

    paths: list[FloatArray]
    lengths_m: FloatArray
    unflyable: int  # paths whose string-pulled polyline breaks the turn / leg constraints
    expanded: int  # A* node expansions over all UAVs
    routes: list[Route] | None = None  # with `reform`: full synchronised routes into it
    min_separation_m: float | None = None  # with `reform`: between UAVs flying the routes


def occupancy(
    circles: FloatArray, x0: float, y0: float, nx: int, ny: int, cell_m: float, inflate_m: float
) -> NDArray[np.bool_]:
    """Blocked cells (nx x ny): centre within radius + inflate_m of a circle."""
    xs = x0 + (np.arange(nx) + 0.5) * cell_m
    ys = y0 + (np.arange(ny) + 0.5) * cell_m
    blocked = np.zeros((nx, ny), dtype=bool)
    for cx, cy, r in circles:
        reach = r + inflate_m
        ix = np.flatnonzero(np.abs(xs - cx) <= reach)
        iy = np.flatnonzero(np.abs(ys - cy) <= reach)
        if len(ix) and len(iy):
            d = np.hypot(xs[ix, None] - cx, ys[None, iy] - cy)
            blocked[np.ix_(ix, iy)] |= d <= reach
    return blocked


def astar_to_edge(blocked: NDArray[np.bool_], start: tuple[int, int]) -> tuple[list[tuple[int, int]], int]:
    """Cheapest 8-connected cell path from start to any cell of the last column; ([], n) if none."""
    nx, ny = blocked.shape
    if blocked[start]:
        return [], 0
    goal_x = nx - 1
    best = {start: 0.0}
    parent: dict[tuple[int, int], tuple[int, int]] = {}
    heap = [(float(goal_x - start[0]), 0.0, start)]
    expanded = 0
    closed: set[tuple[int, int]] = set()
    while heap:
        _, g, node = heapq.heappop(heap)
        if node in closed:
            continue
        closed.add(node)
        expanded += 1
        if node[0] == goal_x:
            path = [node]
            while path[-1] in parent:
                path.append(parent[path[-1]])
            return path[::-1], expanded
        x, y = node
        for dx, dy, cost in _STEPS + _BACK:
            nxt = (x + dx, y + dy)
            if not (0 <= nxt[0] < nx and 0 <= nxt[1] < ny) or blocked[nxt] or nxt in closed:
                continue
            if dx and dy and (blocked[x + dx, y] or blocked[x, y + dy]):
                continue  # no corner cutting past a blocked cell
            ng = g + cost
            if ng < best.get(nxt, math.inf):
                best[nxt] = ng
                parent[nxt] = node
                heapq.heappush(heap, (ng + goal_x - nxt[0], ng, nxt))
    return [], expanded


def plan_grid_astar(
    starts: Sequence[Pose],
    area: Area,
    obstacles: Sequence[Circle],
    kin: Kinematics,
    *,
    safety_m: float = 50.0,
    cell_m: float = 50.0,
    reform: FormationSpec | None = None,
) -> GridPlan:
    """Plan each UAV alone through the area by grid A*; raises ValueError if one has no path.

    With `reform`, the same synchronised re-forming as plan_avoidance follows (when every grid
    path is flyable), so the two plans can be compared end to end.
    """
    if not (cell_m > 0 and math.isfinite(cell_m)):
        raise ValueError(f"cell_m must be positive, got {cell_m!r}")
    frame = TravelFrame(travel_heading_deg(starts))
    scene = make_scene(area, obstacles, frame, safety_m)
    nx = max(2, math.ceil((scene.x_max_m - scene.x_min_m) / cell_m))
    ny = max(1, math.ceil((scene.y_max_m - scene.y_min_m) / cell_m))
    inflate = safety_m + corner_cut_m(kin) + cell_m * _SQRT2 / 2.0
    blocked = occupancy(scene.circles, scene.x_min_m, scene.y_min_m, nx, ny, cell_m, inflate)
    xy = frame.to_travel(np.array([p.xy for p in starts], dtype=float))
    x_exit = scene.x_max_m + kin.min_leg_m
    travel: list[FloatArray] = []
    paths, lengths, unflyable, expanded = [], [], 0, 0
    for i, (x, y) in enumerate(xy):
        iy = int(np.clip((y - scene.y_min_m) // cell_m, 0, ny - 1))
        cells, n = astar_to_edge(blocked, (0, iy))
        expanded += n
        if not cells:
            raise ValueError(f"UAV index {i}: no grid path through the area")
        centres = (np.array(cells, dtype=float) + 0.5) * cell_m
        pts = centres + np.array([scene.x_min_m, scene.y_min_m])
        pts = np.vstack([[scene.x_min_m, y], pts, [x_exit, pts[-1, 1]]])
        pts = shortcut(pts, scene.circles, safety_m + corner_cut_m(kin))
        line = drop_collinear(np.vstack([[x, y], pts, [x_exit + kin.min_leg_m, pts[-1, 1]]]))
        bad = bool(flyable_problems(line, kin))
        unflyable += bad
        polyline_m = float(np.hypot(*np.diff(line, axis=0).T).sum())
        length = polyline_m if bad else flown_length(line, kin.turn_radius_m)
        travel.append(line)
        paths.append(frame.to_local(line))
        lengths.append(length)
    if reform is None or unflyable:
        return GridPlan(paths, np.array(lengths), unflyable, expanded)
    routes, _, sep, _, _ = reform_after_crossing(
        travel, frame, reform, kin, scene.circles, float(np.mean(xy[:, 1])), safety_m, 10.0
    )
    return GridPlan(paths, np.array(lengths), unflyable, expanded, routes, sep)
