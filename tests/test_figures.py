"""station.figures: one instant's formation error and closest pair, as the map plots them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.net.commands import Formation
from station.figures import formation_error, instant_figures
from station.separation import SeparationMonitor

COLUMN = Formation(shape="column", spacing_m=100.0)


def test_a_column_flown_exactly_has_no_error_and_its_neighbours_are_the_closest_pair() -> None:
    ids = [1, 2, 3]
    positions = np.array([[0.0, 0.0, 300.0], [0.0, -100.0, 300.0], [0.0, -200.0, 330.0]])
    north = np.array([[0.0, 30.0]] * 3)
    pairs = SeparationMonitor(50.0, 30.0).observe(0.0, ids, positions)
    figures = instant_figures(ids, positions, north, COLUMN, pairs, 50.0, 30.0)
    assert figures.formation_error_max_m == pytest.approx(0.0, abs=1e-9)
    assert figures.closest_pair == (1, 2) and figures.horizontal_m == pytest.approx(100.0)
    assert figures.ratio == pytest.approx(2.0)  # 100 m against 50 m, level
    shifted = positions + np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # one 3 m out of line
    error = formation_error(shifted[:, :2], north, COLUMN)
    assert error is not None and error.max() == pytest.approx(2.0, abs=1e-9)  # the fit shares it out
    report = instant_figures(ids, shifted, north, COLUMN, None, 50.0, 30.0).report()
    assert report["closest_pair"] is None and report["formation_error_rms_m"] == pytest.approx(math.sqrt(2.0))


def test_nothing_to_measure_is_none() -> None:
    assert formation_error(np.zeros((0, 2)), np.zeros((0, 2)), COLUMN) is None
    assert formation_error(np.zeros((2, 2)), np.ones((2, 2)), None) is None
    custom = Formation(shape="custom", offsets=[(0.0, 0.0)])
    assert formation_error(np.zeros((2, 2)), np.ones((2, 2)), custom) is None  # one slot, two aircraft
    figures = instant_figures([4], np.zeros((1, 3)), np.ones((1, 2)), None, None, 50.0, 30.0)
    assert figures.report() == dict.fromkeys(figures.report())
