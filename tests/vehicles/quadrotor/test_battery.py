"""The battery model against closed forms, and the low-battery levels' mapping (PX4's)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.battery import (
    Battery,
    BatteryLevel,
    BatteryLevels,
    BatteryParams,
    LowBatteryAction,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

HOVER = np.full(4, THESIS_QUADROTOR.hover_u_per_motor_v2)


def test_full_pack_voltage_is_the_cells_and_the_terminal_voltage_solves_the_loop():
    p = BatteryParams(cells=3, internal_resistance_ohm=0.05, idle_current_a=0.0)
    b = Battery(p)
    assert b.voltage_v == pytest.approx(12.6)
    b.step(HOVER, 0.004)
    power = HOVER.sum() / p.motor_resistance_ohm
    # V = OCV - R I with I = P / V  <=>  V^2 - OCV V + R P = 0
    ocv = p.ocv_v(1.0)
    v = 0.5 * (ocv + math.sqrt(ocv**2 - 4 * 0.05 * power))
    assert b.voltage_v == pytest.approx(v, rel=1e-12)
    assert b.current_a == pytest.approx(power / v, rel=1e-12)
    assert b.voltage_v == pytest.approx(ocv - 0.05 * b.current_a, rel=1e-12)


def test_charge_drops_by_current_times_time():
    p = BatteryParams(capacity_ah=2.0, internal_resistance_ohm=0.0, idle_current_a=0.0)
    b = Battery(p)
    b.step(HOVER, 1.0)
    i = HOVER.sum() / p.motor_resistance_ohm / 12.6  # no sag: V = OCV
    assert b.current_a == pytest.approx(i)
    assert b.soc == pytest.approx(1.0 - i / 3600.0 / 2.0)
    assert b.consumed_mah == pytest.approx(1000.0 * i / 3600.0)


def test_hover_endurance_is_about_twenty_minutes_for_the_default_pack():
    b = Battery()
    t = 0.0
    while b.soc > 0.0 and t < 7200.0:
        b.step(HOVER, 1.0)
        t += 1.0
    assert 900.0 < t < 1500.0  # 55 Wh at ~165 W


def test_a_demand_beyond_the_pack_browns_out_instead_of_failing():
    b = Battery(BatteryParams(internal_resistance_ohm=1.0))
    b.step(np.full(4, 100.0), 0.004)  # 400 W through 1 ohm from 12.6 V: impossible
    assert b.voltage_v == pytest.approx(0.5 * 12.6)
    assert math.isfinite(b.current_a)


@pytest.mark.parametrize(
    ("action", "critical", "emergency"),
    [
        (LowBatteryAction.WARN, None, None),
        (LowBatteryAction.LAND, "land", "land"),
        (LowBatteryAction.RETURN_THEN_LAND, "return", "land"),
    ],
)
def test_levels_and_responses_follow_px4(action, critical, emergency):
    lv = BatteryLevels(action=action)
    assert [lv.level(r) for r in (0.5, 0.15, 0.07, 0.05, 0.0)] == [
        BatteryLevel.OK,
        BatteryLevel.LOW,
        BatteryLevel.CRITICAL,
        BatteryLevel.EMERGENCY,
        BatteryLevel.EMERGENCY,
    ]
    assert lv.response(BatteryLevel.LOW) is None
    assert lv.response(BatteryLevel.CRITICAL) == critical
    assert lv.response(BatteryLevel.EMERGENCY) == emergency


def test_bad_parameters_are_named():
    with pytest.raises(InvalidInputError, match="capacity_ah"):
        BatteryParams(capacity_ah=0.0)
    with pytest.raises(InvalidInputError, match="BAT_CRIT_THR"):
        BatteryLevels(low=0.1, critical=0.2)


def test_the_plain_float_curve_equals_numpy_interp():
    from uautopilot.vehicles.quadrotor import battery

    p = BatteryParams(cells=4)
    for soc in np.linspace(-0.1, 1.1, 241):
        ref = 4 * float(np.interp(soc, battery._SOC, battery._CELL_OCV_V))
        assert p.ocv_v(float(soc)) == pytest.approx(ref, abs=1e-12)
