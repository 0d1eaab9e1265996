"""Offboard setpoints: type_mask parsing (2552 position + yaw, 2503 velocity + yaw), frames,
NaN / Inf rejection, the per-step reference and the stream timeout."""

import math

import numpy as np
import pymap3d
import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.offboard import OffboardReceiver
from tests.support.common import HOME
from tests.support.wire import MAVSDK, wire
from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

NAN = math.nan
PEER = ("127.0.0.1", 14540)


def local(
    mask, pos=(0, 0, 0), vel=(0, 0, 0), acc=(0, 0, 0), yaw=0.0, yaw_rate=0.0, frame=1, target=(1, 1)
):
    return wire(
        mavlink.MAVLink_set_position_target_local_ned_message(
            0, target[0], target[1], frame, mask, *pos, *vel, *acc, yaw, yaw_rate
        ),
        MAVSDK,
    )


def global_int(mask, lat_deg, lon_deg, alt, frame=6, vel=(0, 0, 0), yaw=0.0):
    return wire(
        mavlink.MAVLink_set_position_target_global_int_message(
            0,
            1,
            1,
            frame,
            mask,
            round(lat_deg * 1e7),
            round(lon_deg * 1e7),
            alt,
            *vel,
            0,
            0,
            0,
            yaw,
            0,
        ),
        MAVSDK,
    )


def texts(out):
    return "".join(m.text for m in out if m.get_type() == "STATUSTEXT")  # chunks reassembled


@pytest.fixture
def rx():
    return OffboardReceiver(home=HOME)


def test_2552_is_position_and_yaw(rx):
    assert rx.handle(local(2552, pos=(5.0, -3.0, -10.0), vel=(NAN,) * 3, yaw=1.25), PEER, 0.0) == []
    t = rx.target
    assert t.position_ned == pytest.approx((5.0, -3.0, -10.0))
    assert t.velocity == (None, None, None) and t.acceleration == (None, None, None)
    assert t.yaw_rad == pytest.approx(1.25) and t.yaw_rate_rad_s is None
    sp = rx.setpoint(np.zeros(3), 0.0, 0.004)
    assert isinstance(sp, PositionSetpointNed)
    assert sp.position_ned == pytest.approx([5.0, -3.0, -10.0])
    assert sp.velocity_ned is None and sp.acceleration_ned is None
    assert sp.yaw_rad == pytest.approx(1.25)


def test_2503_velocity_integrates_the_position_reference(rx):
    rx.handle(local(2503, pos=(NAN,) * 3, vel=(1.0, -0.5, 0.0), yaw=0.3), PEER, 0.0)
    t = rx.target
    assert t.position_ned == (None, None, None)
    assert t.velocity == pytest.approx((1.0, -0.5, 0.0))
    dt = 0.004
    pos = np.array([2.0, 1.0, -5.0])
    for _ in range(250):  # a vehicle that tracks perfectly: it is where the reference was
        sp = rx.setpoint(pos, 0.3, dt)
        pos = sp.position_ned
    # 1 s at (1, -0.5, 0) m/s from (2, 1, -5)
    assert pos == pytest.approx([3.0, 0.5, -5.0], abs=1e-9)
    assert sp.velocity_ned == pytest.approx([1.0, -0.5, 0.0])
    assert sp.yaw_rad == pytest.approx(0.3)


def test_velocity_reference_is_leashed_to_the_vehicle(rx):
    rx.handle(local(2503, vel=(3.0, 0.0, 0.0)), PEER, 0.0)
    for _ in range(1000):  # 4 s at 3 m/s, but the vehicle does not move
        sp = rx.setpoint(np.zeros(3), 0.0, 0.004)
    assert sp.position_ned == pytest.approx([rx.leash_m, 0.0, 0.0])


