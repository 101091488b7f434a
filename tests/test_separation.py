"""Separation along flown routes (start delays, arcs) and altitude layers for conflicts."""

from __future__ import annotations

import numpy as np
import pytest

from companion.planning.separation import altitude_layers, route_separation
from companion.planning.types import Route


def _route(*pts: tuple[float, float]) -> Route:
    w = np.array(pts, dtype=float)
    return Route(w, float(np.hypot(*np.diff(w, axis=0).T).sum()))


def test_parallel_routes_keep_their_spacing() -> None:
    a, b = _route((0, 0), (3000, 0)), _route((0, 120), (3000, 120))
    sep = route_separation([a, b], 300.0, 30.0, 50.0)
    assert sep.min_m == pytest.approx(120.0)
    assert sep.conflicts == []


def test_crossing_at_the_same_time_is_a_conflict_and_a_delay_removes_it() -> None:
    a, b = _route((0, 0), (3000, 0)), _route((1500, -1500), (1500, 1500))
    sep = route_separation([a, b], 300.0, 30.0, 50.0)
    assert sep.min_m < 1.0
    assert sep.pair == (0, 1)
    assert sep.time_s == pytest.approx(50.0, abs=0.5)
    assert sep.conflicts == [(0, 1)]
    # the first and last sample (0.5 s apart) closer than 50 m: 30 * sqrt(2) |t - 50| < 50
    assert sep.windows[(0, 1)] == (49.0, 51.0)
    later = route_separation([a, b], 300.0, 30.0, 50.0, start_s=[0.0, 20.0])
    assert later.min_m > 400.0  # b is 600 m short of the crossing when a passes


def test_not_yet_launched_uavs_are_not_counted() -> None:
    a = _route((0, 0), (3000, 0))
    sep = route_separation([a, a], 300.0, 30.0, 50.0, start_s=[0.0, 5.0])
    assert sep.min_m == pytest.approx(150.0, abs=1e-6)  # 5 s in trail at 30 m/s


def test_layers_colour_the_conflict_graph() -> None:
    conflicts = [(0, 1), (1, 2), (0, 2), (2, 3)]
    layers = altitude_layers(5, dict.fromkeys(conflicts, (60.0, 70.0))).layers
    assert all(layers[a] != layers[b] for a, b in conflicts)
    assert max(layers) == 2 and layers[4] == 0
    assert altitude_layers(3, {}).layers == [0, 0, 0]
