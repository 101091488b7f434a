"""A formation command planned for the whole swarm: slots, consensus waypoints, synchronised routes.

plan_formation is the swarm-level composition of the pure parts, used by `swarm plan`, the
ground station's preview and the tests: assign slots (optimal or index order), pick the forward
distance D (the smallest that lets every UAV fly the forward route family, moved ahead once if
noisy start headings need room for their preferred routes), run the consensus rounds over the
given link losses, plan equal-length routes to the agreed waypoints, and check separation
along them, resolving conflicts with altitude layers. Starts may carry the noise a flying
swarm reports (docs/planning.md, "Noisy starts"). It reads no clock and no
network; the companion runs the same steps one UAV at a time.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from companion.planning.assignment import assign_slots
from companion.planning.consensus import Fill, simulate_consensus
from companion.planning.formations import FormationSpec, formation_error, slot_positions
from companion.planning.geometry import unit
from companion.planning.routes import STRAIGHT_AHEAD_M, min_forward_m, plan_synchronised_routes
from companion.planning.separation import VERTICAL_MIN_M, Separation, altitude_layers, route_separation
from companion.planning.types import FloatArray, Kinematics, Pose, Route

# Starts this close together are one launch point (the reported positions of aircraft waiting
# at one catapult scatter by the position noise, up to 20 m each).
LAUNCH_POINT_M = 50.0


@dataclass(frozen=True, slots=True)
class UavPlan:
    """One UAV's part of a plan; arrival_s counts from the plan time."""

    id: int
    start: Pose
    target: Pose
    route: Route
    slot: int
    offset_m: float
    arrival_s: float
    altitude_layer: int = 0


@dataclass(frozen=True, slots=True)
class FormationPlan:
    """The planned command for every UAV, with its consensus and separation figures."""

    uavs: list[UavPlan]
    spec: FormationSpec
    heading_deg: float
    common_length_m: float
    forward_m: float
    comm_rounds: int
    formation_error_max_m: float
    separation: Separation
    resolution: str  # "none", "assignment", "excursion_sides" or "altitude_layers"
    notes: list[str] = field(default_factory=list)
    sides: list[float] | None = None  # excursion side per UAV passed to the route planner (None: default)

    def end_poses(self) -> list[Pose]:
        """Where every UAV is when the formation is formed (all at the same moment)."""
        return [u.target for u in self.uavs]


def mean_heading_deg(headings_deg: Sequence[float]) -> float:
    """Circular mean of compass headings, degrees in [0, 360)."""
    v = unit(np.asarray(headings_deg, dtype=float)).sum(axis=0)
    if np.hypot(*v) < 1e-9:
        raise ValueError("headings cancel out; give the formation heading explicitly")
    return float(np.round(np.degrees(np.arctan2(v[0], v[1])), 9) % 360.0)


def adaptive_forward_m(
    starts: Sequence[Pose],
    slots_xy: FloatArray,
    heading_deg: float,
    kin: Kinematics,
    resolution_m: float = 1.0,
) -> float:
    """Smallest D >= 0, rounded up to resolution_m with half a step of margin, with which every UAV
    has a forward route.

    The reference is the full-connectivity agreement mean(x_j - r_j); each UAV's least D comes
    from a small LP (routes.min_forward_m) and the swarm needs the largest of them.
    """
    x = np.array([p.xy for p in starts])
    base = (x - slots_xy).mean(axis=0) + slots_xy
    needs = [
        min_forward_m(s, Pose(float(base[i, 0]), float(base[i, 1]), heading_deg), kin)
        for i, s in enumerate(starts)
    ]
    need = max(needs)
    if not math.isfinite(need):
        i = needs.index(need)
        raise ValueError(
            f"no forward distance lets UAV index {i} (heading {starts[i].heading_deg:.2f} deg) reach its "
            f"slot on the formation heading {heading_deg:.2f} deg"
        )
    # Half a step of margin: the exact geometry of a formed swarm gives whole-metre needs, which
    # telemetry noise would otherwise round either way (a metre's difference in every route).
    return math.ceil(need / resolution_m + 0.5) * resolution_m


def _launch_orders(rel: FloatArray, heading_deg: float) -> list[NDArray[np.int_]]:
    """Slot orders for aircraft launched one by one from one point: by lateral and along offset,
    both ways (launch order k takes slot order[k]); nested routes often need no layers."""
    lateral = rel @ unit(heading_deg + 90.0)
    along = rel @ unit(heading_deg)
    return [np.argsort(key, kind="stable") for key in (lateral, -lateral, along, -along)]


