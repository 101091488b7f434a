"""The spatial index finds every pair the all-pairs comparison finds, so separation is unchanged."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planning import near_pairs
from companion.planning.near_pairs import candidate_pairs, compared_pairs
from companion.planning.separation import positions_over_time, route_separation
from companion.planning.types import Route

V, R, STEP = 30.0, 300.0, 0.5


def _all_pairs(p: np.ndarray, within_m: float) -> tuple[set[tuple[int, int]], float, set[tuple[int, int]]]:
    """Every pair closer than within_m at some sample, the least distance and the pairs at it."""
    n = len(p)
    close, least, at = set(), np.inf, set()
    for i in range(n):
        for j in range(i + 1, n):
            d = np.hypot(*(p[j] - p[i]).T)
            d = d[~np.isnan(d)]
            if len(d) == 0:
                continue
            if d.min() < within_m:
                close.add((i, j))
            if d.min() < least:
                least, at = d.min(), {(i, j)}
            elif d.min() == least:
                at.add((i, j))
    return close, least, at


swarms = st.lists(
    st.tuples(
        st.floats(-2000, 2000), st.floats(-2000, 2000), st.floats(0, 360), st.floats(0, 30)
    ),  # start x, y, heading, start delay
    min_size=2,
    max_size=14,
)


def _routes(swarm: list[tuple[float, float, float, float]]) -> tuple[list[Route], np.ndarray]:
    routes = []
    for x, y, h, _ in swarm:
        u = np.array([np.sin(np.radians(h)), np.cos(np.radians(h))])
        routes.append(Route(np.array([[x, y], [x, y] + 3000.0 * u]), 3000.0))
    return routes, np.array([s[3] for s in swarm])


@settings(max_examples=150, deadline=None)
@given(swarms, st.floats(10, 600))
def test_candidates_hold_every_close_pair_and_the_closest(swarm: list, within_m: float) -> None:
    routes, start = _routes(swarm)
    times = np.arange(0.0, 130.0, STEP)
    p = positions_over_time(routes, R, V, times, start)
    found = {(int(a), int(b)) for a, b in candidate_pairs(p, within_m, V * STEP)}
    close, _, at = _all_pairs(p, within_m)
    assert close <= found
    assert at <= found


@settings(max_examples=60, deadline=None)
@given(swarms)
def test_separation_is_the_all_pairs_figure(swarm: list) -> None:
    routes, start = _routes(swarm)
    sep = route_separation(routes, R, V, 300.0, start)
    end = float(np.max(start + 3000.0 / V)) + 10.0
    times = np.arange(float(start.min()), end + STEP, STEP)
    close, least, at = _all_pairs(positions_over_time(routes, R, V, times, start), 300.0)
    assert sep.conflicts == sorted(close)
    assert sep.min_m == least
    assert sep.pair == (min(at) if at else (0, 1))


def test_far_apart_tracks_are_no_candidates() -> None:
    times = np.arange(0.0, 100.0, STEP)
    east = np.stack([V * times, np.zeros_like(times)], axis=1)
    p = np.stack([east, east + np.array([0.0, 100.0]), east + np.array([0.0, 5000.0])])
    assert candidate_pairs(p, 50.0, V * STEP).tolist() == [[0, 1]]  # 0-1 is the least distance


@settings(max_examples=60, deadline=None)
@given(swarms)
def test_small_swarms_compare_every_pair_and_get_the_index_figures(swarm: list) -> None:
    routes, start = _routes(swarm)
    every = route_separation(routes, R, V, 300.0, start)  # up to ALL_PAIRS_MAX: every pair
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(near_pairs, "ALL_PAIRS_MAX", 0)  # the index however small the swarm
        indexed = route_separation(routes, R, V, 300.0, start)
    assert (every.min_m, every.pair, every.time_s) == (indexed.min_m, indexed.pair, indexed.time_s)
    assert every.conflicts == indexed.conflicts
    assert every.windows == indexed.windows


def test_the_index_takes_over_above_the_all_pairs_limit() -> None:
    times = np.arange(0.0, 60.0, STEP)
    n = 31  # 465 pairs, above ALL_PAIRS_MAX
    p = np.stack([np.stack([V * times, np.full_like(times, 1000.0 * i)], axis=1) for i in range(n)])
    assert len(compared_pairs(p[:30], 50.0, V * STEP)) == 30 * 29 // 2
    assert compared_pairs(p, 50.0, V * STEP).tolist() == candidate_pairs(p, 50.0, V * STEP).tolist()
    assert len(compared_pairs(p, 50.0, V * STEP)) < n * (n - 1) // 2
