"""The battery: capacity, what BATTERY_STATUS and SYS_STATUS report as it drains, and the low and
critical battery failsafes (once each, RTL on the aircraft's own layer, 0 disables).

The pure battery model and rules, then the endpoint and the real autopilot on the point-mass
airframe with explicit `now_s` (helpers in tests/test_vehicle_authority.py), flown with a small
BATT_CAPACITY so the pack drains within a test.
"""

from __future__ import annotations

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from tests.test_vehicle_authority import Flight, control_values, of_type, texts
from tests.test_vehicle_failsafe import _distance_from_home_m, _param_set, listed_params
from vehicle.battery import (
    BATTERY_EMPTY_V,
    BATTERY_FULL_V,
    BATTERY_MEAN_V,
    BatteryLevel,
    BatteryMonitor,
    BatteryThresholds,
    battery_level,
    failsafe_text,
    pack_energy_j,
    read_battery,
)
from vehicle.control import RELEASE_COMMAND, Control
from vehicle.model import Mode

M = mavlink2
BATT_DEFAULTS = {
    "BATT_CAPACITY": 32000.0,
    "BATT_LOW_MAH": 6400.0,
    "BATT_CRT_MAH": 3200.0,
    "BATT_LOW_VOLT": 0.0,
    "BATT_CRT_VOLT": 0.0,
    "BATT_FS_LOW_ACT": 1.0,
    "BATT_FS_CRT_ACT": 1.0,
}


def _energy_to_draw_j(share: float, capacity_mah: float) -> float:
    """Drawing a share u of a pack whose voltage falls linearly costs C (Vf u - (Vf - Ve) u^2 / 2)."""
    span_v = BATTERY_FULL_V - BATTERY_EMPTY_V
    return capacity_mah * 3.6 * (BATTERY_FULL_V * share - span_v * share * share / 2.0)


# ---------------------------------------------------------------------------------- the model
def test_a_full_pack_holds_capacity_times_the_mean_voltage() -> None:
    assert pack_energy_j(32000.0) / 3600.0 == pytest.approx(1478.4)
    full = read_battery(0.0, 32000.0)
    assert (full.consumed_mah, full.remaining, full.voltage_v) == (0.0, 1.0, BATTERY_FULL_V)
    empty = read_battery(pack_energy_j(32000.0), 32000.0)
    assert empty.consumed_mah == pytest.approx(32000.0) and empty.remaining == 0.0
    assert empty.voltage_v == pytest.approx(BATTERY_EMPTY_V)


@pytest.mark.parametrize("share", [0.01, 0.25, 0.5, 0.9, 0.999])
def test_the_charge_drawn_is_the_integral_of_power_over_the_linear_voltage(share: float) -> None:
    capacity = 5000.0
    energy = _energy_to_draw_j(share, capacity)
    r = read_battery(energy, capacity)
    assert r.consumed_mah == pytest.approx(share * capacity, rel=1e-9)
    assert r.remaining == pytest.approx(1.0 - share, rel=1e-9)
    assert r.voltage_v == pytest.approx(BATTERY_EMPTY_V + (BATTERY_FULL_V - BATTERY_EMPTY_V) * (1 - share))
    assert r.energy_j == energy


def test_energy_past_empty_counts_at_the_empty_voltage() -> None:
    extra_j = 3.6 * BATTERY_EMPTY_V * 100.0  # 100 mAh at 42 V
    r = read_battery(pack_energy_j(1000.0) + extra_j, 1000.0)
    assert r.consumed_mah == pytest.approx(1100.0) and r.remaining == 0.0
    assert pytest.approx(46.2) == BATTERY_MEAN_V


