"""The motor limit is one fact, the vehicle's ``u_max_v2``: change it and the gate, both ends
of the simulator link, the telemetry and the dashboard's limit lines follow."""

from __future__ import annotations

import dataclasses

import numpy as np

from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.gcs.telemetry import VehicleSnapshot, servo_output_raw
from mavlink_bridge.hil.vehicles import QuadrotorHil
from sim.quadrotor import QuadrotorSim
from sim.server import QuadrotorVehicle
from tests.support.common import HOME
from uautopilot.vehicles.events import LandedState
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack

DT = 0.004
P90 = dataclasses.replace(THESIS_QUADROTOR, u_max_v2=90.0)


class _Greedy:
    """Asks for 150 V^2 on every motor, beyond any range."""

    def reset(self):
        pass

    def step(self, state, setpoint, dt):
        return np.full(4, 150.0)


def _flying(stack: QuadrotorStack) -> np.ndarray:
    stack.step(np.zeros(12), DT)
    stack.guidance.set_armed(True)
    assert stack.guidance.request_takeoff(5.0)[0]
    u, _ = stack.step(np.zeros(12), DT)
    assert stack.flying
    return u


def test_a_lower_motor_limit_reaches_the_gate_the_link_and_the_telemetry():
    stack = QuadrotorStack(HOME, DT, params=P90, controller=_Greedy())
    u = _flying(stack)
    np.testing.assert_array_equal(u, np.full(4, 90.0))  # the gate

    msg = QuadrotorHil(HOME, params=P90).encode_actuators(u, 4000, True)  # the autopilot's end
    assert list(msg.controls[:4]) == [1.0] * 4  # full scale is the vehicle's 90 V^2
    served = QuadrotorVehicle(QuadrotorSim(P90, substeps=4, ground_z_m=0.0), home=HOME)
    np.testing.assert_array_equal(served.command_from(msg), np.full(4, 90.0))  # the simulator's

    snap = VehicleSnapshot(
        sim_time_s=1.0,
        state=np.zeros(12),
        home=HOME,
        armed=True,
        mode=FlightMode.TAKEOFF,
        landed_state=int(LandedState.TAKEOFF),
        u_v2=stack.telemetry_command(u),
        u_max_v2=stack.telemetry_max,
    )
    servo = servo_output_raw(snap)
    assert [servo.servo1_raw, servo.servo2_raw, servo.servo3_raw, servo.servo4_raw] == [2000] * 4


def test_the_default_limit_is_the_thesis_quadrotors_everywhere():
    stack = QuadrotorStack(HOME, DT, controller=_Greedy())
    u = _flying(stack)
    assert np.all(u == THESIS_QUADROTOR.u_max_v2) and stack.telemetry_max == 100.0
    msg = QuadrotorHil(HOME).encode_actuators(np.full(4, 50.0), 4000, True)
    assert list(msg.controls[:4]) == [0.5] * 4
