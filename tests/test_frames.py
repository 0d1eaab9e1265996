"""uautopilot.frames: the angle wrap's convention, ZYX Euler <-> quaternion against scipy, the
rotation body -> NED."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from uautopilot.errors import InvalidInputError
from uautopilot.frames import (
    body_to_ned,
    euler_to_quaternion,
    ned_to_body,
    quaternion_to_euler,
    rotate_to_body,
    rotate_to_ned,
    rotation_body_to_ned,
    rotation_rows,
    wrap_angle,
)

PI = math.pi


def _random_attitudes(n, seed, max_theta_deg=89.0):
    rng = np.random.default_rng(seed)
    att = np.empty((n, 3))
    att[:, 0] = rng.uniform(-PI, PI, n)
    att[:, 1] = np.radians(rng.uniform(-max_theta_deg, max_theta_deg, n))
    att[:, 2] = rng.uniform(-PI, PI, n)
    return att


# --- wrap ------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("angle", "wrapped"),
    [
        (PI, PI),  # (-pi, pi]: pi stays
        (-PI, PI),  # -pi goes to pi
        (3 * PI, PI),
        (-3 * PI, PI),
        (2 * PI, 0.0),
        (0.5, 0.5),
        (-0.5, -0.5),
        (PI + 0.5, -PI + 0.5),
        (-PI - 0.5, PI - 0.5),
        (0, 0.0),  # an int
    ],
)
def test_wrap_convention_at_the_boundaries(angle, wrapped):
    got = wrap_angle(angle)
    assert type(got) is float
    assert got == pytest.approx(wrapped, abs=4 * math.ulp(PI))
    assert -PI < got <= PI


def test_wrap_is_exact_inside_the_range():
    rng = np.random.default_rng(1)
    for a in rng.uniform(-PI, PI, 1000).tolist():
        assert wrap_angle(a) == a  # bit for bit: no (a + pi) - pi rounding
    assert math.copysign(1.0, wrap_angle(-0.0)) == -1.0
    assert wrap_angle(math.nextafter(PI, 4.0)) == math.nextafter(PI, 4.0) - 2 * PI
    assert wrap_angle(math.nextafter(-PI, 0.0)) == math.nextafter(-PI, 0.0)


def test_wrap_of_nan_and_inf_is_nan():
    assert math.isnan(wrap_angle(math.nan))
    assert math.isnan(wrap_angle(math.inf))
    assert math.isnan(wrap_angle(-math.inf))
    with np.errstate(invalid="ignore"):
        out = wrap_angle(np.array([math.nan, math.inf, -math.inf, 1.0]))
    assert np.isnan(out[:3]).all() and out[3] == 1.0


def test_wrap_of_arrays_equals_the_scalar_wrap_bit_for_bit():
    rng = np.random.default_rng(2)
    a = np.concatenate(
        [
            rng.uniform(-50.0, 50.0, 5000),
            [PI, -PI, 3 * PI, -3 * PI, 2 * PI, 0.0, -0.0, 1e300, -1e300, 5e-324],
            np.nextafter(PI, [0.0, 4.0]),
            np.nextafter(-PI, [0.0, -4.0]),
        ]
    )
    out = wrap_angle(a)
    assert out.shape == a.shape
    expected = np.array([wrap_angle(float(v)) for v in a])
    assert out.tobytes() == expected.tobytes()
    assert ((out > -PI) & (out <= PI)).all()
    rows = wrap_angle(a[:12].reshape(3, 4))  # any shape
    assert rows.tobytes() == expected[:12].reshape(3, 4).tobytes()


def test_wrap_equals_ieee_remainder_with_minus_pi_moved():
    rng = np.random.default_rng(3)
    for a in rng.uniform(-1e4, 1e4, 2000).tolist():
        r = math.remainder(a, 2 * PI)
        assert wrap_angle(a) == (PI if r == -PI else r)


def test_wrap_in_degrees():
    assert wrap_angle(180.0, 360.0) == 180.0
    assert wrap_angle(-180.0, 360.0) == 180.0
    assert wrap_angle(540.0, 360.0) == 180.0
    assert wrap_angle(-190.0, 360.0) == 170.0
    assert wrap_angle(359.5, 360.0) == pytest.approx(-0.5, abs=1e-12)


# --- Euler angles <-> quaternion -------------------------------------------------------------


def test_quaternion_matches_scipy_and_round_trips_across_random_attitudes():
    for phi, theta, psi in _random_attitudes(500, seed=1):
        q = euler_to_quaternion(phi, theta, psi)
        ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_quat(scalar_first=True)
        ref = ref if ref[0] >= 0 else -ref
        np.testing.assert_allclose(q, ref, atol=1e-15)
        assert q[0] >= 0.0
        assert abs(np.linalg.norm(q) - 1.0) < 1e-15
        back = quaternion_to_euler(*q)
        np.testing.assert_allclose(wrap_angle(np.array(back) - (phi, theta, psi)), 0.0, atol=1e-9)


def test_quaternion_to_euler_matches_scipy_on_random_rotations():
    rotations = Rotation.random(500, random_state=4)
    for rot in rotations:
        x, y, z, w = rot.as_quat()
        psi, theta, phi = rot.as_euler("ZYX")
        got = quaternion_to_euler(w, x, y, z)
        np.testing.assert_allclose(wrap_angle(np.array(got) - (phi, theta, psi)), 0.0, atol=1e-9)
        # a quaternion of any norm and either sign: the same rotation
        again = quaternion_to_euler(-3.0 * w, -3.0 * x, -3.0 * y, -3.0 * z)
        np.testing.assert_allclose(again, got, atol=1e-12)


def test_quaternion_to_euler_ranges_and_gimbal_lock():
    phi, theta, psi = quaternion_to_euler(0.0, 1.0, 0.0, 0.0)  # 180 deg roll
    assert phi == pytest.approx(PI) and theta == 0.0 and psi == 0.0
    _, theta, _ = quaternion_to_euler(*euler_to_quaternion(0.1, PI / 2, 0.3))
    assert theta == pytest.approx(PI / 2, abs=1e-7)  # asin clamped, no NaN
    assert not math.isnan(sum(quaternion_to_euler(*euler_to_quaternion(0.1, -PI / 2, 0.3))))


@pytest.mark.parametrize(
    "q", [(0.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0), (math.inf, 0, 0, 0)]
)
def test_zero_or_non_finite_quaternion_is_refused(q):
    with pytest.raises(InvalidInputError, match="quaternion"):
        quaternion_to_euler(*q)


# --- rotation body -> NED --------------------------------------------------------------------


def test_rotation_matches_scipy_and_is_standard_zyx():
    rng = np.random.default_rng(5)
    for phi, theta, psi in _random_attitudes(200, seed=6):
        rot = Rotation.from_euler("ZYX", [psi, theta, phi])
        v = rng.normal(size=3)
        np.testing.assert_allclose(body_to_ned(v, phi, theta, psi), rot.apply(v), atol=1e-14)
        np.testing.assert_allclose(ned_to_body(v, phi, theta, psi), rot.inv().apply(v), atol=1e-14)
        r = rotation_rows(phi, theta, psi)
        np.testing.assert_allclose(np.reshape(r, (3, 3)), rot.as_matrix(), atol=1e-15)
        assert rotate_to_ned(r, v) == body_to_ned(v, phi, theta, psi)
        assert rotate_to_body(r, v) == ned_to_body(v, phi, theta, psi)


def test_rotation_of_rows_is_the_scalar_rotation_entry_for_entry():
    att = _random_attitudes(50, seed=7)
    r = rotation_body_to_ned(att)
    assert r.shape == (50, 3, 3)
    for a, ri in zip(att, r, strict=True):
        assert ri.ravel().tolist() == list(rotation_rows(*a))
    np.testing.assert_array_equal(rotation_body_to_ned(att[0]), r[0])
    np.testing.assert_allclose(
        r @ np.transpose(r, (0, 2, 1)), np.broadcast_to(np.eye(3), r.shape), atol=1e-15
    )


@pytest.mark.parametrize(
    "bad", [np.zeros(4), np.zeros((2, 2)), np.zeros((1, 2, 3)), [0.0, math.nan, 0.0]]
)
def test_rotation_refuses_bad_attitudes(bad):
    with pytest.raises(InvalidInputError, match="attitude"):
        rotation_body_to_ned(bad)