def test_levels_are_arduplanes_critical_first_and_zero_disables() -> None:
    both = BatteryThresholds(low_mah=800.0, critical_mah=400.0)
    assert battery_level(801.0, 50.0, both) == BatteryLevel.OK
    assert battery_level(800.0, 50.0, both) == BatteryLevel.LOW
    assert battery_level(400.0, 50.0, both) == BatteryLevel.CRITICAL
    assert battery_level(-10.0, 40.0, BatteryThresholds()) == BatteryLevel.OK  # all 0: never
    volts = BatteryThresholds(low_v=46.0, critical_v=44.0)
    assert [battery_level(1e6, v, volts) for v in (46.1, 46.0, 44.0)] == [
        BatteryLevel.OK,
        BatteryLevel.LOW,
        BatteryLevel.CRITICAL,
    ]
    mixed = BatteryThresholds(low_mah=800.0, critical_v=44.0)
    assert battery_level(1e6, 43.0, mixed) == BatteryLevel.CRITICAL


def test_the_monitor_answers_each_level_once_and_never_goes_back() -> None:
    m = BatteryMonitor()
    assert m.update(BatteryLevel.OK) is None
    assert m.update(BatteryLevel.LOW) == BatteryLevel.LOW
    assert m.update(BatteryLevel.LOW) is None
    assert m.update(BatteryLevel.OK) is None and m.level == BatteryLevel.LOW
    assert m.update(BatteryLevel.CRITICAL) == BatteryLevel.CRITICAL
    assert m.update(BatteryLevel.CRITICAL) is None
    first_critical = BatteryMonitor()
    assert first_critical.update(BatteryLevel.CRITICAL) == BatteryLevel.CRITICAL
    assert first_critical.update(BatteryLevel.LOW) is None


def test_the_text_is_arduplanes() -> None:
    assert failsafe_text(BatteryLevel.LOW, 49.876, 812.4) == "Battery 1 is low 49.88V used 812 mAh"
    assert failsafe_text(BatteryLevel.CRITICAL, 42.0, 1000.0) == "Battery 1 is critical 42.00V used 1000 mAh"


# ---------------------------------------------------------------------------------- on the wire
def _small_pack(flight: Flight, capacity: float, low: float, critical: float) -> None:
    # thresholds first: the default ones above a small capacity would trip at once
    for name, value in (("BATT_LOW_MAH", low), ("BATT_CRT_MAH", critical), ("BATT_CAPACITY", capacity)):
        assert _param_set(flight, name, value) == value


def _request(flight: Flight, msg_id: int) -> mavlink2.MAVLink_message:
    _, got = flight.console.command(M.MAV_CMD_REQUEST_MESSAGE, float(msg_id))
    got += flight.poll()["console"]
    return [m for m in got if m.get_msgId() == msg_id][-1]


def test_battery_status_and_sys_status_report_the_pack_as_it_drains() -> None:
    flight = Flight()
    _small_pack(flight, 2000.0, 0.0, 0.0)
    seen: list[tuple[float, float, float, float]] = []
    for _ in range(4):
        flight.fly(30.0)
        s = flight.aircraft.state()
        battery = _request(flight, M.MAVLINK_MSG_ID_BATTERY_STATUS)
        sys_status = _request(flight, M.MAVLINK_MSG_ID_SYS_STATUS)
        assert battery.current_consumed == int(s.battery_consumed_mah)
        assert battery.energy_consumed == int(s.battery_energy_j / 100.0)  # hJ
        expected_pct = int(100.0 * (2000.0 - s.battery_consumed_mah) / 2000.0)  # ArduPilot's share
        assert battery.battery_remaining == sys_status.battery_remaining == expected_pct
        assert battery.voltages[0] == sys_status.voltage_battery == int(s.battery_voltage_v * 1000.0)
        assert battery.current_battery == sys_status.current_battery > 1000  # cA: about 19 A at cruise
        assert (
            battery.battery_function == M.MAV_BATTERY_FUNCTION_ALL and battery.type == M.MAV_BATTERY_TYPE_LION
        )
        assert battery.charge_state == M.MAV_BATTERY_CHARGE_STATE_OK
        assert sys_status.onboard_control_sensors_health & M.MAV_SYS_STATUS_SENSOR_BATTERY
        mv = battery.voltages[0]
        seen.append((battery.current_consumed, battery.battery_remaining, mv, s.battery_energy_j))
    consumed, remaining, mv, energy = zip(*seen, strict=True)
    assert list(consumed) == sorted(consumed) and consumed[-1] > consumed[0] > 100
    assert list(remaining) == sorted(remaining, reverse=True) and remaining[-1] < 75
    assert list(mv) == sorted(mv, reverse=True)
    # about 0.9 kW at 30 m/s: 120 s draw 110 kJ, 2.3 mAh/s per kW at 46 V
    assert 95e3 < energy[-1] < 125e3