def plan_formation(
    ids: Sequence[int],
    starts: Sequence[Pose],
    spec: FormationSpec,
    kin: Kinematics,
    *,
    heading_deg: float | None = None,
    reference_xy: FloatArray | None = None,
    offsets_m: Sequence[float] | None = None,
    assignment: str = "optimal",
    losses: Sequence[float] = (0.0,),
    fill: Fill = "drop",
    seed: int = 0,
    safe_distance_m: float = 50.0,
    vertical_separation_m: float = VERTICAL_MIN_M,
    tol_m: float = 1.0,
    max_rounds: int = 50,
    margin_m: float | None = None,
    prior_xy: FloatArray | None = None,
    range_m: float | None = None,
    assign_layers: bool = True,
) -> FormationPlan:
    """Plan one formation command. reference_xy fixes the formation (assembly at a point, no
    consensus needed); otherwise the waypoints come from consensus rounds over `losses`, with
    `fill`, `prior_xy` and `range_m` (link range) as in simulate_consensus. Pairs still in
    conflict go on altitude layers unless `assign_layers` is off (a caller that checks the
    routes as flown, settling leg included, assigns them itself: `companion.swarm_plan`)."""
    n = len(starts)
    if n == 0 or len(ids) != n:
        raise ValueError("need one id per start pose and at least one UAV")
    for i, p in enumerate(starts):
        if not all(map(math.isfinite, (p.x_m, p.y_m, p.heading_deg, p.alt_offset_m))):
            raise ValueError(f"start {i} (id {ids[i]}) is not a finite pose: {p}")
    if heading_deg is not None and not math.isfinite(heading_deg):
        raise ValueError(f"heading_deg must be a finite compass heading, got {heading_deg!r}")
    heading = (
        mean_heading_deg([p.heading_deg for p in starts]) if heading_deg is None else heading_deg % 360.0
    )
    if heading >= 360.0:  # a tiny negative heading wraps to 360.0 in floating point: it is north, 0
        heading = 0.0
    rel = slot_positions(spec, n, np.zeros(2), heading)
    x = np.array([p.xy for p in starts])
    notes: list[str] = []
    off = np.zeros(n) if offsets_m is None else np.asarray(offsets_m, dtype=float)
    variants: list[tuple[NDArray[np.int_], FloatArray, FloatArray | None]]  # slots, waypoints, sides
    if reference_xy is not None:
        slot_xy = rel + np.asarray(reference_xy, dtype=float).reshape(1, 2)
        orders = [assign_slots(x, slot_xy, assignment)]
        if assignment == "optimal" and np.ptp(x, axis=0).max() < LAUNCH_POINT_M:
            orders += _launch_orders(rel, heading)  # one launch point: every order is as short
        variants = [(order, slot_xy[order], None) for order in orders]
        forward, rounds, err, fix = 0.0, 0, 0.0, "assignment"
    else:
        slot_of = assign_slots(x, rel + (x.mean(axis=0) - rel.mean(axis=0)), assignment)
        mine = rel[slot_of]
        forward = adaptive_forward_m(starts, mine, heading, kin)
        run = simulate_consensus(
            x,
            mine,
            heading,
            forward,
            list(losses),
            np.random.default_rng(seed),
            tol_m,
            max_rounds,
            fill,
            prior_xy,
            range_m=range_m,
        )
        rounds = len(run.waypoints_xy)
        err = float(run.error_max_m[-1])
        if run.rounds_to_tol is None:
            notes.append(f"consensus stopped after {max_rounds} rounds at {err:.2f} m formation error")
        wp = run.waypoints_xy[-1]
        # excursions outward; a UAV about on the centre line (position noise) takes the right
        lateral = (wp - wp.mean(axis=0)) @ unit(heading + 90.0)
        outward: FloatArray = np.where(np.abs(lateral) < STRAIGHT_AHEAD_M, 0.0, np.sign(lateral))
        variants = [(slot_of, wp, outward), (slot_of, wp, None), (slot_of, wp, -outward)]
        fix = "excursion_sides"
    best = None
    first_conflicts = 0
    k, moved = 0, reference_xy is not None  # an assembly point stays where it is
    while k < len(variants):
        order, wp, sides = variants[k]
        targets = [Pose(float(w[0]), float(w[1]), heading) for w in wp]
        sync = plan_synchronised_routes(
            starts, targets, kin, offsets_m, margin_m, sides=None if sides is None else sides.tolist()
        )
        if not moved and sync.ahead_m > 0.0:
            # start headings a little off the formation's: some UAV's preferred (bent) route needs
            # more room ahead; move the formation forward once (and start over) rather than flip
            # its excursion side
            moved, shift = True, math.ceil(sync.ahead_m)
            forward += shift
            variants = [(o, w + shift * unit(heading), sd) for o, w, sd in variants]
            best, first_conflicts, k = None, 0, 0
            continue
        sep = route_separation(
            sync.routes, kin.turn_radius_m, kin.speed_mps, safe_distance_m, off / kin.speed_mps
        )
        score = (len(sep.conflicts), round(sync.common_length_m, 3), -sep.min_m, k)
        first_conflicts = len(sep.conflicts) if k == 0 else first_conflicts
        if best is None or score < best[0]:
            best = (score, order, wp, targets, sync, sep, sides)
        if not sep.conflicts and reference_xy is None:
            break  # switch variants share targets, hence C: the first without conflicts is best
        k += 1
    assert best is not None
    _, slot_of, waypoints, targets, sync, sep, chosen_sides = best
    layers = [0] * n
    resolution = fix if first_conflicts and not sep.conflicts else "none"
    if sep.conflicts and assign_layers:
        alts = [p.alt_offset_m for p in starts]
        assigned = altitude_layers(n, sep.windows, alts, vertical_min_m=vertical_separation_m)
        layers = assigned.layers
        resolution = "altitude_layers"
        notes.append(
            f"{len(sep.conflicts)} pairs closer than {safe_distance_m} m: put on {max(layers) + 1} layers"
        )
        notes += assigned.notes([int(i) for i in ids])
    arrival = sync.common_length_m / kin.speed_mps
    uavs = [
        UavPlan(
            int(ids[i]),
            starts[i],
            targets[i],
            sync.routes[i],
            int(slot_of[i]),
            float(off[i]),
            arrival,
            layers[i],
        )
        for i in range(n)
    ]
    final_err = float(formation_error(waypoints, rel[slot_of]).max())
    return FormationPlan(
        uavs,
        spec,
        heading,
        sync.common_length_m,
        forward,
        rounds,
        max(err, final_err),
        sep,
        resolution,
        notes,
        None if chosen_sides is None else [float(v) for v in chosen_sides],
    )
