"""Consensus formation waypoints: one communication event (round) moves every UAV's waypoint.

Each UAV i knows its slot offset r_i (slot position relative to the formation reference, in the
plane). From the states X_j it received this round it forms the self-inclusive average of the
implied references X_j - r_j and places its waypoint at that reference plus r_i plus the
forward distance D along the formation heading (the intent of eq. 5-7 of the paper; the printed
eq. 6 averages over neighbours only and then needs many rounds, see docs/method.md):

    W_i = r_i + D u(g) + mean_{j in N_i + {i}} (X_j - r_j)

With full connectivity every UAV computes the same mean, so the formation error is zero after
one round. With lost links the references differ; correction rounds repeat the averaging on the
waypoints (D already applied) and the spread shrinks geometrically. A lost message can be
replaced by the sender's last known state propagated to the round time (dead reckoning).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from companion.planning.formations import formation_error
from companion.planning.geometry import unit
from companion.planning.types import FloatArray

BoolArray = NDArray[np.bool_]
Fill = Literal["drop", "last_known", "relay"]


def formation_waypoint(
    own_xy: FloatArray,
    own_slot_xy: FloatArray,
    received_xy: FloatArray,
    received_slot_xy: FloatArray,
    forward_m: float,
    heading_deg: float,
) -> FloatArray:
    """One UAV's formation waypoint from its own state and the states received this round.

    received_xy (m x 2) are the neighbours' states (positions in the first round, waypoints in
    correction rounds, where forward_m is 0), received_slot_xy their slot offsets in the plane.
    """
    own = np.asarray(own_xy, dtype=float).reshape(1, 2) - np.asarray(own_slot_xy, dtype=float).reshape(1, 2)
    others = np.asarray(received_xy, dtype=float).reshape(-1, 2) - np.asarray(
        received_slot_xy, dtype=float
    ).reshape(-1, 2)
    reference = np.vstack([own, others]).mean(axis=0)
    return reference + np.asarray(own_slot_xy, dtype=float).reshape(2) + forward_m * unit(heading_deg)


def relay_waypoint(
    known_xy: FloatArray,
    known_slot_xy: FloatArray,
    own_slot_xy: FloatArray,
    forward_m: float,
    heading_deg: float,
) -> FloatArray:
    """Waypoint from every first-round state this UAV knows (own, received, relayed), fill="relay".

    known_xy (m x 2) are first-round positions of the UAVs this UAV knows of, itself included;
    UAVs that know the same set place consistent waypoints whatever that set is.
    """
    refs = np.asarray(known_xy, dtype=float).reshape(-1, 2) - np.asarray(known_slot_xy, dtype=float).reshape(
        -1, 2
    )
    return refs.mean(axis=0) + np.asarray(own_slot_xy, dtype=float).reshape(2) + forward_m * unit(heading_deg)


def dead_reckon(xy: FloatArray, heading_deg: float | FloatArray, speed_mps: float, dt_s: float) -> FloatArray:
    """Positions propagated dt_s ahead at constant speed and heading (constant-speed fixed-wings)."""
    return np.asarray(xy, dtype=float) + speed_mps * dt_s * unit(heading_deg)


def link_mask(
    n: int,
    rng: np.random.Generator,
    loss: float = 0.0,
    directed: bool = False,
    positions_xy: FloatArray | None = None,
    range_m: float | None = None,
) -> BoolArray:
    """mask[i, j]: UAV i received j's message this round. Loss per link (or per message if directed)."""
    if not 0.0 <= loss <= 1.0:
        raise ValueError("loss must be in [0, 1]")
    up = rng.random((n, n)) >= loss
    if not directed:
        up = np.triu(up, 1)
        up = up | up.T
    if range_m is not None:
        if positions_xy is None:
            raise ValueError("a range-limited topology needs positions")
        p = np.asarray(positions_xy, dtype=float)
        up &= np.hypot(p[:, None, 0] - p[None, :, 0], p[:, None, 1] - p[None, :, 1]) <= range_m
    np.fill_diagonal(up, False)
    return up


def consensus_round(refs_xy: FloatArray, mask: BoolArray) -> FloatArray:
    """All UAVs' reference estimates after one round: self-inclusive average over received ones."""
    w = np.asarray(mask, dtype=float).copy()
    np.fill_diagonal(w, 1.0)
    return (w @ refs_xy) / w.sum(axis=1, keepdims=True)


@dataclass(frozen=True, slots=True)
class ConsensusRun:
    """Waypoints after each round, the max formation error after each round, rounds to tolerance."""

    waypoints_xy: list[FloatArray]
    error_max_m: FloatArray
    rounds_to_tol: int | None
    delivered: int = 0
    sent: int = 0
    masks: list[BoolArray] = field(default_factory=list)


def simulate_consensus(
    states_xy: FloatArray,
    slots_xy: FloatArray,
    heading_deg: float,
    forward_m: float,
    losses: Sequence[float],
    rng: np.random.Generator,
    tol_m: float = 1.0,
    max_rounds: int = 50,
    fill: Fill = "drop",
    prior_xy: FloatArray | None = None,
    directed: bool = False,
    range_m: float | None = None,
) -> ConsensusRun:
    """Rounds of the consensus update over random link failures until the error is within tol_m.

    losses[k] is the link failure rate of round k (the last value repeats). fill="drop" averages
    over received states only (the paper); fill="last_known" uses, for a lost message, the last
    state received from that UAV, starting from prior_xy (states from before round 0, already
    propagated to the round time by the caller, e.g. with dead_reckon; default: no prior, so the
    first round drops). fill="relay" (ours) has every message carry the first-round states its
    sender knows, so each UAV averages the same first-round states once they have spread: all
    agree as soon as every UAV knows the same set, typically after two rounds at 18 % loss.
    """
    x = np.asarray(states_xy, dtype=float)
    r = np.asarray(slots_xy, dtype=float)
    n = len(x)
    if r.shape != x.shape:
        raise ValueError("states_xy and slots_xy must both be n x 2")
    if not losses:
        raise ValueError("losses needs at least one value")
    refs = refs0 = x - r
    knows = np.eye(n, dtype=bool)
    eye = np.eye(n, dtype=bool)
    known = np.broadcast_to(refs if prior_xy is None else np.asarray(prior_xy) - r, (n, n, 2)).copy()
    have = eye.copy() if prior_xy is None else np.ones((n, n), dtype=bool)
    shift = forward_m * unit(heading_deg)
    waypoints, errors, masks = [], [], []
    sent = delivered = 0
    hit: int | None = None
    for k in range(max_rounds):
        mask = link_mask(n, rng, losses[min(k, len(losses) - 1)], directed, x, range_m)
        masks.append(mask)
        sent += n * (n - 1)
        delivered += int(mask.sum())
        got = mask | eye
        if fill == "drop":
            refs = consensus_round(refs, mask)
        elif fill == "relay":
            knows = got if k == 0 else knows | ((mask.astype(int) @ knows.astype(int)) > 0)
            refs = (knows.astype(float) @ refs0) / knows.sum(axis=1, keepdims=True)
        else:
            known = np.where(got[:, :, None], refs[None, :, :], known)
            have |= got
            refs = (have[:, :, None] * known).sum(axis=1) / have.sum(axis=1, keepdims=True)
        wp = refs + r + shift
        waypoints.append(wp)
        errors.append(float(formation_error(wp, r).max()))
        if errors[-1] <= tol_m:
            hit = k + 1
            break
    return ConsensusRun(waypoints, np.array(errors), hit, delivered, sent, masks)
