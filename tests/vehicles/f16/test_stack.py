"""The F-16's flight stack (``uautopilot.vehicles.f16.stack``) without sockets: the commander's
requests mapped for an airborne aircraft, the trim held until the autopilot is engaged, the
mission checked for the aircraft at upload; and the runtime built for it (fixed-wing heartbeat,
the check wired into the mission protocol)."""

from __future__ import annotations

import math
import socket

import numpy as np
import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.hil.f16 import f16_state_from
from mavlink_bridge.hil.messages import measure
from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig
from sim.f16 import F16InitialCondition, F16Sim, linearise_trim
from uautopilot.cli.sitl import free_port
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import (
    MavCmd,
    MavFrame,
    MavMissionResult,
    Mission,
    MissionError,
    MissionItem,
)
from uautopilot.vehicles.events import CurrentItemChanged, GuidanceMode, MissionState
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.navigation import F16NavPhase
from uautopilot.vehicles.f16.stack import F16Stack

DT = 0.01


@pytest.fixture(scope="module")
def box(f16_box):
    return f16_box


@pytest.fixture(scope="module")
def sim(box):
    return F16Sim(F16InitialCondition(box.home, height_m=3048.0, airspeed_m_s=180.0))


def _seen(x, home):
    """The autopilot's state for the simulator's ``x`` through the wire (ODOMETRY)."""
    return f16_state_from(measure(x[:12]), home, fuel_kg=float(x[S.FUEL]))


def _far(box) -> Mission:
    far = MissionItem(
        seq=1,
        frame=MavFrame.GLOBAL_RELATIVE_ALT,
        command=MavCmd.NAV_WAYPOINT,
        x=box.home.lat_deg + 4.5,  # 500 km north
        y=box.home.lon_deg,
        z=3048.0,
    )
    return Mission(box.home, (far,))


def test_requests_of_an_airborne_aircraft(box, sim):
    stack = F16Stack(box.home, DT, linearise=linearise_trim)
    assert stack.can_arm(False) == (False, "no state from the simulator yet")
    with pytest.raises(MissionError, match="no state from the simulator yet"):
        stack.validate(box)
    x = _seen(sim.initial_state(), box.home)
    u, g = stack.step(x, DT)
    # disengaged: the design trim, no setpoint, in the air, HOLD
    np.testing.assert_array_equal(u, stack.trim_command)
    np.testing.assert_allclose(u, sim.trim_result.command, atol=1e-6)
    assert g.setpoint is None and not g.armed and g.mode is GuidanceMode.HOLD
    assert g.mission_state is MissionState.NO_MISSION and g.mission_seq is None
    assert not stack.is_landed() and stack.can_arm(False) == (True, "")
    for refused, word in (
        (stack.request_takeoff(None), "airborne"),
        (stack.request_land(), "RTL"),
        (stack.request_offboard(), "mission"),
        (stack.set_speed(200.0), "DO_CHANGE_SPEED"),
        (stack.start_mission(), "upload"),
    ):
        assert refused[0] is False and word in refused[1]
    stack.set_armed(True)
    u, g = stack.step(x, DT)
    assert g.armed and g.setpoint is not None and g.phase is F16NavPhase.IDLE
    assert g.setpoint.airspeed_m_s == pytest.approx(180.0)
    assert g.setpoint.down_m == pytest.approx(x[S.D])  # the orbit through where it is
    assert np.all(u >= S.COMMAND_MIN) and np.all(u <= S.COMMAND_MAX)


def test_mission_checked_for_the_aircraft_then_started_rtl_and_hold(box, sim):
    stack = F16Stack(box.home, DT, linearise=linearise_trim)
    x = _seen(sim.initial_state(), box.home)
    stack.step(x, DT)
    stack.validate(box)  # reachable
    with pytest.raises(MissionError, match="fuel") as exc:
        stack.validate(_far(box))
    assert exc.value.mav_mission_result == MavMissionResult.DENIED
    stack.set_mission(box)
    assert stack.set_mission_current(9)[0] is False
    stack.set_armed(True)
    assert stack.start_mission() == (True, "")
    _, g = stack.step(x, DT)
    assert g.mode is GuidanceMode.MISSION and g.mission_state is MissionState.ACTIVE
    assert CurrentItemChanged(1) in g.events and g.mission_seq == 1
    assert g.phase is F16NavPhase.LEG
    assert stack.request_rtl() == (True, "")
    _, g = stack.step(x, DT)
    assert g.mode is GuidanceMode.RTL and g.target_ned[:2] == (0.0, 0.0)
    assert stack.request_hold() == (True, "")
    _, g = stack.step(x, DT)
    assert g.mode is GuidanceMode.HOLD and g.phase is F16NavPhase.IDLE


def test_the_runtime_for_the_f16(box):
    port = free_port(socket.SOCK_DGRAM)
    rt = AutopilotRuntime(
        RuntimeConfig(
            sim_url="tcp:127.0.0.1:9",  # never connected
            gcs_urls=(f"udpout:127.0.0.1:{port}",),
            home=box.home,
            control_hz=100.0,
            vehicle="f16",
            linearise=linearise_trim,
        )
    )
    try:
        assert rt.telemetry.vehicle_type == mavlink.MAV_TYPE_FIXED_WING
        assert rt.guidance is rt.stack and isinstance(rt.stack, F16Stack)
        assert rt.missions.validator == rt.stack.validate
    finally:
        rt.close()
    with pytest.raises(InvalidInputError, match=r"vehicle = 'plane'.*quadrotor, f16"):
        RuntimeConfig(vehicle="plane")
    with pytest.raises(InvalidInputError, match=r"JSBSim's linearisation.*linearise="):
        AutopilotRuntime(RuntimeConfig(vehicle="f16", gcs_urls=(f"udpout:127.0.0.1:{port}",)))
    assert math.isfinite(rt.dt) and rt.dt == DT
