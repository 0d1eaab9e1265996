"""Protocol tests of the lockstep simulator server and the autopilot's SimulatorLink over
127.0.0.1 (free ports, every thread joined, every socket closed)."""

from __future__ import annotations

import contextlib
import math
import socket
import threading
import time

import numpy as np
import pytest

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.hil.messages import (
    SENSOR_FIELDS_ALL,
    encode_odometry,
    encode_state_messages,
    measure,
)
from mavlink_bridge.hil.quadrotor import encode_actuators, measure_actuators
from mavlink_bridge.link import Link
from mavlink_bridge.sim_link import _STEP_IDS, SimulatorLink, SimulatorLinkError, _peek
from sim import server as sim_server
from sim.quadrotor import QuadrotorSim
from sim.server import AutopilotLinkError, QuadrotorVehicle, SimulatorServer
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

DT = 0.004


@contextlib.contextmanager
def serving(**kwargs):
    """A SimulatorServer on a free port, run in a thread; yields (server, port, outcome)."""
    server = SimulatorServer(port=0, **kwargs)
    _, port = server.open()
    outcome: dict = {}

    def run():
        try:
            outcome["record"] = server.run(accept_timeout_s=5.0)
        except AutopilotLinkError as exc:
            outcome["error"] = exc
            outcome["error_at"] = time.monotonic()
        finally:
            server.close()

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    try:
        yield server, port, outcome
    finally:
        thread.join(10.0)
        server.close()
        assert not thread.is_alive(), "the server thread did not end"


def _fly(link: SimulatorLink, commands):
    """Answer every state with the next command; return the states received."""
    received = []
    for u in commands:
        step = link.receive_state()
        received.append(step)
        link.send_actuators(u, step.time_usec, armed=True)
    return received


def test_lockstep_ground_then_takeoff_equals_the_in_process_plant_bit_for_bit():
    commands = np.zeros((500, 4))
    commands[200:] = 60.0  # above the 40.9 V^2 hover command
    with serving(duration_s=500 * DT) as (_server, port, outcome):
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=5.0) as link:
            received = _fly(link, commands)
            final = link.receive_state()  # the state after the last step
            with pytest.raises(SimulatorLinkError, match=f"simulator at 127.0.0.1:{port} closed"):
                link.receive_state()
    assert "error" not in outcome
    rec = outcome["record"]
    assert rec.steps == 500 and rec.states.shape == (501, 12)
    # time_usec = k * dt exactly, on both sides
    np.testing.assert_array_equal(rec.time_usec, np.arange(501) * 4000)
    assert [s.time_usec for s in received] + [final.time_usec] == list(range(0, 501 * 4000, 4000))
    # the plant saw the commands through the float32 wire, as measure_actuators says
    expected_u = np.array([measure_actuators(u) for u in commands])
    assert rec.commands.tobytes() == expected_u.tobytes()
    assert rec.armed.all()
    # the same plant in process, with the same commands: bit for bit
    plant = QuadrotorSim(THESIS_QUADROTOR, substeps=4, ground_z_m=0.0)
    x = np.zeros(12)
    reference = [x]
    for u in expected_u:
        x = plant.step(x, u, DT)
        reference.append(x)
    assert rec.states.tobytes() == np.array(reference).tobytes()
    # the autopilot received exactly measure(ground truth)
    for step, truth in zip([*received, final], rec.states, strict=True):
        assert step.state.tobytes() == measure(truth).tobytes()
    # on the ground at zero command; up under 60 V^2: net a = 4 * 60 k cm / m - g = 4.59 m/s^2
    # against the linear drag kd/m = 0.5 /s: z(t) = -(a/k) (t - (1 - exp(-k t)) / k), t = 1.2 s
    assert np.all(rec.states[:201, 2] == 0.0) and np.all(rec.states[:201, 3:] == 0.0)
    a = 4 * 60.0 * THESIS_QUADROTOR.thrust_per_u / THESIS_QUADROTOR.mass_kg - 9.81
    k, t = THESIS_QUADROTOR.linear_drag_kg_s / THESIS_QUADROTOR.mass_kg, 1.2
    assert rec.states[-1, 2] == pytest.approx(-(a / k) * (t - (1 - math.exp(-k * t)) / k), abs=1e-6)
    assert np.all(np.diff(rec.states[201:, 2]) < 0.0)  # climbing all the way