def test_low_then_critical_each_once_rtl_on_the_layer_and_failsafe_control() -> None:
    flight = Flight(vehicle_id=15)  # layer (15-1) mod 10 = 4: RTL at 100 + 4 * 30 m, ring 1: 300 m circle
    _small_pack(flight, 3000.0, 2800.0, 1800.0)
    got = flight.fly(30.0)
    assert flight.control == Control.SWARM and not texts(got["console"])
    got = flight.fly(20.0)  # 200 mAh drawn near t = 40 s
    lows = [m for m in of_type(got["console"], "STATUSTEXT") if m.text.startswith("Battery 1 is low")]
    assert len(lows) == 1 and lows[0].severity == M.MAV_SEVERITY_WARNING, texts(got["console"])
    used = float(lows[0].text.split(" used ")[1].split()[0])
    assert 200.0 <= used < 215.0
    assert flight.control == Control.FAILSAFE and flight.aircraft.state().mode == Mode.RTL
    assert int(Control.FAILSAFE) in control_values(got["console"])
    assert any(t.startswith("Battery 1 is low") for t in texts(got["companion"]))
    assert _request(flight, M.MAVLINK_MSG_ID_BATTERY_STATUS).charge_state == M.MAV_BATTERY_CHARGE_STATE_LOW
    health = _request(flight, M.MAVLINK_MSG_ID_SYS_STATUS).onboard_control_sensors_health
    assert not health & M.MAV_SYS_STATUS_SENSOR_BATTERY  # as ArduPilot, once a failsafe triggered
    # the companion is refused, as in every FAILSAFE
    assert flight.companion.do_set_mode(Mode.AUTO)[0] == M.MAV_RESULT_DENIED
    got = flight.fly(200.0)  # circling home on its layer: 220 m, 300 m radius
    alts = [alt for t, alt, *_ in flight.log if t > 220.0]
    assert max(abs(a - 220.0) for a in alts) < 3.0, (min(alts), max(alts))
    assert _distance_from_home_m(flight) == pytest.approx(300.0, abs=15.0)
    all_texts = texts(got["console"])
    assert not [t for t in all_texts if "is low" in t]  # low only once
    # a console takes it and releases it: the critical level still comes, once, and RTLs again
    assert flight.console.do_set_mode(Mode.LOITER)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.console.command(RELEASE_COMMAND, 1.0)[0] == M.MAV_RESULT_ACCEPTED
    assert flight.control == Control.SWARM
    got = flight.fly(40.0)
    criticals = [t for t in texts(got["console"]) if t.startswith("Battery 1 is critical")]
    assert len(criticals) == 1 and not [t for t in texts(got["console"]) if "is low" in t]
    assert flight.control == Control.FAILSAFE and flight.aircraft.state().mode == Mode.RTL
    critical = M.MAV_BATTERY_CHARGE_STATE_CRITICAL
    assert _request(flight, M.MAVLINK_MSG_ID_BATTERY_STATUS).charge_state == critical
    got = flight.fly(60.0)
    assert not [t for t in texts(got["console"]) if t.startswith("Battery")]


