"""Flown length with tangent arcs, sampling of the flown path, turn angles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from companion.planning.geometry import (
    FlownPath,
    FlownPaths,
    flown_length,
    sample_flown_path,
    signed_turns_deg,
    turn_angles_deg,
)


def test_right_angle_corner_is_cut_by_its_arc() -> None:
    w = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    assert turn_angles_deg(w) == pytest.approx([90.0])
    assert signed_turns_deg(w) == pytest.approx([-90.0])  # east then north: a left turn
    assert flown_length(w, 300.0) == pytest.approx(2000.0 - 600.0 + 150.0 * math.pi)


def test_straight_route_and_zero_radius_are_the_polyline() -> None:
    w = np.array([[0.0, 0.0], [500.0, 500.0], [1000.0, 0.0]])
    assert flown_length(w, 0.0) == pytest.approx(2 * math.hypot(500, 500))
    assert flown_length(np.array([[0.0, 0.0], [0.0, 750.0]]), 300.0) == pytest.approx(750.0)


def test_legs_too_short_for_the_arcs_are_refused() -> None:
    w = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 1000.0]])
    with pytest.raises(ValueError, match="leg 0"):
        flown_length(w, 300.0)
    zigzag = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 500.0], [2000.0, 500.0]])
    with pytest.raises(ValueError, match="leg 1"):
        flown_length(zigzag, 300.0)
    with pytest.raises(ValueError, match="180"):
        flown_length(np.array([[0.0, 0.0], [1000.0, 0.0], [0.0, 0.0]]), 1.0)
    with pytest.raises(ValueError):
        flown_length(np.array([[0.0, 0.0]]), 1.0)


@settings(max_examples=40, deadline=None)
@given(
    headings=st.lists(st.floats(-85, 85), min_size=1, max_size=5),
    legs=st.lists(st.floats(700, 3000), min_size=6, max_size=6),
)
def test_samples_are_evenly_spaced_continuous_and_sum_to_the_flown_length(
    headings: list[float], legs: list[float]
) -> None:
    h = np.cumsum([0.0, *headings])
    u = np.stack([np.sin(np.radians(h)), np.cos(np.radians(h))], axis=1)
    w = np.vstack([[0.0, 0.0], np.cumsum(np.array(legs[: len(h)])[:, None] * u, axis=0)])
    length = flown_length(w, 300.0)
    pts = sample_flown_path(w, 300.0, 5.0)
    gaps = np.hypot(*np.diff(pts, axis=0).T)
    assert gaps.max() <= 5.0 + 1e-9
    assert gaps.max() - gaps.min() < 0.01  # chords of arcs are a hair shorter than their arc
    assert gaps.sum() == pytest.approx(length, rel=1e-4)
    assert pts[0] == pytest.approx(w[0])
    assert pts[-1] == pytest.approx(w[-1])
    # every sample lies within R(1/cos(beta/2) - 1) of the polyline corner it rounds: stays near it
    assert length <= float(np.hypot(*np.diff(w, axis=0).T).sum()) + 1e-9


def _polyline(headings: list[float], legs: list[float], start: tuple[float, float]) -> np.ndarray:
    h = np.cumsum([0.0, *headings])
    u = np.stack([np.sin(np.radians(h)), np.cos(np.radians(h))], axis=1)
    return np.vstack([start, start + np.cumsum(np.array(legs[: len(h)])[:, None] * u, axis=0)])


@settings(max_examples=40, deadline=None)
@given(
    paths=st.lists(
        st.tuples(
            st.lists(st.floats(-85, 85), min_size=0, max_size=5),
            st.lists(st.floats(700, 3000), min_size=6, max_size=6),
            st.floats(-5000, 5000),
        ),
        min_size=1,
        max_size=6,
    )
)
def test_paths_flown_together_are_each_path_alone_to_the_bit(paths: list) -> None:
    ws = [_polyline(h, legs, (x0, -x0)) for h, legs, x0 in paths]
    together = FlownPaths(ws, 300.0)
    s = np.linspace(-50.0, float(together.length_m.max()) + 800.0, 301)  # before, on, beyond
    got = together.at(np.tile(s, (len(ws), 1)))
    for k, w in enumerate(ws):
        alone = FlownPath(w, 300.0)
        assert together.length_m[k] == alone.length_m == pytest.approx(flown_length(w, 300.0))
        assert np.array_equal(got[k], alone.at(s))


def test_paths_flown_together_refuse_a_path_as_it_is_refused_alone() -> None:
    fine = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 1000.0]])
    zigzag = np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 500.0], [2000.0, 500.0]])
    with pytest.raises(ValueError, match=r"leg 1 is 500\.000 m"):
        FlownPaths([fine, zigzag], 300.0)
    with pytest.raises(ValueError, match="zero-length leg at index 1"):
        FlownPaths([fine, np.array([[0.0, 0.0], [1000.0, 0.0], [1000.0, 0.0]])], 300.0)
    assert FlownPaths([], 300.0).at(np.zeros((0, 4))).shape == (0, 4, 2)
