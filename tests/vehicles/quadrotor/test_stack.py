"""The quadrotor's flight stack and its motor gate: the motors get what the vehicle's
parameters allow, whatever the controller says."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from tests.support.common import HOME
from uautopilot.vehicles.quadrotor.navigator import NavPhase
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack, motor_gate

DT = 0.004


def test_gate_passes_a_command_inside_the_range_unchanged():
    u = np.array([0.0, 12.5, 99.999, 100.0])
    out = motor_gate(u, True, THESIS_QUADROTOR)
    assert out.tobytes() == u.tobytes() and out is not u


@pytest.mark.parametrize(
    ("u", "expected"),
    [
        ([-5.0, 50.0, 150.0, 100.0], [0.0, 50.0, 100.0, 100.0]),
        ([1e300, -1e300, 0.0, 1.0], [100.0, 0.0, 0.0, 1.0]),
    ],
)
def test_gate_clips_each_motor_to_the_vehicle_range(u, expected):
    np.testing.assert_array_equal(motor_gate(np.array(u), True, THESIS_QUADROTOR), expected)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_gate_turns_the_motors_off_for_a_command_that_is_not_finite(bad):
    out = motor_gate(np.array([50.0, bad, 50.0, 50.0]), True, THESIS_QUADROTOR)
    np.testing.assert_array_equal(out, np.zeros(4))


def test_gate_turns_the_motors_off_when_not_flying():
    out = motor_gate(np.array([50.0, 50.0, 50.0, 50.0]), False, THESIS_QUADROTOR)
    np.testing.assert_array_equal(out, np.zeros(4))


def test_gate_limits_follow_the_parameters():
    params = dataclasses.replace(THESIS_QUADROTOR, u_min_v2=2.0, u_max_v2=90.0)
    out = motor_gate(np.array([1.0, 50.0, 95.0, 90.0]), True, params)
    np.testing.assert_array_equal(out, [2.0, 50.0, 90.0, 90.0])


class _Greedy:
    """A controller that asks for 150 V^2 on every motor (beyond any vehicle's range)."""

    def __init__(self):
        self.resets = 0

    def reset(self):
        self.resets += 1

    def step(self, state, setpoint, dt):
        return np.full(4, 150.0)


def _armed_for_takeoff(stack: QuadrotorStack) -> None:
    g = stack.guidance
    stack.step(np.zeros(12), DT)  # a first state
    assert g.can_arm(False) == (True, "")
    g.set_armed(True)
    assert g.request_takeoff(5.0)[0]


def test_stack_gates_its_controller_with_the_vehicle_parameters():
    params = dataclasses.replace(THESIS_QUADROTOR, u_max_v2=90.0)
    ctrl = _Greedy()
    stack = QuadrotorStack(HOME, DT, params=params, controller=ctrl)
    u, g = stack.step(np.zeros(12), DT)
    assert not stack.flying and not g.armed
    np.testing.assert_array_equal(u, np.zeros(4))  # disarmed: off
    _armed_for_takeoff(stack)
    u, g = stack.step(np.zeros(12), DT)
    assert stack.flying and g.phase is NavPhase.TAKEOFF
    np.testing.assert_array_equal(u, np.full(4, 90.0))  # the vehicle's 90, not the 150 asked
    assert ctrl.resets == 1  # reset once, when it started flying
    assert stack.saturated(u)  # at the top of the range


def test_stack_with_the_cascade_climbs_inside_the_thesis_range():
    stack = QuadrotorStack(HOME, DT)
    _armed_for_takeoff(stack)
    for _ in range(50):  # 0.2 s with the vehicle still on the ground: the setpoint rises
        u, _ = stack.step(np.zeros(12), DT)
        assert stack.flying
        assert np.all(u >= THESIS_QUADROTOR.u_min_v2) and np.all(u <= THESIS_QUADROTOR.u_max_v2)
    assert np.all(u > THESIS_QUADROTOR.hover_u_per_motor_v2)  # climbing: above hover
