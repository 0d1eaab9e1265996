"""The quadrotor's motor commands over HIL_ACTUATOR_CONTROLS (mavlink_bridge.hil.quadrotor):
controls[i] = u_i / u_max, the motor limit from the vehicle's parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.hil.messages import encode_odometry, is_armed, is_lockstep
from mavlink_bridge.hil.quadrotor import (
    U_MAX_V2,
    U_MIN_V2,
    decode_actuators,
    encode_actuators,
    measure_actuators,
)
from tests.support.wire import VEHICLE, wire
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

EPS32 = 2.0**-24  # float32 unit roundoff


def test_the_motor_limit_is_the_vehicles():
    assert (U_MIN_V2, U_MAX_V2) == (THESIS_QUADROTOR.u_min_v2, THESIS_QUADROTOR.u_max_v2)
    assert U_MAX_V2 == 100.0  # controls[i] = u_i / 100 (PX4's 0..1)


def test_another_motor_limit_maps_the_same_way():
    u = [0.0, 30.0, 60.0, 200.0]
    msg = wire(encode_actuators(u, 1, armed=True, u_max_v2=120.0), VEHICLE)
    np.testing.assert_allclose(msg.controls[:4], [0.0, 0.25, 0.5, 200.0 / 120.0], rtol=EPS32)
    decoded = decode_actuators(msg, u_min_v2=5.0, u_max_v2=120.0)
    np.testing.assert_allclose(decoded, [5.0, 30.0, 60.0, 120.0], rtol=2 * EPS32)
    assert decoded.tobytes() == measure_actuators(u, u_min_v2=5.0, u_max_v2=120.0).tobytes()


def test_actuator_constants_are_mavlinks():
    assert mavlink.HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP == 1  # common.xml
    assert mavlink.MAV_MODE_FLAG_SAFETY_ARMED == 128
    assert mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED == 1


def test_encode_actuators_mapping():
    msg = wire(encode_actuators([0.0, 25.0, 50.0, 100.0], 4000, armed=True), VEHICLE)
    assert msg.time_usec == 4000
    assert msg.controls == [0.0, 0.25, 0.5, 1.0] + [0.0] * 12
    assert msg.mode == 129 and msg.flags == 1
    assert is_armed(msg) and is_lockstep(msg)
    off = wire(encode_actuators(np.zeros(4), 0, armed=False), VEHICLE)
    assert off.mode == 1 and not is_armed(off)


def test_decode_actuators_and_measure_actuators_agree_bit_for_bit():
    rng = np.random.default_rng(9)
    for u in rng.uniform(-10.0, 110.0, (200, 4)):
        decoded = decode_actuators(wire(encode_actuators(u, 1, armed=True), VEHICLE))
        expected = measure_actuators(u)
        assert decoded.tobytes() == expected.tobytes()
        clamped = np.clip(u, 0.0, 100.0)
        assert np.all(np.abs(decoded - clamped) <= 100.0 * EPS32)
    assert measure_actuators([60.0] * 4)[0] == float(np.float32(0.6)) * 100.0
    np.testing.assert_array_equal(measure_actuators([-5.0, 0.0, 100.0, 250.0]), [0, 0, 100, 100])


def test_decode_actuators_refuses_nan_naming_the_field():
    msg = encode_actuators([1.0, 2.0, 3.0, 4.0], 0, armed=True)
    msg.controls = [0.1, 0.2, math.nan, 0.4] + [0.0] * 12
    with pytest.raises(InvalidInputError, match=r"controls\[2\] is nan"):
        decode_actuators(wire(msg, VEHICLE))
    with pytest.raises(InvalidInputError, match=r"u_v2\[1\]"):
        encode_actuators([1.0, math.inf, 0.0, 0.0], 0, armed=True)
    with pytest.raises(InvalidInputError, match="HIL_ACTUATOR_CONTROLS message expected"):
        decode_actuators(encode_odometry(0, np.zeros(12)))