def test_position_and_velocity_2496_and_axes_without_command_hold(rx):
    rx.handle(local(2496, pos=(1.0, 2.0, -3.0), vel=(0.5, 0.0, 0.0)), PEER, 0.0)
    sp = rx.setpoint(np.zeros(3), 0.0, 0.01)
    assert sp.position_ned == pytest.approx([1.0, 2.0, -3.0])
    assert sp.velocity_ned == pytest.approx([0.5, 0.0, 0.0])
    # x, y positions only (z ignored, bit 2): z holds where the vehicle was at the switch
    mask = 2552 | 0b100
    rx.handle(local(mask, pos=(4.0, 5.0, NAN)), PEER, 0.1)
    sp = rx.setpoint(np.array([0.0, 0.0, -7.0]), 0.0, 0.01)
    assert sp.position_ned == pytest.approx([4.0, 5.0, -7.0])
    sp = rx.setpoint(np.array([0.5, 0.5, -6.0]), 0.0, 0.01)
    assert sp.position_ned[2] == pytest.approx(-7.0)


def test_yaw_rate_integrates_the_yaw_reference(rx):
    rx.handle(local(1479, vel=(0.0, 0.0, 0.0), yaw_rate=0.5), PEER, 0.0)  # yaw ignored
    yaw = 3.0
    for _ in range(100):  # 1 s at 0.5 rad/s, a perfect tracker, across +-pi
        yaw = rx.setpoint(np.zeros(3), yaw, 0.01).yaw_rad
    assert yaw == pytest.approx(3.5 - 2 * math.pi, abs=1e-9)


def test_no_yaw_means_hold(rx):
    rx.handle(local(2552 | 1024, pos=(1.0, 1.0, -1.0)), PEER, 0.0)
    assert rx.setpoint(np.zeros(3), 0.7, 0.01).yaw_rad is None


def test_body_frame_velocity_is_rotated_by_the_current_yaw(rx):
    rx.handle(local(1479, vel=(2.0, 0.0, -1.0), frame=8), PEER, 0.0)
    sp = rx.setpoint(np.zeros(3), math.pi / 2, 0.1)  # facing east: forward is east
    assert sp.velocity_ned == pytest.approx([0.0, 2.0, -1.0], abs=1e-12)
    assert sp.position_ned == pytest.approx([0.0, 0.2, -0.1], abs=1e-12)


def test_acceleration_is_feed_forward(rx):
    rx.handle(local(0b110000000000 | 0b111, vel=(1.0, 0, 0), acc=(0.2, 0.0, -0.1)), PEER, 0.0)
    sp = rx.setpoint(np.zeros(3), 0.0, 0.01)
    assert sp.acceleration_ned == pytest.approx([0.2, 0.0, -0.1])


# --- rejections -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("msg", "words"),
    [
        (local(2552, pos=(NAN, 0.0, -5.0)), "x is nan"),
        (local(2552, pos=(0.0, math.inf, -5.0)), "y is inf"),
        (local(2503, vel=(1.0, NAN, 0.0)), "vy is nan"),
        (local(2552, pos=(0.0, 0.0, -5.0), yaw=NAN), "yaw is nan"),
        (local(2552, frame=7), "frame 7"),
        (local(2552, frame=9), "frame 9"),
        (local(2552, frame=8), "BODY_NED"),
        (local(0b110000111111, acc=(1.0, 0.0, 0.0)), "acceleration-only"),
        (local(0b110111111111), "empty"),
        (local(2552 | 4096), "bits 12..15"),
        (local(0b110000000111 | 512), "force"),
        (local(2552, pos=(60_000.0, 0.0, -5.0)), "within"),
        (global_int(2552, 47.4, 8.5, 10.0, frame=11), "frame 11"),
        (global_int(2552 | 1, 47.4, 8.5, 10.0), "latitude / longitude"),
        (global_int(2552, 47.4, 8.5, NAN), "alt is nan"),
    ],
)
def test_bad_setpoints_are_rejected_not_applied(rx, msg, words):
    out = rx.handle(msg, PEER, 0.0)
    assert words in texts(out)
    assert rx.target is None and not rx.streaming(0.0)
    assert rx.rejected == 1 and rx.accepted == 0


def test_nan_in_ignored_fields_is_fine(rx):
    assert (
        rx.handle(
            local(2552, pos=(1.0, 2.0, -3.0), vel=(NAN,) * 3, acc=(NAN,) * 3, yaw_rate=NAN),
            PEER,
            0.0,
        )
        == []
    )
    assert rx.accepted == 1


def test_a_bad_setpoint_keeps_the_previous_target(rx):
    rx.handle(local(2552, pos=(1.0, 2.0, -3.0)), PEER, 0.0)
    rx.handle(local(2552, pos=(NAN, 2.0, -3.0)), PEER, 0.05)
    assert rx.target.position_ned == pytest.approx((1.0, 2.0, -3.0))
    assert rx.target.received_wall == 0.0


