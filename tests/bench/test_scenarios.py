"""The scenario suite's references (bench.bench_scenarios): what they are said to be."""

import numpy as np
import pytest

from bench.bench_scenarios import RAMP_S, circle, figure_eight, min_snap, snap_path


def test_min_snap_passes_its_points_at_rest_at_the_ends_and_is_smooth():
    pts = np.array([[0.0, 0.0], [2.0, 1.0], [3.0, -1.0], [5.0, 0.0]])
    times = np.array([0.0, 1.0, 2.5, 4.0])
    path = min_snap(pts, times)
    for t, p in zip(times, pts, strict=True):
        np.testing.assert_allclose(path(t)[0], p, atol=1e-9)
    for t in (times[0], times[-1]):
        np.testing.assert_allclose(path(t)[1:], 0.0, atol=1e-8)  # velocity, accel, jerk
    for t in times[1:-1]:  # position to jerk continuous across the joins
        np.testing.assert_allclose(path(t - 1e-7), path(t + 1e-7), atol=1e-4)


@pytest.mark.parametrize("make", [lambda: circle(5.0, 5.0), figure_eight, snap_path])
def test_reference_velocity_and_acceleration_are_the_position_s_derivatives(make):
    ref = make()
    h = 1e-4
    for t in (0.5, RAMP_S + 0.3, 7.1):
        before, now, after = ref(t - h), ref(t), ref(t + h)
        v = (after.position_ned - before.position_ned) / (2 * h)
        a = (after.velocity_ned - before.velocity_ned) / (2 * h)
        np.testing.assert_allclose(now.velocity_ned, v, atol=1e-5)
        np.testing.assert_allclose(now.acceleration_ned, a, atol=1e-4)


def test_the_circle_is_flown_at_its_speed_and_radius_after_the_ramp():
    ref = circle(5.0, 5.0)
    centre = np.array([-5.0, 0.0, -10.0])
    for t in np.linspace(RAMP_S, ref.duration_s, 7):
        sp = ref(t)
        assert np.linalg.norm(sp.position_ned - centre) == pytest.approx(5.0, abs=1e-9)
        assert np.linalg.norm(sp.velocity_ned) == pytest.approx(5.0, abs=1e-9)
        assert np.linalg.norm(sp.acceleration_ned) == pytest.approx(5.0, abs=1e-9)  # v^2 / r
