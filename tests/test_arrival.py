"""Progress along a planned route (companion.arrival.RouteProgress), as the time-of-arrival loop reads it."""

from __future__ import annotations

import numpy as np
import pytest

from companion.arrival import RouteProgress
from companion.planning.types import Route


def test_a_fix_behind_the_start_of_a_route_that_turns_back_counts_as_not_started() -> None:
    # Leaves south and comes back east through its own start (a route that reverses, as planned
    # from a heading just past perpendicular to the formation). The mission starts a couple of
    # seconds before the planning instant, so the first fix is 60 m behind the start, nearer the
    # last leg than the first sample: it was matched there, 400 m from the end, and the loop flew
    # the whole route at V - 4 m/s and arrived 11 s late.
    w = np.array([[0, 0], [0, -600], [-800, -600], [-800, 600], [-200, 600], [-200, 0], [400, 0]], float)
    prog = RouteProgress(Route(w, 0.0), 300.0)
    assert prog.remaining_m(np.array([3.0, 60.5])) == pytest.approx(prog.length_m, abs=1.0)
    assert prog.remaining_m(np.array([0.0, -150.0])) == pytest.approx(prog.length_m - 150.0, abs=5.0)
    assert prog.remaining_m(np.array([390.0, 0.0])) == pytest.approx(0.0, abs=15.0)