def test_the_same_refusal_is_reported_once_per_2_s(rx):
    bad = local(2552, pos=(NAN, 0.0, 0.0))
    reports = [bool(texts(rx.handle(bad, PEER, t))) for t in (0.0, 0.05, 1.0, 2.5)]
    assert reports == [True, False, False, True]
    assert rx.rejected == 4


def test_setpoints_for_someone_else_are_ignored(rx):
    assert rx.handle(local(2552, target=(2, 1)), PEER, 0.0) == []
    assert rx.handle(local(2552, target=(1, 2)), PEER, 0.0) == []
    assert rx.target is None and rx.rejected == 0
    rx.handle(local(2552, target=(0, 0)), PEER, 0.0)
    assert rx.target is not None


# --- global setpoints ---------------------------------------------------------------------------


def test_global_relative_alt_setpoint_is_placed_with_pymap3d(rx):
    lat, lon, _ = pymap3d.ned2geodetic(80.0, -60.0, 0.0, HOME.lat_deg, HOME.lon_deg, 488.0)
    rx.handle(global_int(2552, lat, lon, 15.0, frame=6, yaw=0.5), PEER, 0.0)
    n, e, d = rx.target.position_ned
    assert n == pytest.approx(80.0, abs=0.02) and e == pytest.approx(-60.0, abs=0.02)
    assert d == pytest.approx(-15.0)
    assert rx.target.yaw_rad == pytest.approx(0.5)


def test_global_amsl_setpoint_and_velocity_only(rx):
    rx.handle(global_int(2552, HOME.lat_deg, HOME.lon_deg, 500.0, frame=5), PEER, 0.0)
    assert rx.target.position_ned == pytest.approx((0.0, 0.0, -12.0), abs=0.01)
    receiver = OffboardReceiver()  # no home: velocities still work, positions do not
    receiver.handle(global_int(2503, 0.0, 0.0, 0.0, vel=(1.0, 2.0, 0.0)), PEER, 0.0)
    assert receiver.target.velocity == pytest.approx((1.0, 2.0, 0.0))
    out = receiver.handle(global_int(2552, 47.4, 8.5, 10.0), PEER, 0.1)
    assert "no home" in texts(out)


# --- the stream -----------------------------------------------------------------------------------


def test_streaming_timeout(rx):
    assert not rx.streaming(0.0)
    rx.handle(local(2552), PEER, 10.0)
    assert rx.streaming(10.0) and rx.streaming(10.99)
    assert not rx.streaming(11.01)
    rx.handle(local(2552), PEER, 11.5)
    assert rx.streaming(11.6)
    rx.loss_timeout_s = 0.2
    assert not rx.streaming(11.75)
    with pytest.raises(InvalidInputError, match="COM_OF_LOSS_T"):
        rx.loss_timeout_s = 0.0


def test_no_setpoint_no_reference(rx):
    assert rx.setpoint(np.zeros(3), 0.0, 0.01) is None
    rx.handle(local(2552), PEER, 0.0)
    with pytest.raises(InvalidInputError):
        rx.setpoint(np.array([NAN, 0.0, 0.0]), 0.0, 0.01)


def _limited():
    from mavlink_bridge.gcs.offboard import OffboardLimits

    rx = OffboardReceiver(home=HOME)
    rx.limits = OffboardLimits(
        xy_speed_m_s=12.0, up_speed_m_s=3.0, down_speed_m_s=1.5, accel_m_s2=3.0
    )
    return rx


