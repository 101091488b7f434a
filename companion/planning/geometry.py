"""Flown geometry of waypoint routes: every interior corner is flown as the tangent arc of radius R.

A corner of turn angle beta cuts the polyline by the two tangent lengths t = R tan(beta/2) and
replaces them by the arc R*beta, so the flown length is the polyline length minus, per corner,
2 R tan(beta/2) - R beta. A leg must be long enough to hold the tangent lengths of both its
corners, otherwise the corner arcs overlap and the route cannot be flown as drawn.

Frames: x east, y north, metres; compass headings in degrees, unit vector (sin h, cos h).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from itertools import accumulate, pairwise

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
    _check_shape(w)
    if not np.all(np.isfinite(w)):
        raise ValueError("waypoints must be finite")
    vec = np.diff(w, axis=0)
    length = np.hypot(vec[:, 0], vec[:, 1])
    _check_nonzero(length)
    return vec, length


def _check_shape(w: FloatArray) -> None:
    if w.ndim != 2 or w.shape[1] != 2 or w.shape[0] < 2:
        raise ValueError(f"waypoints must be a (k >= 2, 2) array, got shape {w.shape}")


def _check_nonzero(length: FloatArray) -> None:
    if np.any(length <= _TOL_M):
        raise ValueError(f"zero-length leg at index {int(np.argmin(length))}")


def signed_turns_deg(waypoints: FloatArray) -> FloatArray:
    """Signed turn angle at each interior waypoint, degrees; positive = right (clockwise) turn."""
    vec, _ = _legs(waypoints)
    return _signed_turns(vec)


def _signed_turns(vec: FloatArray) -> FloatArray:
    """signed_turns_deg from the legs' vectors (a flown path has them already)."""
    return _turns_between(vec[:-1], vec[1:])


def _turns_between(a: FloatArray, b: FloatArray) -> FloatArray:
    """Signed turn (degrees, + = right) from each leg vector of `a` onto the same row of `b`."""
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
    _check_need(length, need, turn_radius_m)


def _check_need(length: FloatArray, need: FloatArray, turn_radius_m: float) -> None:
    """ValueError naming the first leg shorter than the tangents its corners `need`."""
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


