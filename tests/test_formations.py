"""Slot geometry of every shape (docs/architecture.md), rotation into the plane, formation error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.planning.formations import FormationSpec, formation_error, slot_offsets, slot_positions


def test_v_apex_leads_and_ranks_alternate_right_left() -> None:
    off = slot_offsets(FormationSpec("v", spacing_m=100, half_angle_deg=45), 5)
    assert off == pytest.approx(np.array([[0, 0], [-100, 100], [-100, -100], [-200, 200], [-200, -200]]))
    inv = slot_offsets(FormationSpec("inverted_v", spacing_m=100, half_angle_deg=30), 3)
    t = math.tan(math.radians(30))
    assert inv == pytest.approx(np.array([[0, 0], [100, 100 * t], [100, -100 * t]]))


def test_lines_and_echelons() -> None:
    assert slot_offsets(FormationSpec("line_abreast", spacing_m=50), 4)[:, 1] == pytest.approx(
        [-75, -25, 25, 75]
    )
    assert slot_offsets(FormationSpec("column", spacing_m=80), 3)[:, 0] == pytest.approx([0, -80, -160])
    right = slot_offsets(FormationSpec("echelon_right", spacing_m=100, half_angle_deg=45), 3)
    left = slot_offsets(FormationSpec("echelon_left", spacing_m=100, half_angle_deg=45), 3)
    assert right[:, 1] == pytest.approx([0, 100, 200])
    assert left[:, 1] == pytest.approx([0, -100, -200])
    custom = FormationSpec("custom", offsets=((0, 0), (-10, 5)))
    assert slot_offsets(custom, 2) == pytest.approx(np.array([[0, 0], [-10, 5]]))
    with pytest.raises(ValueError, match="2 offsets for 3"):
        slot_offsets(custom, 3)


def test_bad_specs_are_refused() -> None:
    with pytest.raises(ValueError, match="unknown formation shape"):
        FormationSpec("w")
    with pytest.raises(ValueError, match="spacing_m"):
        FormationSpec("v", spacing_m=0)
    with pytest.raises(ValueError, match="offsets"):
        FormationSpec("custom")


def test_heading_rotates_along_to_the_direction_of_flight_and_lateral_to_its_right() -> None:
    spec = FormationSpec("v", spacing_m=100, half_angle_deg=45)
    east = slot_positions(spec, 2, np.array([1000.0, 0.0]), 90.0)
    assert east[1] == pytest.approx([900.0, -100.0])  # behind (west) and right (south)
    north = slot_positions(spec, 2, np.array([0.0, 0.0]), 0.0)
    assert north[1] == pytest.approx([100.0, -100.0])  # right of north is east


def test_formation_error_ignores_translation_only() -> None:
    spec = FormationSpec("v")
    rel = slot_positions(spec, 6, np.zeros(2), 90.0)
    assert formation_error(rel + np.array([500.0, -20.0]), rel).max() == pytest.approx(0.0, abs=1e-9)
    bent = rel.copy()
    bent[2] += [0.0, 12.0]
    err = formation_error(bent, rel)
    assert err[2] == pytest.approx(10.0)
    assert err.max() == pytest.approx(10.0)