@pytest.mark.parametrize("case", ["thresholds 0", "actions 0", "on the catapult", "voltage"])
def test_zero_disables(case: str) -> None:
    flight = Flight(airborne_alt_m=None if case == "on the catapult" else 300.0)
    low, critical = (0.0, 0.0) if case in ("thresholds 0", "voltage") else (1900.0, 1800.0)
    _small_pack(flight, 2000.0, low, critical)
    if case == "actions 0":
        assert _param_set(flight, "BATT_FS_LOW_ACT", 0.0) == 0.0
        assert _param_set(flight, "BATT_FS_CRT_ACT", 0.0) == 0.0
    if case == "voltage":  # no voltage thresholds set (the default): a nearly empty pack trips nothing
        params = flight.aircraft.params
        assert params.get("BATT_LOW_VOLT") == params.get("BATT_CRT_VOLT") == 0.0
    got = flight.fly(120.0)["console"]
    said = [t for t in texts(got) if t.startswith("Battery 1")]
    if case == "actions 0":  # ArduPlane says it anyway, and does nothing
        assert [t.split(" ")[3] for t in said] == ["low", "critical"]
    else:
        assert said == []
    assert flight.control == Control.SWARM
    assert flight.aircraft.state().mode != Mode.RTL


def test_voltage_thresholds_trip_as_the_charge_ones() -> None:
    flight = Flight()
    _small_pack(flight, 2000.0, 0.0, 0.0)
    assert _param_set(flight, "BATT_LOW_VOLT", 49.5) == 49.5  # 49.5 V: 10.7 % of the pack drawn
    assert _param_set(flight, "BATT_FS_LOW_ACT", 2.0) == 2.0  # land: no landing, RTL
    got = flight.fly(60.0)["console"]
    low = [t for t in texts(got) if t.startswith("Battery 1 is low")]
    assert len(low) == 1 and float(low[0].split()[4].rstrip("V")) <= 49.5
    assert flight.control == Control.FAILSAFE and flight.aircraft.state().mode == Mode.RTL


def test_an_empty_pack_stops_the_motor() -> None:
    flight = Flight()
    _small_pack(flight, 100.0, 0.0, 0.0)  # about 20 s at cruise
    flight.fly(15.0)
    assert flight.aircraft.state().throttle > 0.1
    flight.fly(15.0)
    s = flight.aircraft.state()
    assert s.battery_remaining == 0.0 and s.throttle < 1e-6
    assert s.battery_consumed_mah == pytest.approx(100.0, abs=5.0)  # at most the step that emptied it
    assert s.climb_mps < -0.5 or s.airspeed_mps < 28.0  # gliding: height or speed goes


def test_batt_params_are_listed_typed_and_range_checked() -> None:
    values = listed_params(flight := Flight())
    for name, default in BATT_DEFAULTS.items():
        assert values[name].param_value == default, name
    for name in ("BATT_CAPACITY", "BATT_LOW_MAH", "BATT_CRT_MAH", "BATT_FS_LOW_ACT", "BATT_FS_CRT_ACT"):
        assert values[name].param_type == M.MAV_PARAM_TYPE_INT32, name
    assert values["BATT_LOW_VOLT"].param_type == M.MAV_PARAM_TYPE_REAL32
    assert _param_set(flight, "BATT_FS_LOW_ACT", 3.0) == 1.0  # terminate etc.: not ours, refused
    assert _param_set(flight, "BATT_CAPACITY", 0.0) == 32000.0
    assert _param_set(flight, "BATT_CAPACITY", 1234.5) == 32000.0  # an integer


def test_default_capacity_outlasts_the_papers_longest_run_many_times() -> None:
    """32 000 mAh at the measured 0.91 kW of cruise (30 m/s): 97 min to empty, 79 min to BATT_LOW_MAH."""
    cruise_w = 911.0
    assert pack_energy_j(32000.0) / cruise_w / 60.0 == pytest.approx(97.4, abs=0.1)
    to_low_s = _energy_to_draw_j(0.8, 32000.0) / cruise_w  # 25 600 mAh drawn: 6400 left
    assert read_battery(to_low_s * cruise_w, 32000.0).consumed_mah == pytest.approx(25600.0)
    assert to_low_s / 60.0 == pytest.approx(79.3, abs=0.1)
    assert to_low_s > 6 * 683.0  # the longest run of benchmarks/paper_results.py: 683 simulated s
    assert read_battery(cruise_w * 683.0, 32000.0).remaining == pytest.approx(0.89, abs=0.005)
