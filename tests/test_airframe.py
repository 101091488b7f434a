"""The uav25 JSBSim model: loads from the package root, trims, flies its envelope."""

from __future__ import annotations

import math

import pytest

from jsbsim_models import AIRCRAFT_DIR, ENGINE_DIR, MODEL_NAME, ROOT, SYSTEMS_DIR
from vehicle.fdm import M_PER_FT, Fdm, FdmError
from vehicle.properties import Prop, PropertyNodes


def test_model_files_live_under_the_package_root() -> None:
    assert (AIRCRAFT_DIR / MODEL_NAME / f"{MODEL_NAME}.xml").is_file()
    assert (ENGINE_DIR / "em3kw.xml").is_file() and (ENGINE_DIR / "prop20x10.xml").is_file()
    assert (SYSTEMS_DIR / "uav25-inner-loops.xml").is_file()
    assert ROOT.is_absolute()


def test_loads_from_any_working_directory(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    fdm = Fdm()
    trim = fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
    assert trim.airspeed_mps == pytest.approx(30.0, abs=0.05)


def test_trim_at_cruise_converges_to_sane_values() -> None:
    trim = Fdm().start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
    assert 0.0 < trim.alpha_deg < 4.0  # CL 0.34 on a cambered wing: about 1 deg
    assert abs(trim.elevator_rad) < math.radians(3.0)
    assert 0.15 < trim.throttle < 0.5
    assert trim.pitch_deg == pytest.approx(trim.alpha_deg, abs=0.05)  # level: gamma = 0


def test_trim_holds_level_flight_open_loop() -> None:
    """Trimmed and left alone for 5 s, the airframe neither climbs, dives nor slows."""
    fdm = Fdm()
    fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
    n = fdm.nodes
    for _ in range(500):
        fdm.run()
    assert n.get(Prop.ALT_MSL_FT) * M_PER_FT == pytest.approx(300.0, abs=2.0)
    assert n.get(Prop.VT_FPS) * M_PER_FT == pytest.approx(30.0, abs=0.5)


def test_slow_flight_trims_well_below_stall_alpha() -> None:
    """Stall is 'well below 20 m/s': 18 m/s still trims 4 deg below the 13 deg stall angle."""
    trim = Fdm().start(47.0, 8.0, 300.0, 0.0, 90.0, 18.0)
    assert trim.alpha_deg < 9.0
    assert trim.throttle < 0.9


def test_trim_refuses_speeds_outside_the_envelope() -> None:
    with pytest.raises(FdmError, match="cannot trim"):
        Fdm().start(47.0, 8.0, 300.0, 0.0, 90.0, 80.0)


def test_thirty_degree_bank_at_cruise_holds_altitude_without_stall() -> None:
    """Inner loops only: bank 30 deg at 30 m/s, the pitch loop holds the nose; alpha stays low."""
    fdm = Fdm()
    trim = fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 30.0)
    n = fdm.nodes
    n.set(Prop.AP_ATTITUDE_HOLD, 1.0)
    n.set(Prop.AP_ROLL_CMD_RAD, math.radians(30.0))
    n.set(Prop.AP_PITCH_CMD_RAD, math.radians(trim.pitch_deg + 2.0))
    n.set(Prop.THROTTLE_CMD, 0.45)
    max_alpha = 0.0
    for _ in range(2000):
        fdm.run()
        max_alpha = max(max_alpha, n.get(Prop.ALPHA_DEG))
    assert math.degrees(n.get(Prop.PHI_RAD)) == pytest.approx(30.0, abs=1.5)
    assert max_alpha < 8.0
    assert n.get(Prop.VT_FPS) * M_PER_FT > 22.0


def test_property_catalog_resolves_every_name() -> None:
    fdm = Fdm()
    nodes = PropertyNodes(fdm.exec)
    for prop in Prop:
        assert nodes.node(prop) is not None


def test_missing_property_is_a_clear_error() -> None:
    fdm = Fdm()
    with pytest.raises(KeyError, match="does not exist"):
        PropertyNodes(fdm.exec, (Prop.LAT_DEG, "no/such-property"))  # type: ignore[arg-type]


def test_stall_alpha_is_reached_only_below_16_mps() -> None:
    """Power off, nose raised slowly: the 13 deg stall angle comes at about 15.4 m/s."""
    fdm = Fdm()
    fdm.start(47.0, 8.0, 300.0, 0.0, 90.0, 25.0)
    n = fdm.nodes
    n.set(Prop.AP_ATTITUDE_HOLD, 1.0)
    n.set(Prop.THROTTLE_CMD, 0.0)
    stall_mps = None
    for i in range(6000):
        n.set(Prop.AP_PITCH_CMD_RAD, math.radians(min(2.0 + i * 0.004, 25.0)))
        fdm.run()
        if n.get(Prop.ALPHA_DEG) >= 13.0:
            stall_mps = n.get(Prop.VT_FPS) * M_PER_FT
            break
    assert stall_mps is not None and 14.0 < stall_mps < 16.5
