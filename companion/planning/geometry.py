"""Flown geometry of waypoint routes: every interior corner is flown as the tangent arc of radius R.

A corner of turn angle beta cuts the polyline by the two tangent lengths t = R tan(beta/2) and
replaces them by the arc R*beta, so the flown length is the polyline length minus, per corner,
2 R tan(beta/2) - R beta. A leg must be long enough to hold the tangent lengths of both its
corners, otherwise the corner arcs overlap and the route cannot be flown as drawn.

Frames: x east, y north, metres; compass headings in degrees, unit vector (sin h, cos h).
"""

from __future__ import annotations

import math

import numpy as np

from companion.planning.types import FloatArray

_TOL_M = 1e-6  # shorter legs are zero legs
_FLY_TOL_M = 1e-3  # a leg may miss its corners' tangents by this much (rounded waypoints)


def unit(heading_deg: float | FloatArray) -> FloatArray:
    """Unit vector(s) along compass heading(s): (sin h, cos h)."""
    h = np.radians(np.asarray(heading_deg, dtype=float))
    if h.ndim == 0:  # one heading (most calls): np.stack costs 20 times the arithmetic
        return np.array([np.sin(h), np.cos(h)])
    return np.stack([np.sin(h), np.cos(h)], axis=-1)


def wrap_deg(angle_deg: float | FloatArray) -> FloatArray:
    """Wrap angle(s) to (-180, 180]."""
    a = np.asarray(angle_deg, dtype=float)
    return 180.0 - (180.0 - a) % 360.0


def _legs(waypoints: FloatArray) -> tuple[FloatArray, FloatArray]:
    w = np.asarray(waypoints, dtype=float)
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 2:
        raise ValueError(f"waypoints must be a (k >= 2, 2) array, got shape {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite")
    vec = np.diff(w, axis=0)
    length = np.hypot(vec[:, 0], vec[:, 1])
    if np.any(length <= _TOL_M):
        raise ValueError(f"zero-length leg at index {int(np.argmin(length))}")
    return vec, length


def signed_turns_deg(waypoints: FloatArray) -> FloatArray:
    """Signed turn angle at each interior waypoint, degrees; positive = right (clockwise) turn."""
    vec, _ = _legs(waypoints)
    return _signed_turns(vec)


def _signed_turns(vec: FloatArray) -> FloatArray:
    """signed_turns_deg from the legs' vectors (a flown path has them already)."""
    a, b = vec[:-1], vec[1:]
    cross = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]  # > 0: counter-clockwise (left)
    dot = np.einsum("ij,ij->i", a, b)
    return -np.degrees(np.arctan2(cross, dot))


def turn_angles_deg(waypoints: FloatArray) -> FloatArray:
    """Unsigned turn angle (0..180) at each interior waypoint, degrees; length k - 2."""
    return np.abs(signed_turns_deg(waypoints))


def _corner_tangents(turns_deg: FloatArray, turn_radius_m: float) -> FloatArray:
    beta = np.radians(np.abs(turns_deg))
    if np.any(beta >= math.pi - 1e-9):
        raise ValueError("a corner reverses direction (turn of 180 degrees) and cannot be flown")
    return turn_radius_m * np.tan(beta / 2.0)


def check_flyable(waypoints: FloatArray, turn_radius_m: float) -> None:
    """Raise ValueError naming the first leg too short for the tangent arcs of its corners."""
    vec, length = _legs(waypoints)
    _check_tangents(length, _corner_tangents(_signed_turns(vec), turn_radius_m), turn_radius_m)


def _check_tangents(length: FloatArray, t: FloatArray, turn_radius_m: float) -> None:
    """check_flyable from the legs' lengths and the corners' tangents (a flown path has them)."""
    need = np.zeros_like(length)
    need[:-1] += t
    need[1:] += t
    short = length + _FLY_TOL_M < need
    if np.any(short):
        j = int(np.argmax(short))
        raise ValueError(
            f"leg {j} is {length[j]:.3f} m, shorter than the {need[j]:.3f} m its corner arcs need "
            f"(turn radius {turn_radius_m} m)"
        )