class FlownPaths:
    """Several flown paths as one table of pieces (straight pieces and arcs in flying order, path
    after path), evaluated together: separation samples every route at every time, and numpy
    calls per route on its few pieces cost more than their arithmetic (docs/performance.md).
    Each position is the same arithmetic on the same numbers as for the path alone."""

    def __init__(self, waypoints: Sequence[FloatArray], turn_radius_m: float) -> None:
        ws = [np.asarray(w, dtype=float) for w in waypoints]
        for w in ws:
            _check_shape(w)
        count = [len(w) - 1 for w in ws]
        leg0 = np.concatenate([[0], np.cumsum(count)]).astype(int)  # each path's first leg
        path_of_leg = np.repeat(np.arange(len(ws)), count)
        w_all = np.concatenate(ws) if ws else np.zeros((0, 2))
        if not np.all(np.isfinite(w_all)):
            raise ValueError("waypoints must be finite")
        row = np.arange(leg0[-1]) + path_of_leg  # where each leg starts among all the waypoints
        w_start = w_all[row]
        vec = w_all[row + 1] - w_start
        length = np.hypot(vec[:, 0], vec[:, 1])
        if np.any(length <= _TOL_M):  # the first such path's error, as for that path alone
            for a, e in pairwise(leg0.tolist()):
                _check_nonzero(length[a:e])
        corner = np.ones(leg0[-1], dtype=bool)
        corner[leg0[1:] - 1] = False  # a path's last leg ends at no corner
        ca = np.flatnonzero(corner)  # legs that end in a corner
        turns = _turns_between(vec[ca], vec[ca + 1])
        t = _corner_tangents(turns, turn_radius_m)
        need = np.zeros_like(length)
        need[ca] += t
        need[ca + 1] += t
        if np.any(length + _FLY_TOL_M < need):
            for a, e in pairwise(leg0.tolist()):
                _check_need(length[a:e], need[a:e], turn_radius_m)
        u = vec / length[:, None]
        t_in, t_out = np.zeros_like(length), np.zeros_like(length)  # tangent cut at each leg's start, end
        t_in[ca + 1] = t
        t_out[ca] = t
        # pieces in flying order: leg 0, arc 0, leg 1, ..., the last leg; a path's legs at even
        # places from its first piece, its arcs at odd ones
        legs = 2 * np.arange(leg0[-1]) - path_of_leg
        arcs = legs[ca] + 1
        pieces = 2 * leg0[-1] - len(ws)
        kind, sign, lengths = np.zeros(pieces, dtype=int), np.zeros(pieces), np.zeros(pieces)
        p0, d, centre = np.zeros((pieces, 2)), np.zeros((pieces, 2)), np.zeros((pieces, 2))
        p0[legs] = w_start + t_in[:, None] * u
        d[legs] = u
        lengths[legs] = np.maximum(length - t_in - t_out, 0.0)
        left = turns < 0
        ua = u[ca]
        normal = np.where(
            left[:, None], np.stack([-ua[:, 1], ua[:, 0]], 1), np.stack([ua[:, 1], -ua[:, 0]], 1)
        )
        b = w_start[ca + 1] - t[:, None] * ua
        kind[arcs] = 1
        p0[arcs] = b
        centre[arcs] = b + turn_radius_m * normal
        sign[arcs] = np.where(left, 1.0, -1.0)
        lengths[arcs] = [turn_radius_m * math.radians(abs(x)) for x in turns.tolist()]
        first_piece = legs[leg0[:-1]].tolist()
        end_piece = (legs[leg0[1:] - 1] + 1).tolist()  # one past each path's last piece
        self._bounds = list(zip(first_piece, end_piece, strict=True))
        self._first_piece = np.array(first_piece, dtype=np.intp)[:, None]
        self._end_piece = np.array(end_piece, dtype=np.intp)[:, None]
        self.radius_m = float(turn_radius_m)
        self._kind = kind
        # where each piece starts along its path (the running sum, as np.cumsum adds: in order),
        # and each path's length (summed path by path)
        piece_m = lengths.tolist()
        self._start = np.array(
            [x for a, e in self._bounds for x in accumulate(piece_m[a : e - 1], initial=0.0)]
        )
        self._p0 = p0
        self._d = d
        self._c = centre
        self._sign = sign
        self.length_m = np.array([float(lengths[a:e].sum()) for a, e in self._bounds])
        self.end_xy = np.array([w[-1] for w in ws]).reshape(-1, 2)
        self.end_dir = u[leg0[1:] - 1]

    def at(self, s_m: FloatArray) -> FloatArray:
        """Positions (paths x m x 2) at arc lengths s_m (paths x m: a row per path); beyond a
        path's end, straight on along its last leg. Gathers with `np.take` and sums in place: at
        hundreds of routes the fresh temporaries, not the arithmetic, cost the time."""
        s = np.asarray(s_m, dtype=float)
        # each sample's piece, searched among its own path's pieces; then every sample at once
        on_piece = np.empty(s.shape, dtype=np.intp)
        for p, (a, e) in enumerate(self._bounds):
            on_piece[p] = np.searchsorted(self._start[a:e], s[p], side="right")
        on_piece += self._first_piece - 1
        np.clip(on_piece, self._first_piece, self._end_piece - 1, out=on_piece)
        flat, idx = s.ravel(), on_piece.ravel()
        ds = np.clip(flat - np.take(self._start, idx), 0.0, None)
        out = np.take(self._p0, idx, axis=0)
        step = np.take(self._d, idx, axis=0)
        step *= ds[:, None]
        out += step
        arc = np.flatnonzero(np.take(self._kind, idx) == 1)  # most samples are on legs: rotate only the rest
        if len(arc):
            piece, da = idx[arc], ds[arc]
            centre = np.take(self._c, piece, axis=0)
            radial = np.take(self._p0, piece, axis=0) - centre
            ang = np.take(self._sign, piece) * da / max(self.radius_m, 1e-12)
            cos, sin = np.cos(ang), np.sin(ang)
            rot = np.stack(
                [cos * radial[:, 0] - sin * radial[:, 1], sin * radial[:, 0] + cos * radial[:, 1]], axis=1
            )
            out[arc] = centre + rot
        beyond = np.flatnonzero(s > self.length_m[:, None])
        if len(beyond):
            path = beyond // max(s.shape[1], 1)
            on = (flat[beyond] - self.length_m[path])[:, None]
            out[beyond] = self.end_xy[path] + on * self.end_dir[path]
        return out.reshape(*s.shape, 2)


class FlownPath:
    """The flown path as straight pieces and arcs, evaluable at any arc length (vectorised)."""

    def __init__(self, waypoints: FloatArray, turn_radius_m: float) -> None:
        self._paths = FlownPaths([waypoints], turn_radius_m)
        self.radius_m = self._paths.radius_m
        self.length_m = float(self._paths.length_m[0])
        self.end_xy = self._paths.end_xy[0]
        self.end_dir = self._paths.end_dir[0]

    def at(self, s_m: FloatArray) -> FloatArray:
        """Positions (m x 2) at arc lengths s_m; beyond the end, straight on along the last leg."""
        out: FloatArray = self._paths.at(np.atleast_1d(np.asarray(s_m, dtype=float))[None, :])[0]
        return out


def sample_flown_path(waypoints: FloatArray, turn_radius_m: float, step_m: float) -> FloatArray:
    """Points (k x 2) along the flown path (arcs included), evenly spaced in arc length <= step_m."""
    if step_m <= 0:
        raise ValueError("step_m must be > 0")
    path = FlownPath(waypoints, turn_radius_m)
    count = max(2, math.ceil(path.length_m / step_m) + 1)
    return path.at(np.linspace(0.0, path.length_m, count))
