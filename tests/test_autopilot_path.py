"""Corner geometry (tangent arcs) and the lateral guidance laws, as pure functions."""

from __future__ import annotations

import itertools
import math

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from vehicle.autopilot import lateral
from vehicle.autopilot.path import make_corner
from vehicle.autopilot.track import Segment, ideal_route, nearest, route_length_m

pt = st.floats(min_value=-5000.0, max_value=5000.0, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(px=pt, py=pt, wx=pt, wy=pt, nx=pt, ny=pt, radius=st.floats(50.0, 800.0))
def test_corner_arc_is_tangent_to_both_legs(px, py, wx, wy, nx, ny, radius) -> None:
    assume(math.hypot(wx - px, wy - py) > 10.0 and math.hypot(nx - wx, ny - wy) > 10.0)
    c = make_corner(px, py, wx, wy, nx, ny, radius)
    if c is None:
        return
    assert c.radius_m <= radius + 1e-6
    for tx, ty in ((c.t1x_m, c.t1y_m), (c.t2x_m, c.t2y_m)):
        assert math.hypot(tx - c.cx_m, ty - c.cy_m) == pytest.approx(c.radius_m, rel=1e-6, abs=1e-6)
    # radius at T1 is perpendicular to the inbound leg, at T2 to the outbound leg
    u1 = ((wx - px), (wy - py))
    u2 = ((nx - wx), (ny - wy))
    dot1 = (c.t1x_m - c.cx_m) * u1[0] + (c.t1y_m - c.cy_m) * u1[1]
    dot2 = (c.t2x_m - c.cx_m) * u2[0] + (c.t2y_m - c.cy_m) * u2[1]
    assert abs(dot1) <= 1e-6 * c.radius_m * math.hypot(*u1) + 1e-6
    assert abs(dot2) <= 1e-6 * c.radius_m * math.hypot(*u2) + 1e-6
    assert c.progress_rad(c.t2x_m, c.t2y_m) == pytest.approx(c.sweep_rad, abs=1e-6)


def test_right_angle_corner_numbers() -> None:
    c = make_corner(0.0, 0.0, 1000.0, 0.0, 1000.0, -1000.0, 300.0)  # east then south: right turn
    assert c is not None and c.clockwise
    assert c.tangent_m == pytest.approx(300.0)
    assert (c.cx_m, c.cy_m) == pytest.approx((700.0, -300.0))
    assert c.length_m == pytest.approx(300.0 * math.pi / 2)
    assert make_corner(0.0, 0.0, 1000.0, 0.0, 2000.0, 1.0, 300.0) is None  # straight on


def test_route_length_counts_arcs_not_corners() -> None:
    pts = [(0.0, 0.0), (1000.0, 0.0), (1000.0, 1000.0)]
    route = ideal_route(pts, 300.0)
    assert route_length_m(route) == pytest.approx(2000.0 - 600.0 + 300.0 * math.pi / 2)
    idx, dist = nearest(
        route, 1000.0 - 300.0 + 300.0 * math.sin(math.pi / 4), 300.0 - 300.0 * math.cos(math.pi / 4)
    )
    assert idx == 1 and dist == pytest.approx(0.0, abs=1e-9)


def test_l1_turns_toward_the_line_and_flies_along_it() -> None:
    # line along +x through the origin; aircraft 50 m left (north) flying east: turn right
    accel, xtrack = lateral.line(0.0, 50.0, 30.0, 0.0, 0.0, 0.0, 1.0, 0.0, 17.0, 0.75)
    assert xtrack == pytest.approx(50.0) and accel > 0.0
    accel, xtrack = lateral.line(0.0, 0.0, 30.0, 0.0, 0.0, 0.0, 1.0, 0.0, 17.0, 0.75)
    assert accel == pytest.approx(0.0) and xtrack == 0.0


def test_circle_on_track_asks_exactly_the_centripetal_acceleration() -> None:
    # on a 300 m clockwise circle around the origin, at its west point flying north
    accel, err = lateral.circle(-300.0, 0.0, 0.0, 30.0, 0.0, 0.0, 300.0, True, 17.0, 0.75)
    assert err == pytest.approx(0.0) and accel == pytest.approx(900.0 / 300.0)
    accel, _ = lateral.circle(300.0, 0.0, 0.0, 30.0, 0.0, 0.0, 300.0, False, 17.0, 0.75)
    assert accel == pytest.approx(-3.0)


def test_far_circle_is_approached_not_orbited() -> None:
    """2 km out, flying straight at the centre: capture keeps the wings nearly level."""
    accel, err = lateral.circle(2000.0, 0.0, -30.0, 0.0, 0.0, 0.0, 300.0, True, 17.0, 0.75)
    assert err == pytest.approx(1700.0) and abs(accel) < 0.5


def test_bank_is_limited() -> None:
    assert lateral.bank_for_accel_rad(100.0, math.radians(30.0)) == pytest.approx(math.radians(30.0))
    assert lateral.bank_for_accel_rad(9.80665, math.radians(60.0)) == pytest.approx(math.radians(45.0))


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(st.tuples(pt, pt), min_size=3, max_size=7, unique=True),
    radius=st.floats(50.0, 800.0),
)
def test_ideal_route_pieces_never_overlap(pts, radius) -> None:
    """Arcs sharing a leg never overlap: each leg's straight piece runs forward along it."""
    assume(all(math.hypot(b[0] - a[0], b[1] - a[1]) > 1.0 for a, b in itertools.pairwise(pts)))
    segments = [el for el in ideal_route(pts, radius) if isinstance(el, Segment)]
    assert len(segments) == len(pts) - 1
    for seg, p, q in zip(segments, pts, pts[1:], strict=False):
        ux, uy = q[0] - p[0], q[1] - p[1]
        assert (seg.bx_m - seg.ax_m) * ux + (seg.by_m - seg.ay_m) * uy >= -1e-6 * (ux * ux + uy * uy)