def flown_length(waypoints: FloatArray, turn_radius_m: float) -> float:
    """Length flown along the waypoints with each interior corner cut by its tangent arc, m."""
    if turn_radius_m < 0:
        raise ValueError("turn_radius_m must be >= 0")
    check_flyable(waypoints, turn_radius_m)
    _, length = _legs(waypoints)
    beta = np.radians(turn_angles_deg(waypoints))
    cut = 2.0 * turn_radius_m * np.tan(beta / 2.0) - turn_radius_m * beta
    return float(length.sum() - cut.sum())


class FlownPath:
    """The flown path as straight pieces and arcs, evaluable at any arc length (vectorised)."""

    def __init__(self, waypoints: FloatArray, turn_radius_m: float) -> None:
        w = np.asarray(waypoints, dtype=float)
        vec, length = _legs(w)
        turns = _signed_turns(vec)
        t = _corner_tangents(turns, turn_radius_m)
        _check_tangents(length, t, turn_radius_m)
        u = vec / length[:, None]
        t_in = np.concatenate([[0.0], t])  # tangent cut at the start of each leg
        t_out = np.concatenate([t, [0.0]])  # tangent cut at the end of each leg
        # pieces in flying order: leg 0, arc 0, leg 1, ..., the last leg (legs even, arcs odd)
        legs, arcs = slice(0, None, 2), slice(1, None, 2)
        count = 2 * len(length) - 1
        kind, sign, lengths = np.zeros(count, dtype=int), np.zeros(count), np.zeros(count)
        p0, d, centre = np.zeros((count, 2)), np.zeros((count, 2)), np.zeros((count, 2))
        p0[legs] = w[:-1] + t_in[:, None] * u
        d[legs] = u
        lengths[legs] = np.maximum(length - t_in - t_out, 0.0)
        left = turns < 0
        ua = u[:-1]
        normal = np.where(
            left[:, None], np.stack([-ua[:, 1], ua[:, 0]], 1), np.stack([ua[:, 1], -ua[:, 0]], 1)
        )
        b = w[1:-1] - t[:, None] * ua
        kind[arcs] = 1
        p0[arcs] = b
        centre[arcs] = b + turn_radius_m * normal
        sign[arcs] = np.where(left, 1.0, -1.0)
        lengths[arcs] = [turn_radius_m * math.radians(abs(x)) for x in turns.tolist()]
        self.radius_m = float(turn_radius_m)
        self._kind = kind
        self._len = lengths
        self._start = np.concatenate([[0.0], np.cumsum(self._len)[:-1]])
        self._p0 = p0
        self._d = d
        self._c = centre
        self._sign = sign
        self.length_m = float(self._len.sum())
        self.end_xy = w[-1].copy()
        self.end_dir = u[-1].copy()

    def at(self, s_m: FloatArray) -> FloatArray:
        """Positions (m x 2) at arc lengths s_m; beyond the end, straight on along the last leg."""
        s = np.atleast_1d(np.asarray(s_m, dtype=float))
        idx = np.clip(np.searchsorted(self._start, s, side="right") - 1, 0, len(self._start) - 1)
        ds = np.clip(s - self._start[idx], 0.0, None)
        out = self._p0[idx] + ds[:, None] * self._d[idx]
        arc = np.flatnonzero(self._kind[idx] == 1)  # most samples are on legs: rotate only the rest
        if len(arc):
            piece, da = idx[arc], ds[arc]
            radial = self._p0[piece] - self._c[piece]
            ang = self._sign[piece] * da / max(self.radius_m, 1e-12)
            cos, sin = np.cos(ang), np.sin(ang)
            rot = np.stack(
                [cos * radial[:, 0] - sin * radial[:, 1], sin * radial[:, 0] + cos * radial[:, 1]], axis=1
            )
            out[arc] = self._c[piece] + rot
        beyond = s > self.length_m
        if np.any(beyond):
            out[beyond] = self.end_xy + (s[beyond] - self.length_m)[:, None] * self.end_dir
        return out


def sample_flown_path(waypoints: FloatArray, turn_radius_m: float, step_m: float) -> FloatArray:
    """Points (k x 2) along the flown path (arcs included), evenly spaced in arc length <= step_m."""
    if step_m <= 0:
        raise ValueError("step_m must be > 0")
    path = FlownPath(waypoints, turn_radius_m)
    count = max(2, math.ceil(path.length_m / step_m) + 1)
    return path.at(np.linspace(0.0, path.length_m, count))
