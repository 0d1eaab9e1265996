"""The F-16 over the lockstep simulator link: its HIL messages (mavlink_bridge.hil.f16) and
the server's F16Vehicle against the in-process plant, over 127.0.0.1."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest

from mavlink_bridge.hil.f16 import (
    F16_NAMED_VALUES,
    decode_f16_actuators,
    encode_f16_actuators,
    encode_f16_state_messages,
    f16_state_from,
    measure_f16_actuators,
    named_value,
)
from mavlink_bridge.hil.messages import decode_state, is_armed, is_lockstep
from mavlink_bridge.link import Link
from mavlink_bridge.sim_link import SimulatorLink
from sim.f16 import F16InitialCondition, F16Sim
from sim.server import F16Vehicle, SimulatorServer
from tests.support.common import EDWARDS
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.f16 import state as S

DT = 0.01


@pytest.fixture(scope="module")
def initial():
    return F16InitialCondition(EDWARDS, height_m=3000.0, heading_rad=math.radians(30.0))


def test_actuators_carry_jsbsim_units_and_signs_and_are_clamped():
    u = np.array([0.1, -0.2, -0.05, 0.45])
    msg = encode_f16_actuators(u, 12_000, armed=True)
    assert msg.controls[:4] == pytest.approx(u.tolist(), abs=1e-7)
    assert list(msg.controls[4:]) == [0.0] * 12
    assert is_armed(msg) and is_lockstep(msg)
    np.testing.assert_array_equal(decode_f16_actuators(msg), measure_f16_actuators(u))
    big = encode_f16_actuators([3.0, -2.0, 1.5, -0.3], 0, armed=False)
    np.testing.assert_array_equal(decode_f16_actuators(big), [1.0, -1.0, 1.0, 0.0])
    with pytest.raises(InvalidInputError, match="rudder is nan"):
        encode_f16_actuators([0.0, 0.0, math.nan, 0.5], 0, armed=True)
    bad = encode_f16_actuators(u, 0, armed=True)
    bad.controls = [0.0, math.inf, *bad.controls[2:]]
    with pytest.raises(InvalidInputError, match=r"controls\[1\] \(elevator\)"):
        decode_f16_actuators(bad)


def test_state_messages_rebuild_the_autopilots_state(initial):
    sim = F16Sim(initial)
    x0 = sim.initial_state()
    x1 = sim.step(x0, sim.trim_result.command, DT)
    msgs = encode_f16_state_messages(
        10_000, x1, EDWARDS, tuple((x1[S.VEL] - x0[S.VEL]) / DT), gps=True
    )
    kinds = [m.get_type() for m in msgs]
    assert kinds == ["HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION"] + [
        "NAMED_VALUE_FLOAT"
    ] * 3 + ["ODOMETRY"]
    named = dict(named_value(m) for m in msgs[3:6])
    assert named == pytest.approx(
        {"FUEL_KG": x1[S.FUEL], "THR_POS": x1[S.THROTTLE_POS], "N2_PCT": x1[S.N2]}, rel=1e-6
    )
    assert msgs[2].true_airspeed == round(x1[S.AIRSPEED] * 100)
    x12 = decode_state(msgs[-1])
    x = f16_state_from(x12, EDWARDS, fuel_kg=named["FUEL_KG"], zacc_m_s2=msgs[0].zacc)
    # float32 attitude and velocity: the air data to ~1e-4 of JSBSim's
    assert x[S.AIRSPEED] == pytest.approx(x1[S.AIRSPEED], abs=1e-3)
    assert x[S.ALPHA] == pytest.approx(x1[S.ALPHA], abs=1e-5)
    assert x[S.BETA] == pytest.approx(x1[S.BETA], abs=1e-5)
    assert x[S.ALT] == pytest.approx(x1[S.ALT], abs=0.01)
    assert x[S.AGL] == pytest.approx(x1[S.AGL], abs=0.05)  # JSBSim: 2 cm off the flat plane
    assert x[S.NZ] == pytest.approx(x1[S.NZ], abs=0.02)  # the finite-difference accelerometer
    assert x[S.MACH] == pytest.approx(x1[S.MACH], rel=0.01)  # ISA vs JSBSim's atmosphere
    with pytest.raises(InvalidInputError, match=r"\(23,\) expected"):
        encode_f16_state_messages(0, x1[:12], EDWARDS)


def test_lockstep_f16_equals_the_in_process_plant(initial):
    n = 150
    trim = F16Sim(initial).trim_result.command
    commands = np.tile(trim, (n, 1))
    commands[50:, S.AILERON] += 0.05  # a gentle roll
    server = SimulatorServer(F16Vehicle(F16Sim(initial)), port=0, dt=DT, duration_s=n * DT)
    _, port = server.open()
    outcome: dict = {}
    thread = threading.Thread(target=lambda: outcome.update(rec=server.run(5.0)), daemon=True)
    thread.start()
    got = []
    try:
        with Link.open(f"tcp:127.0.0.1:{port}", system_id=1, component_id=1) as link:
            k = 0
            while k < n:
                for r in link.recv(5.0):
                    if r.msg.get_type() == "ODOMETRY":
                        got.append(decode_state(r.msg))
                        link.send(encode_f16_actuators(commands[k], r.msg.time_usec, True))
                        k += 1
    finally:
        thread.join(10.0)
        server.close()
    rec = outcome["rec"]
    assert rec.states.shape == (n + 1, S.N_STATE) and rec.steps == n
    ref = F16Sim(initial)
    x = ref.initial_state()
    for k in range(n):
        u = measure_f16_actuators(commands[k])
        np.testing.assert_array_equal(rec.commands[k], u)
        np.testing.assert_array_equal(rec.states[k], x)
        np.testing.assert_allclose(got[k], x[:12], atol=1e-3)
        x = ref.step(x, u, DT)
    np.testing.assert_array_equal(rec.states[n], x)
    assert abs(x[S.PHI]) > math.radians(5.0)  # the roll command was flown


def test_the_simulator_link_hands_each_step_its_named_values(initial):
    n = 20
    server = SimulatorServer(F16Vehicle(F16Sim(initial)), port=0, dt=DT, duration_s=n * DT)
    _, port = server.open()
    outcome: dict = {}
    thread = threading.Thread(target=lambda: outcome.update(rec=server.run(5.0)), daemon=True)
    thread.start()
    steps = []
    try:
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=5.0) as link:
            for _ in range(n):
                step = link.receive_state()
                steps.append(step)
                cmd = server.vehicle.plant.trim_result.command
                link.link.send(encode_f16_actuators(cmd, step.time_usec, True))
    finally:
        thread.join(10.0)
        server.close()
    states = outcome["rec"].states
    for k, step in enumerate(steps):
        nv = step.named_values
        assert set(nv) == set(F16_NAMED_VALUES)  # this step's three, no more
        assert nv["FUEL_KG"] == pytest.approx(states[k, S.FUEL], rel=1e-7)
        assert nv["THR_POS"] == pytest.approx(states[k, S.THROTTLE_POS], rel=1e-6)
    assert steps[-1].named_values["FUEL_KG"] < steps[0].named_values["FUEL_KG"]  # it burns
