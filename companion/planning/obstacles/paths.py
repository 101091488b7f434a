"""Polyline tools for channel lanes (travel frame): offsets, shortcuts, doglegs, clean-up.

Flyability follows the project's route contract: every turn <= beta_max, every interior leg
>= d_s = 2 R tan(beta_max / 2), first and last legs long enough for their one tangent. The
lateral dogleg that moves a UAV from its start onto a lane turns by theta and back, with the
diagonal leg |dy| / sin(theta) >= d_s, so theta = min(beta_max, asin(|dy| / d_s)). A UAV
that does not head exactly along the travel direction turns onto the diagonal from its own
heading instead (`aligning_dogleg`), so its first leg still leaves along its heading.
"""

from __future__ import annotations

import math

import numpy as np

from companion.planning.geometry import signed_turns_deg
from companion.planning.types import FloatArray, Kinematics

_TOL = 1e-6


def offset_polyline(line: FloatArray, offset_m: float) -> FloatArray:
    """The polyline shifted `offset_m` to its left (mitred corners: parallel legs)."""
    p = np.asarray(line, dtype=float)
    d = np.diff(p, axis=0)
    d /= np.hypot(d[:, 0], d[:, 1])[:, None]
    n = np.stack([-d[:, 1], d[:, 0]], axis=1)  # left normals per leg
    n_in = np.vstack([n[:1], n])
    n_out = np.vstack([n, n[-1:]])
    bis = n_in + n_out
    bis /= np.hypot(bis[:, 0], bis[:, 1])[:, None]
    scale = offset_m / np.einsum("ij,ij->i", bis, n_in)
    return p + bis * scale[:, None]


def segment_clearance_m(a: FloatArray, b: FloatArray, circles: FloatArray) -> float:
    """Least distance (m) from segment a-b to the edge of any circle; inf without circles."""
    if len(circles) == 0:
        return math.inf
    d = b - a
    dd = max(float(d @ d), 1e-12)
    rel = circles[:, :2] - a
    t = np.clip(rel @ d / dd, 0.0, 1.0)
    near = a + t[:, None] * d
    return float((np.hypot(*(near - circles[:, :2]).T) - circles[:, 2]).min())


def shortcut(line: FloatArray, circles: FloatArray, clearance_m: float) -> FloatArray:
    """String pulling: keep the first and last points, skip every vertex a clear segment can.

    A segment is clear when it stays `clearance_m` from every circle edge; segments of the
    input that are not clear are kept as they are (the caller's clearance check rejects them).
    """
    p = np.asarray(line, dtype=float)
    out = [p[0]]
    i = 0
    while i < len(p) - 1:
        j = len(p) - 1
        while j > i + 1 and segment_clearance_m(p[i], p[j], circles) < clearance_m:
            j -= 1
        out.append(p[j])
        i = j
    return np.array(out)


def drop_collinear(line: FloatArray, tol_deg: float = 1e-6) -> FloatArray:
    """Remove repeated points and vertices that do not turn (they would count as short legs)."""
    p = np.asarray(line, dtype=float)
    keep = [p[0]]
    for q in p[1:]:
        if np.hypot(*(q - keep[-1])) > _TOL:
            keep.append(q)
    p = np.array(keep)
    changed = True
    while changed and len(p) > 2:
        turns = np.abs(signed_turns_deg(p))
        flat = np.flatnonzero(turns < tol_deg)
        changed = len(flat) > 0
        if changed:
            p = np.delete(p, flat[0] + 1, axis=0)
    return p