def test_without_history_memory_is_flat_and_the_flight_is_the_same():
    """``uautopilot sim`` without --record keeps the step count and the last state only
    (the simulator's RSS grew ~120 kB per simulated second keeping every state)."""
    commands = np.zeros((300, 4))
    commands[100:] = 60.0
    finals = []
    for history in (True, False):
        with serving(duration_s=300 * DT, history=history) as (server, port, outcome):
            with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=5.0) as link:
                _fly(link, commands)
                finals.append(link.receive_state())
        assert "error" not in outcome
        rec = outcome["record"]
        assert server.steps == 300
        if history:
            assert rec.states.shape == (301, 12) and rec.commands.shape == (300, 4)
        else:
            assert rec.states.shape == (1, 12) and rec.commands.shape == (0, 4)
            assert rec.time_usec.tolist() == [300 * round(DT * 1e6)]
        np.testing.assert_array_equal(server.last_state, rec.states[-1])
    assert finals[0].time_usec == finals[1].time_usec
    np.testing.assert_array_equal(finals[0].state, finals[1].state)


def test_first_state_arrives_before_any_actuator_message():
    with serving(duration_s=1.0) as (_server, port, outcome):
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=2.0) as link:
            step = link.receive_state()
            assert step.time_usec == 0
            assert step.state.tobytes() == measure(np.zeros(12)).tobytes()
            assert step.sensor is not None and step.hil_state is not None
            assert step.gps is not None  # GPS at t = 0
            assert step.sensor.zacc == pytest.approx(-9.81, rel=1e-6)  # at rest on the ground
            assert link.link.stats.frames_out == 0  # nothing sent by the autopilot yet
    # the link closed without answering: the server names the autopilot
    err = outcome["error"]
    assert err.reason == "closed"
    assert "autopilot at 127.0.0.1:" in str(err) and "closed the connection" in str(err)


def test_gps_at_10_hz_and_sensor_every_step():
    with serving(duration_s=60 * DT) as (_server, port, _outcome):
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=2.0) as link:
            steps = _fly(link, np.zeros((60, 4)))
    gps_times = [s.time_usec for s in steps if s.gps is not None]
    assert gps_times == [0, 100000, 200000]  # every 25 steps of 4 ms
    assert all(s.sensor is not None and s.sensor.time_usec == s.time_usec for s in steps)
    assert all(s.hil_state is not None and s.hil_state.time_usec == s.time_usec for s in steps)
    assert all(s.sensor.fields_updated == SENSOR_FIELDS_ALL for s in steps)


def test_silent_autopilot_is_named_after_the_timeout():
    with serving(timeout_s=0.6) as (server, port, outcome):
        link = SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=2.0)
        connecting_at = time.monotonic()  # the server starts waiting for actuators after this
        link.connect()
        try:
            step = link.receive_state()
            # an actuator message without the LOCKSTEP flag does not answer the step
            msg = encode_actuators(np.zeros(4), step.time_usec, armed=False)
            msg.flags = 0
            link.link.send(msg)
            sent_at = time.monotonic()
            deadline = sent_at + 10.0  # the event, not the bound: the bounds are below
            while "error" not in outcome and time.monotonic() < deadline:
                time.sleep(0.01)
            local_port = link.link.local_address[1]
        finally:
            link.close()
    err = outcome["error"]
    assert err.reason == "timeout"
    # not before its 0.6 s (its clock started after our connect), and its own timeout, not the
    # 2 s default: within 1 s more after the last (ignored) message, however late it woke up
    assert outcome["error_at"] - connecting_at >= 0.6
    assert outcome["error_at"] - sent_at < 0.6 + 1.0
    assert f"autopilot at 127.0.0.1:{local_port} sent no HIL_ACTUATOR_CONTROLS for 0.6 s" in str(
        err
    )
    assert "is `uautopilot run` running?" in str(err)
    assert "1 without the LOCKSTEP flag" in str(err)
    assert server.record.steps == 0 and len(server.record.states) == 1


