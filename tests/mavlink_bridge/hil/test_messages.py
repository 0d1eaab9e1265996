"""The simulator -> autopilot state messages (mavlink_bridge.hil.messages) against independent
references (pymap3d, the ISA table), and every message through a real MAVLink encoder. The
attitude, atmosphere and geodesy they use are tested in tests/test_frames.py, test_atmosphere.py
and test_geodesy.py; the actuator mappings in test_quadrotor.py and test_f16_hil.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.hil.messages import (
    EARTH_FIELD_NED_GAUSS,
    SENSOR_FIELDS_ACCEL,
    SENSOR_FIELDS_AIRSPEED,
    SENSOR_FIELDS_ALL,
    SENSOR_FIELDS_BARO,
    SENSOR_FIELDS_GYRO,
    SENSOR_FIELDS_MAG,
    actuator_controls_message,
    decode_state,
    decode_state_from_hil_state,
    decode_state_payload,
    encode_hil_gps,
    encode_hil_sensor,
    encode_hil_state_quaternion,
    encode_odometry,
    encode_state_messages,
    measure,
    specific_force_body,
)
from tests.support.common import HOME
from uautopilot.atmosphere import isa_density, isa_pressure_pa, pressure_altitude_m
from uautopilot.errors import InvalidInputError
from uautopilot.frames import ned_to_body, wrap_angle
from uautopilot.geodesy import ned_to_geodetic

G = 9.81  # the thesis quadrotor's gravity (the plant passes its own)
EPS32 = 2.0**-24  # float32 unit roundoff: |fl(x) - x| <= EPS32 |x|


def _wire(msg):
    """Pack with a MAVLink 2 encoder and parse the bytes back with a fresh parser."""
    sender = mavlink.MAVLink(None, srcSystem=1, srcComponent=200)
    data = msg.pack(sender)
    parser = mavlink.MAVLink(None)
    out = parser.parse_buffer(data)
    assert out is not None and len(out) == 1, "the frame did not parse back"
    back = out[0]
    assert back.get_type() == msg.get_type()
    return back


def _random_states(n: int, seed: int, max_theta_deg: float = 85.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    x = np.empty((n, 12))
    x[:, 0:3] = rng.uniform(-2000.0, 2000.0, (n, 3))
    x[:, 3:6] = rng.uniform(-30.0, 30.0, (n, 3))
    x[:, 6] = rng.uniform(-math.pi, math.pi, n)
    x[:, 7] = np.radians(rng.uniform(-max_theta_deg, max_theta_deg, n))
    x[:, 8] = rng.uniform(-math.pi, math.pi, n)
    x[:, 9:12] = rng.uniform(-5.0, 5.0, (n, 3))
    return x


# --- positions (the geodesy itself: tests/test_geodesy.py) ----------------------------------


def test_hil_state_quaternion_position_against_pymap3d():
    x = np.zeros(12)
    x[0:3] = (250.0, -75.0, -40.0)
    msg = _wire(encode_hil_state_quaternion(1000, x, HOME))
    lat, lon, _ = ned_to_geodetic(250.0, -75.0, -40.0, HOME)
    assert msg.lat == round(lat * 1e7) and msg.lon == round(lon * 1e7)
    assert msg.alt == 528000  # (488 + 40) m in mm AMSL
    back = decode_state_from_hil_state(msg, HOME)
    # degE7 quantisation: 1.1 cm in latitude, 0.75 cm in longitude at 47 deg: half of that
    assert abs(back[0] - 250.0) < 0.006 and abs(back[1] + 75.0) < 0.004
    assert abs(back[2] + 40.0) < 1e-9


def test_hil_state_fallback_decode_within_quantisation():
    for x in _random_states(40, seed=4, max_theta_deg=80.0):
        back = decode_state_from_hil_state(_wire(encode_hil_state_quaternion(5, x, HOME)), HOME)
        assert np.all(np.abs(back[0:2] - x[0:2]) < 0.006)
        assert abs(back[2] - x[2]) <= 0.0005 + 1e-9  # mm
        assert np.all(np.abs(back[3:6] - x[3:6]) <= 0.005 + 1e-9)  # cm/s
        assert np.all(np.abs(wrap_angle(back[6:9] - x[6:9])) < 1e-5)
        np.testing.assert_allclose(back[9:12], x[9:12], rtol=EPS32)


# --- sensors ---------------------------------------------------------------------------------


def test_accelerometer_at_rest_level_reads_minus_g_in_frd():
    x = np.zeros(12)
    x[8] = 1.2  # yaw does not change a level reading
    msg = _wire(encode_hil_sensor(0, x, HOME, gravity_m_s2=G))
    np.testing.assert_allclose([msg.xacc, msg.yacc, msg.zacc], [0.0, 0.0, -G], rtol=EPS32)
    hs = _wire(encode_hil_state_quaternion(0, x, HOME, gravity_m_s2=G))
    assert (hs.xacc, hs.yacc, hs.zacc) == (0, 0, round(-G / 9.80665 * 1000))  # -1000 mG


def test_accelerometer_at_rest_tilted_is_gravity_in_body_closed_form():
    x = np.zeros(12)
    x[6], x[7] = math.radians(30.0), math.radians(-10.0)
    f = specific_force_body(x, (0.0, 0.0, 0.0), G)
    phi, th = x[6], x[7]
    expect = (
        G * math.sin(th),
        -G * math.sin(phi) * math.cos(th),
        -G * math.cos(phi) * math.cos(th),
    )
    np.testing.assert_allclose(f, expect, atol=1e-14)
    # free fall reads zero; climbing at 1 g reads 2 g
    assert np.allclose(specific_force_body(np.zeros(12), (0.0, 0.0, G), G), 0.0)
    assert np.allclose(specific_force_body(np.zeros(12), (0.0, 0.0, -G), G), (0, 0, -2 * G))


def test_gyro_and_magnetometer():
    x = np.zeros(12)
    x[9:12] = (0.1, -0.2, 0.3)
    msg = _wire(encode_hil_sensor(0, x, HOME))
    np.testing.assert_allclose([msg.xgyro, msg.ygyro, msg.zgyro], [0.1, -0.2, 0.3], rtol=EPS32)
    np.testing.assert_allclose([msg.xmag, msg.ymag, msg.zmag], EARTH_FIELD_NED_GAUSS, rtol=1e-6)
    x[8] = math.pi / 2  # heading east: the northward field points to the body's left (-y)
    msg = _wire(encode_hil_sensor(0, x, HOME))
    n, _, d = EARTH_FIELD_NED_GAUSS
    np.testing.assert_allclose([msg.xmag, msg.ymag, msg.zmag], [0.0, -n, d], atol=1e-7)


@pytest.mark.parametrize(
    ("alt_m", "p_hpa", "t_c"),
    # ICAO standard atmosphere table (geopotential altitude), hPa to 0.01
    [(0.0, 1013.25, 15.0), (500.0, 954.61, 11.75), (1000.0, 898.75, 8.5), (2000.0, 794.95, 2.0)],
)
def test_pressure_and_temperature_follow_the_standard_atmosphere(alt_m, p_hpa, t_c):
    x = np.zeros(12)
    x[2] = -(alt_m - HOME.alt_amsl_m)  # NED down from home
    msg = _wire(encode_hil_sensor(0, x, HOME))
    assert abs(msg.abs_pressure - p_hpa) < 0.01  # table rounding
    assert abs(msg.temperature - t_c) < 1e-4
    assert abs(msg.pressure_alt - alt_m) < 1e-3  # float32 of the altitude
    assert abs(pressure_altitude_m(isa_pressure_pa(alt_m)) - alt_m) < 1e-9


def test_diff_pressure_is_dynamic_pressure():
    x = np.zeros(12)
    x[3] = 10.0
    msg = _wire(encode_hil_sensor(0, x, HOME))
    q = 0.5 * isa_density(HOME.alt_amsl_m) * 10.0**2 / 100.0  # Pa -> hPa
    assert abs(msg.diff_pressure - q) < 1e-6


def test_fields_updated_bits():
    assert SENSOR_FIELDS_ALL == 0x1FFF  # the 13 HIL_SENSOR_UPDATED_* field bits
    assert SENSOR_FIELDS_ACCEL == 0b111 and SENSOR_FIELDS_GYRO == 0b111 << 3
    assert SENSOR_FIELDS_MAG == 0b111 << 6
    assert SENSOR_FIELDS_BARO == (1 << 9) | (1 << 11) | (1 << 12)
    assert SENSOR_FIELDS_AIRSPEED == 1 << 10
    assert _wire(encode_hil_sensor(0, np.zeros(12), HOME)).fields_updated == 0x1FFF
    some = SENSOR_FIELDS_ACCEL | SENSOR_FIELDS_GYRO
    msg = _wire(encode_hil_sensor(0, np.zeros(12), HOME, fields_updated=some))
    assert msg.fields_updated == 0x3F and msg.id == 0
    with pytest.raises(InvalidInputError, match="RESET"):
        encode_hil_sensor(0, np.zeros(12), HOME, fields_updated=1 << 31)


def test_hil_gps_fields():
    x = np.zeros(12)
    x[0:6] = (10.0, 20.0, -5.0, 0.0, 3.0, -0.5)  # flying east, climbing
    msg = _wire(encode_hil_gps(123, x, HOME))
    lat, lon, alt = ned_to_geodetic(10.0, 20.0, -5.0, HOME)
    assert (msg.fix_type, msg.satellites_visible, msg.id) == (3, 10, 0)
    assert (msg.lat, msg.lon, msg.alt) == (round(lat * 1e7), round(lon * 1e7), round(alt * 1e3))
    assert (msg.eph, msg.epv) == (100, 100)
    assert (msg.vel, msg.vn, msg.ve, msg.vd) == (300, 0, 300, -50)
    assert msg.cog == 9000  # east, centidegrees
    x[3:5] = (-1.0, -1.0)
    assert _wire(encode_hil_gps(1, x, HOME)).cog == 22500
    assert _wire(encode_hil_gps(1, np.zeros(12), HOME)).cog == 65535  # no course at rest


def test_integer_fields_saturate_instead_of_overflowing():
    x = np.zeros(12)
    x[3] = 400.0  # 40000 cm/s does not fit int16
    msg = _wire(encode_hil_state_quaternion(0, x, HOME))
    assert msg.vx == 32767
    assert _wire(encode_hil_gps(0, x, HOME)).vn == 32767


# --- ODOMETRY and measure ----------------------------------------------------------------------


def test_odometry_frames_and_unknown_covariance():
    msg = _wire(encode_odometry(77, _random_states(1, seed=5)[0]))
    assert msg.time_usec == 77
    assert msg.frame_id == mavlink.MAV_FRAME_LOCAL_NED == 1
    assert msg.child_frame_id == mavlink.MAV_FRAME_LOCAL_NED  # velocity given in NED
    assert all(math.isnan(v) for v in msg.pose_covariance + msg.velocity_covariance)
    assert msg.quality == 100


def test_decode_of_the_wire_equals_measure_bit_for_bit():
    for x in _random_states(300, seed=6, max_theta_deg=89.5):
        decoded = decode_state(_wire(encode_odometry(1, x)))
        m = measure(x)
        assert decoded.tobytes() == m.tobytes()
        # without the wire too: decode takes the fields as float32
        assert decode_state(encode_odometry(1, x)).tobytes() == m.tobytes()


def test_measure_is_within_float32_precision():
    for x in _random_states(300, seed=7, max_theta_deg=85.0):
        m = measure(x)
        for i in (0, 1, 2, 3, 4, 5, 9, 10, 11):  # a single float32 rounding each
            assert abs(m[i] - x[i]) <= EPS32 * abs(x[i])
        # attitude from a float32 quaternion: a few roundoffs, amplified by 1/cos(theta) in
        # phi and psi near the Euler singularity
        bound = 8.0 * EPS32 / math.cos(x[7])
        assert np.all(np.abs(wrap_angle(m[6:9] - x[6:9])) <= bound)
        assert np.abs(m[6:9] - x[6:9]).max() < 1e-5  # and not wrapped: x is in [-pi, pi]


def test_measure_wraps_yaw_into_minus_pi_pi():
    x = np.zeros(12)
    x[8] = 1.5 * math.pi
    assert abs(measure(x)[8] + 0.5 * math.pi) < 1e-7


def test_decode_body_frame_velocity():
    x = _random_states(1, seed=8)[0]
    msg = encode_odometry(1, x)
    vb = ned_to_body(x[3:6], *x[6:9])
    msg.child_frame_id = mavlink.MAV_FRAME_BODY_FRD
    msg.vx, msg.vy, msg.vz = vb
    np.testing.assert_allclose(decode_state(_wire(msg))[3:6], x[3:6], atol=1e-5)


def test_decode_state_refuses_bad_messages():
    good = encode_odometry(1, np.zeros(12))
    good.frame_id = mavlink.MAV_FRAME_BODY_FRD
    with pytest.raises(InvalidInputError, match="frame_id = 12"):
        decode_state(good)
    bad = encode_odometry(1, np.zeros(12))
    bad.vy = math.nan
    with pytest.raises(InvalidInputError, match=r"ODOMETRY\.vy is nan"):
        decode_state(bad)
    with pytest.raises(InvalidInputError, match="ODOMETRY message expected"):
        decode_state(encode_hil_gps(1, np.zeros(12), HOME))


def test_encoders_refuse_bad_state():
    x = np.zeros(12)
    x[4] = math.inf
    with pytest.raises(InvalidInputError, match="index 4"):
        encode_odometry(0, x)
    with pytest.raises(InvalidInputError, match=r"\(12,\) expected"):
        measure(np.zeros(11))
    with pytest.raises(InvalidInputError, match="time_usec"):
        encode_odometry(0.5, np.zeros(12))


def test_every_message_round_trips_through_the_encoder():
    x = _random_states(1, seed=10)[0]
    x[2] = -30.0
    for msg in (
        encode_hil_state_quaternion(2**40, x, HOME, (0.1, -0.2, 0.3)),
        encode_hil_sensor(2**40, x, HOME, (0.1, -0.2, 0.3)),
        encode_hil_gps(2**40, x, HOME),
        encode_odometry(2**40, x),
        actuator_controls_message(2**40, (0.1, 0.2, 0.3, 0.4), armed=True),
    ):
        back = _wire(msg)
        for name in msg.get_fieldnames():
            sent, got = getattr(msg, name), getattr(back, name)
            sent = list(sent) if isinstance(sent, list | tuple) else [sent]
            got = list(got) if isinstance(got, list | tuple) else [got]
            for a, b in zip(sent, got, strict=True):
                if isinstance(a, float):
                    assert (math.isnan(a) and math.isnan(b)) or b == float(np.float32(a)), name
                else:
                    assert a == b, name


def test_one_step_encoder_gives_the_single_encoders_messages_field_for_field():
    """encode_state_messages (the simulator's per-step call) shares work between the four
    messages; what it sends must be exactly what the four encoders give one by one."""
    mav = mavlink.MAVLink(None, 1, 200)
    rng = np.random.default_rng(12)
    for k, x in enumerate(_random_states(40, seed=11)):
        x[2] = -rng.uniform(0.0, 300.0)
        accel = tuple(rng.normal(0.0, 3.0, 3).tolist())
        airspeed = None if k % 3 else float(rng.uniform(0.0, 20.0))
        gps = k % 2 == 0
        kw = {"gravity_m_s2": 9.81, "airspeed_mps": airspeed}
        t = 4000 * k
        want = [encode_hil_sensor(t, x, HOME, accel, **kw, fields_updated=0x1F)]
        if gps:
            want.append(encode_hil_gps(t, x, HOME))
        want.append(encode_hil_state_quaternion(t, x, HOME, accel, **kw))
        want.append(encode_odometry(t, x))
        got = encode_state_messages(t, x, HOME, accel, **kw, gps=gps, fields_updated=0x1F)
        assert [m.get_type() for m in got] == [m.get_type() for m in want]
        assert [m.pack(mav) for m in got] == [m.pack(mav) for m in want]
        for a, b in zip(got, want, strict=True):
            assert repr(a.to_dict()) == repr(b.to_dict())  # unrounded fields too (NaN-safe)
    with pytest.raises(InvalidInputError, match="fields_updated"):
        encode_state_messages(0, np.zeros(12), HOME, fields_updated=1 << 20)
    with pytest.raises(InvalidInputError, match="NaN or Inf"):
        encode_state_messages(0, np.full(12, math.nan), HOME)


def test_state_from_the_odometry_payload_equals_decode_state_bit_for_bit():
    """The simulator link decodes ODOMETRY's bytes directly (decode_state_payload): the same
    state as decode_state of the decoded message, and None exactly where decode_state refuses."""
    assert mavlink.MAVLink_odometry_message.unpacker.format.startswith("<Qfff4fffffff21f21fBB")
    size = mavlink.MAVLink_odometry_message.unpacker.size
    mav = mavlink.MAVLink(None, 1, 200)

    def payload(msg):
        raw = msg.pack(mav)
        return raw[10 : 10 + raw[1]].ljust(size, b"\x00")  # MAVLink 2 strips trailing zeros

    for x in _random_states(50, seed=21):
        msg = encode_odometry(123456, x)
        assert decode_state_payload(payload(msg)).tobytes() == decode_state(msg).tobytes()
        msg.child_frame_id = mavlink.MAV_FRAME_BODY_FRD
        want = decode_state(decode_frame(msg.pack(mav)))
        assert decode_state_payload(payload(msg)).tobytes() == want.tobytes()
    zero = encode_odometry(0, np.zeros(12))
    zero.quality = 0  # the payload ends in zeros: stripped on the wire, padded back
    assert decode_state_payload(payload(zero)).tobytes() == decode_state(zero).tobytes()
    for field, value in (("frame_id", 8), ("child_frame_id", 3), ("vy", math.nan)):
        bad = encode_odometry(0, np.zeros(12))
        setattr(bad, field, value)
        assert decode_state_payload(payload(bad)) is None
        with pytest.raises(InvalidInputError):
            decode_state(decode_frame(bad.pack(mav)))