def flyable_problems(line: FloatArray, kin: Kinematics) -> list[str]:
    """What breaks the turn and leg constraints (empty list: flyable)."""
    p = np.asarray(line, dtype=float)
    legs = np.hypot(*np.diff(p, axis=0).T)
    if len(p) < 2 or np.any(legs <= _TOL):
        return ["zero-length leg"]
    if len(p) == 2:
        return []
    turns = np.abs(signed_turns_deg(p))
    bad = []
    if np.any(turns > kin.max_turn_deg + 1e-6):
        bad.append(f"turn of {turns.max():.1f} deg exceeds {kin.max_turn_deg} deg")
    tan = kin.turn_radius_m * np.tan(np.radians(np.minimum(turns, 179.0)) / 2.0)
    if legs[0] < tan[0] - _TOL or legs[-1] < tan[-1] - _TOL:
        bad.append("first or last leg too short for its turn arc")
    if len(legs) > 2 and legs[1:-1].min() < kin.min_leg_m - _TOL:
        bad.append(f"interior leg of {legs[1:-1].min():.0f} m is shorter than d_s {kin.min_leg_m:.0f} m")
    return bad


def dogleg(start_xy: FloatArray, lateral_m: float, kin: Kinematics, max_deg: float = 180.0) -> FloatArray:
    """Turn vertices (0 or 2 points) moving a UAV heading +x sideways by lateral_m onto a lane.

    The turns are at most min(beta_max, max_deg).
    """
    dy = float(lateral_m)
    if abs(dy) < _TOL:
        return np.zeros((0, 2))
    ds = kin.min_leg_m
    cap = math.radians(min(kin.max_turn_deg, max_deg))
    theta = min(cap, math.asin(min(1.0, abs(dy) / ds)) if ds > 0 else math.pi / 2)
    theta = max(theta, 1e-9)
    lead = kin.turn_radius_m * math.tan(theta / 2.0)
    w1 = np.asarray(start_xy, dtype=float) + np.array([lead, 0.0])
    w2 = w1 + np.array([abs(dy) / math.tan(theta) if theta < math.pi / 2 - 1e-12 else 0.0, dy])
    return np.array([w1, w2])


def aligning_dogleg(start_xy: FloatArray, lateral_m: float, off_deg: float, kin: Kinematics) -> FloatArray:
    """Turn vertices (2 points) taking a UAV heading off_deg off +x (compass sense: + = right of
    travel) onto +x, lateral_m to its left (- = right).

    Its first leg runs along its own heading just long enough for the arc of the first turn,
    which takes it onto a diagonal theta (|theta - heading| <= beta_max, |theta| <= beta_max);
    the diagonal is d_s long (longer only when theta = beta_max cannot cover lateral_m) and the
    second turn puts it on +x. With off_deg = 0 this is `dogleg`.
    """
    a = -math.radians(off_deg)  # counter-clockwise angle of the start heading from +x
    beta = math.radians(kin.max_turn_deg)
    radius, ds, dy = kin.turn_radius_m, kin.min_leg_m, float(lateral_m)
    lo, hi = max(-beta, a - beta), min(beta, a + beta)

    def lead(t: float) -> float:
        return radius * math.tan(abs(t - a) / 2.0)

    def miss(t: float) -> float:  # lateral reached with a d_s diagonal, minus the wanted one
        return lead(t) * math.sin(a) + ds * math.sin(t) - dy

    if miss(hi) < 0.0:
        theta = hi  # too far for a d_s diagonal: steepest diagonal, made longer
    elif miss(lo) > 0.0:
        theta = lo
    else:
        left, right = lo, hi
        for _ in range(100):
            mid = 0.5 * (left + right)
            left, right = (mid, right) if miss(mid) < 0.0 else (left, mid)
        theta = 0.5 * (left + right)
    first = lead(theta)
    diag = (dy - first * math.sin(a)) / math.sin(theta) if abs(math.sin(theta)) > 1e-9 else ds
    w1 = np.asarray(start_xy, dtype=float) + first * np.array([math.cos(a), math.sin(a)])
    w2 = w1 + max(diag, 0.0) * np.array([math.cos(theta), math.sin(theta)])
    w2[1] = float(start_xy[1]) + dy  # exact, whatever the rounding of the diagonal
    return np.array([w1, w2])