def test_nan_command_stops_the_server_naming_the_field():
    with serving() as (_server, port, outcome):
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=2.0) as link:
            step = link.receive_state()
            controls = [0.5, math.nan] + [0.0] * 14
            link.link.send(
                mavlink.MAVLink_hil_actuator_controls_message(step.time_usec, controls, 129, 1)
            )
            with pytest.raises(SimulatorLinkError, match="closed the connection"):
                link.receive_state()
    err = outcome["error"]
    assert err.reason == "bad_command" and r"controls[1] is nan" in str(err)


def test_stopped_simulator_is_named_by_the_link():
    # a simulator that accepts and then never sends: timeout naming it
    with Link.open("tcpin:127.0.0.1:0", system_id=1, component_id=200) as fake:
        port = fake.local_address[1]
        link = SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=0.5)
        link.connect()
        try:
            assert fake.accept(2.0)
            start = time.monotonic()
            with pytest.raises(SimulatorLinkError) as info:
                link.receive_state()
            elapsed = time.monotonic() - start
        finally:
            link.close()
    # its configured 0.5 s, not the 2 s default (1 s to spare for waking up on a busy machine)
    assert info.value.reason == "timeout" and 0.5 <= elapsed < 0.5 + 1.0
    assert f"simulator at 127.0.0.1:{port} sent no state (ODOMETRY) for 0.5 s" in str(info.value)
    # a simulator that dies after two steps: closed, naming it, at once
    with Link.open("tcpin:127.0.0.1:0", system_id=1, component_id=200) as fake:
        port = fake.local_address[1]
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=5.0) as link:
            assert fake.accept(2.0)
            for t in (0, 4000):
                fake.send(encode_odometry(t, np.zeros(12)))
            fake.close()
            assert [link.receive_state().time_usec for _ in range(2)] == [0, 4000]
            start = time.monotonic()
            with pytest.raises(SimulatorLinkError) as info:
                link.receive_state()
            assert time.monotonic() - start < 5.0 / 2  # at once, not after its 5 s timeout
    assert info.value.reason == "closed"
    assert f"simulator at 127.0.0.1:{port} closed the connection" in str(info.value)
    assert "last state at sim time 0.004 s" in str(info.value)


def test_step_stamps_are_read_from_the_frames_as_decoding_would():
    """The simulator link reads time_usec from a frame's payload and decodes the step's other
    messages only on demand: the stamp must be the decoded one, also when MAVLink 2 stripped
    the payload's trailing zeros (down to one byte) and for MAVLink 1 frames."""
    home = sim_server.DEFAULT_HOME
    rng = np.random.default_rng(3)
    for t in (0, 1, 255, 4000, 2**32 + 5, 2**63 + 17):
        x = rng.normal(0.0, 5.0, 12)
        msgs = encode_state_messages(t, x, home, gps=True)
        msgs.append(mavlink.MAVLink_hil_sensor_message(t, *([0.0] * 13), 0, 0))  # zeros
        for msg in msgs:
            for v1 in (False, True):
                mav = mavlink.MAVLink(None, 1, 200)
                if v1 and msg.get_msgId() > 255:
                    continue
                raw = msg.pack(mav, force_mavlink1=v1)
                assert _peek(raw) == (msg.get_msgId(), decode_frame(raw).time_usec)
    assert sorted(_STEP_IDS) == [107, 113, 115, 331]
    for msgid in _STEP_IDS:  # time_usec first on the wire: what _peek relies on
        cls = mavlink.mavlink_map[msgid]
        assert cls.ordered_fieldnames[0] == "time_usec" and cls.unpacker.format[:2] == "<Q"
    heartbeat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(mavlink.MAVLink(None))
    assert _peek(heartbeat)[1] == -1  # not a step message


