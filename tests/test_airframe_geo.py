"""vehicle.geo: the local east/north projection against pymap3d's geodesic, and its inverse."""

from __future__ import annotations

import math

import pymap3d.vincenty as vincenty
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from vehicle.geo import LocalFrame

coord = st.floats(min_value=-20_000.0, max_value=20_000.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(lat0=st.floats(-70.0, 70.0), lon0=st.floats(-179.0, 179.0), x=coord, y=coord)
def test_round_trip_is_exact(lat0: float, lon0: float, x: float, y: float) -> None:
    frame = LocalFrame(lat0, lon0)
    lat, lon = frame.to_geodetic(x, y)
    x2, y2 = frame.to_local(lat, lon)
    assert x2 == pytest.approx(x, abs=1e-6) and y2 == pytest.approx(y, abs=1e-6)


@settings(max_examples=40, deadline=None)
@given(lat0=st.floats(-70.0, 70.0), x=coord, y=coord)
def test_distance_from_home_matches_the_geodesic_within_half_a_metre(lat0: float, x: float, y: float) -> None:
    frame = LocalFrame(lat0, 8.0)
    lat, lon = frame.to_geodetic(x, y)
    dist, _az = vincenty.vdist(lat0, 8.0, lat, lon)
    assert math.hypot(x, y) == pytest.approx(float(dist), abs=0.5)


def test_axes_point_east_and_north() -> None:
    frame = LocalFrame(47.0, 8.0)
    x, y = frame.to_local(47.0, 8.01)
    assert x > 700.0 and abs(y) < 1e-6
    x, y = frame.to_local(47.01, 8.0)
    assert y > 1100.0 and abs(x) < 1e-6


def test_bad_home_is_refused() -> None:
    with pytest.raises(ValueError, match="latitude"):
        LocalFrame(95.0, 8.0)
