"""Split the swarm into sub-formations by channel capacity (paper eq. 16, Alg. 3 steps 4-9).

Options are ordered across the direction of travel: fly around on the low side, then the
channels by entry position, then fly around on the high side (unlimited capacity). UAVs are
taken in the same lateral order and each option gets a contiguous block no larger than its
capacity, so the approach paths never cross. Among such splits we take the one of least
lateral travel, sum over UAVs of |y_uav - y_option| + |y_option - y_ref| (out to the option and
back to the formation), by dynamic programming with a sliding-window minimum: O(options N^2)
numpy work. The blocks always sum to the swarm size; the excess over the channels flies round.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from companion.planning.types import FloatArray


@dataclass(frozen=True, slots=True)
class Option:
    """One place a block of UAVs can go: lateral position range (lo, hi) m and capacity."""

    lo_m: float
    hi_m: float
    capacity: int  # < 0: unlimited


def split_by_capacity(lateral_m: FloatArray, options: list[Option], ref_m: float) -> list[list[int]]:
    """Members (indices into lateral_m) of each option, contiguous in lateral order.

    Raises ValueError when the options cannot take everyone (give an unlimited one).
    """
    y = np.asarray(lateral_m, dtype=float)
    n = len(y)
    if y.ndim != 1 or not np.all(np.isfinite(y)):
        raise ValueError("lateral_m must be a finite 1-D array")
    caps = [o.capacity if o.capacity >= 0 else n for o in options]
    if sum(caps) < n:
        raise ValueError(f"options carry {sum(caps)} UAVs, fewer than the {n} in the swarm")
    order = np.argsort(y, kind="stable")
    ys = y[order]
    inf = np.inf
    f = np.full(n + 1, inf)
    f[0] = 0.0
    e = np.arange(n + 1)
    s = e[:, None]
    choice: list[FloatArray] = []
    for opt, cap in zip(options, caps, strict=True):
        target = np.clip(ys, opt.lo_m, opt.hi_m)
        cost = np.abs(ys - target) + np.abs(target - ref_m)
        pre = np.concatenate([[0.0], np.cumsum(cost)])
        # total[s, e] = f[s] + pre[e] - pre[s] for s <= e <= s + cap
        ok = (e[None, :] >= s) & (e[None, :] - s <= cap)
        total = np.where(ok, (f - pre)[:, None] + pre[None, :], inf)
        best_s = np.argmin(total, axis=0)
        f = total[best_s, e]
        choice.append(best_s)
    groups: list[list[int]] = [[] for _ in options]
    end = n
    for j in range(len(options) - 1, -1, -1):
        start = int(choice[j][end])
        groups[j] = [int(k) for k in order[start:end]]
        end = start
    return groups