def test_duplicate_and_stale_states_are_ignored():
    with Link.open("tcpin:127.0.0.1:0", system_id=1, component_id=200) as fake:
        port = fake.local_address[1]
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=1.0) as link:
            assert fake.accept(2.0)
            x = np.zeros(12)
            for t in (0, 0, 4000, 0, 8000):
                fake.send(encode_odometry(t, x))
            assert [link.receive_state().time_usec for _ in range(3)] == [0, 4000, 8000]
            assert link.ignored_duplicates == 2


def test_connect_retries_until_the_simulator_listens_then_names_it():
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    # nothing listens: an error naming the address after the bounded retries
    start = time.monotonic()
    with pytest.raises(SimulatorLinkError, match=f"no simulator at 127.0.0.1:{port} after 0.3 s"):
        SimulatorLink(f"tcp:127.0.0.1:{port}", connect_timeout_s=0.3).connect()
    assert time.monotonic() - start < 0.3 + 2.0  # its 0.3 s, not the 10 s default
    # the simulator starts 0.3 s after the autopilot: the retry connects
    holder: dict = {}

    def late_server():
        time.sleep(0.3)
        holder["server"] = srv = SimulatorServer(port=port, duration_s=DT)
        try:
            holder["record"] = srv.run(accept_timeout_s=3.0)
        finally:
            srv.close()

    thread = threading.Thread(target=late_server, daemon=True)
    thread.start()
    try:
        with SimulatorLink(f"tcp:127.0.0.1:{port}", connect_timeout_s=3.0) as link:
            _fly(link, np.zeros((1, 4)))
            assert link.receive_state().time_usec == 4000
    finally:
        thread.join(5.0)
    assert not thread.is_alive() and holder["record"].steps == 1


def test_paced_mode_runs_at_the_speed_factor():
    # 1 s of sim time at 2x: 0.5 s, twice what the 250 steps take unpaced on a busy machine
    # (0.1 s idle, 0.25 s with both cores taken): the pacing's sleeps, not the load, set it
    sim_time = 1.0
    with serving(duration_s=sim_time, speed_factor=2.0) as (server, port, outcome):
        with SimulatorLink(f"tcp:127.0.0.1:{port}", timeout_s=2.0) as link:
            start = time.monotonic()
            _fly(link, np.zeros((250, 4)))
            link.receive_state()
            wall = time.monotonic() - start
    assert outcome["record"].steps == 250
    # never ahead of 2x (the server sleeps to step k's time k dt / 2 before sending it) ...
    assert server.wall_time_s >= sim_time / 2.0 - 1e-6
    # ... and faster than real time, which the speed factor is for: 1 s of sim time in < 1 s
    assert wall < sim_time and server.wall_time_s < sim_time


def test_main_serves_until_the_duration(capsys):
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    result: dict = {}
    argv = ["--port", str(port), "--duration", "0.2", "--accept-timeout", "3", "--timeout", "2"]
    thread = threading.Thread(target=lambda: result.update(code=sim_server.main(argv)))
    thread.start()
    try:
        with SimulatorLink(f"tcp:127.0.0.1:{port}", connect_timeout_s=3.0) as link:
            _fly(link, np.full((50, 4), 45.0))
    finally:
        thread.join(5.0)
    assert result["code"] == 0
    out = capsys.readouterr().out
    assert f"listening on tcp 127.0.0.1:{port}" in out and "simulated 0.200 s (50 steps)" in out


def test_main_refuses_bad_options(capsys):
    assert sim_server.main(["--rate-hz", "250", "--physics-hz", "300"]) == 2
    assert "whole multiple" in capsys.readouterr().err


def test_server_refuses_bad_configuration():
    with pytest.raises(ValueError, match="whole number of microseconds"):
        SimulatorServer(dt=1.0 / 300.0)
    with pytest.raises(ValueError, match="speed_factor"):
        SimulatorServer(speed_factor=0.0)
    with pytest.raises(ValueError, match="initial_state"):
        QuadrotorVehicle(initial_state=np.zeros(11))