def test_a_far_target_is_approached_within_the_speed_and_acceleration_limits():
    """A target 2 km away was handed to the controller as a step and flown at 16 m/s with
    MPC_XY_VEL_MAX 12: the reference now moves at <= 12 m/s, accelerates at <= 3 m/s^2 and
    stops on the target."""
    rx = _limited()
    rx.handle(local(2552, pos=(2000.0, 0.0, -10.0), vel=(NAN,) * 3), PEER, 0.0)
    dt = 0.004
    refs, vels = [], []
    for _ in range(round(200.0 / dt)):
        sp = rx.setpoint(np.zeros(3), 0.0, dt)
        refs.append(sp.position_ned.copy())
        vels.append(sp.velocity_ned.copy())
    refs, vels = np.array(refs), np.array(vels)
    speeds_xy = np.hypot(vels[:, 0], vels[:, 1])
    assert speeds_xy.max() == pytest.approx(12.0, abs=1e-9)
    assert np.abs(vels[:, 2]).max() <= 3.0 + 1e-9  # climbing to 10 m: up limit
    accel = np.linalg.norm(np.diff(vels, axis=0), axis=1) / dt
    assert accel.max() <= 3.0 * 1.0001 * math.sqrt(2)  # each group within a, two groups
    # the reference moves with its velocity, except in the step it lands on the target
    # (of each group: horizontal and vertical)
    moved = np.abs(np.diff(refs, axis=0) / dt - vels[1:]).max(axis=1)
    assert (moved > 1e-6).sum() <= 2
    np.testing.assert_allclose(refs[-1], [2000.0, 0.0, -10.0], atol=1e-9)
    np.testing.assert_allclose(vels[-1], 0.0, atol=1e-9)


def test_commanded_velocities_are_clipped_to_the_limits():
    rx = _limited()
    rx.handle(local(2503, vel=(20.0, 0.0, 5.0)), PEER, 0.0)
    sp = rx.setpoint(np.zeros(3), 0.0, 0.004)
    np.testing.assert_allclose(sp.velocity_ned, [12.0, 0.0, 1.5])


def test_the_vehicle_flies_a_far_offboard_target_within_mpc_xy_vel_max():
    """The whole loop in process (receiver -> guidance -> cascade -> plant): a target 2 km away
    is cruised at MPC_XY_VEL_MAX (12 m/s; 16 m/s before). The cascade overshoots the end of the
    reference's acceleration by ~1.3 m/s for about a second (no jerk limit: issue 13)."""
    from sim.quadrotor import QuadrotorSim
    from uautopilot.vehicles.quadrotor.stack import QuadrotorStack

    dt = 0.004
    stack = QuadrotorStack(HOME, dt)
    plant = QuadrotorSim(stack.params, substeps=4, ground_z_m=0.0)
    rx = _limited()
    x = np.zeros(12)
    stack.step(x, dt)
    g = stack.guidance
    g.set_armed(True)
    assert g.request_offboard()[0]
    rx.handle(local(2552, pos=(2000.0, 0.0, -10.0), vel=(NAN,) * 3), PEER, 0.0)
    speeds = []
    for _ in range(round(60.0 / dt)):
        u, _ = stack.step(x, dt, rx.setpoint)
        x = plant.step(x, u, dt)
        speeds.append(math.hypot(x[3], x[4]))
    cruise = np.array(speeds[round(10.0 / dt) :])
    assert np.abs(cruise - 12.0).max() < 0.05, (cruise.min(), cruise.max())
    assert max(speeds) < 13.5, max(speeds)


def test_a_target_outside_the_geofence_is_ignored_and_the_last_one_kept(rx):
    from uautopilot.mission.geofence import LocalFence
    from uautopilot.mission.model import FenceCircle, GeoFence

    circle = GeoFence(circles=(FenceCircle(HOME.lat_deg, HOME.lon_deg, 50.0),))
    rx.fence = LocalFence(circle, HOME, max_ver_dist_m=30.0)
    assert rx.handle(local(2552, pos=(30.0, 30.0, -10.0)), PEER, 0.0) == []  # 42 m: inside
    out = rx.handle(local(2552, pos=(40.0, 40.0, -10.0)), PEER, 0.1)  # 57 m
    assert "outside the geofence (outside inclusion circle 1 (50 m)): ignored" in texts(out)
    assert rx.target.position_ned == pytest.approx((30.0, 30.0, -10.0))
    assert rx.target.received_wall == 0.0  # not streaming on it: COM_OF_LOSS_T then holds
    # a height alone (z the only field used) is checked against GF_MAX_VER_DIST
    up = rx.handle(local(0b110111111011, pos=(NAN, NAN, -35.0), vel=(NAN,) * 3), PEER, 0.2)
    assert "35 m above home, over GF_MAX_VER_DIST 30 m" in texts(up)
    assert rx.rejected == 2
