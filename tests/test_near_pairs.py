"""The spatial index finds every pair the all-pairs comparison finds, so separation is unchanged."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planning.near_pairs import candidate_pairs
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
