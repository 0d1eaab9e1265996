"""The F-16 autopilot's U-state-space loops (pure core, no JSBSim).

The model is JSBSim's f16 linearised at 180 m/s, 3,750 m AMSL (sim.f16.linearise over
Edwards, 3,048 m above home), rounded to 4-5 significant figures, with the negligible
cross-couplings of the longitudinal and lateral blocks and the trim's tiny lateral offsets set
to zero so that the closed forms below hold to rounding.
"""

import math

import numpy as np
import pytest

from uautopilot.errors import InvalidInputError, InversionError
from uautopilot.methods.design import lqr
from uautopilot.methods.discretise import zoh
from uautopilot.thesis.cases import f16_case3 as c3
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.autopilot import (
    F16Autopilot,
    F16Gains,
    F16Limits,
    F16Setpoint,
    RowInversion,
    case3_loop,
)
from uautopilot.vehicles.f16.model import G0, F16LinearModel

DT = 0.01
HOME_ALT = 702.0


def model() -> F16LinearModel:
    a = np.zeros((10, 10))
    b = np.zeros((10, 4))
    # longitudinal: airspeed alpha theta q | altitude (rows, columns 0-3 and 9)
    a[0, [0, 1, 2, 3]] = [-0.0290, 0.7847, -9.7857, -0.16837]
    a[1, [0, 1, 3]] = [-0.00060007, -0.82057, 0.93521]
    a[2, 3] = 1.0
    a[3, [0, 1, 3]] = [0.00020911, -0.46973, -0.94229]
    a[9, [1, 2]] = [-180.0, 180.0]
    # lateral: beta phi p psi r (rows/columns 4-8)
    a[4, [4, 5, 6, 8]] = [-0.26305, 0.054327, 0.037488, -0.99408]
    a[5, [6, 8]] = [1.0, 0.037710]
    a[6, [4, 6, 8]] = [-27.680, -5.9328, 19.580]
    a[7, 8] = 1.0007
    a[8, [4, 6, 8]] = [7.9498, -0.24306, -10.235]
    # inputs aileron elevator rudder throttle
    b[0] = [4.9307, 1.6126, 0.0, 12.115]
    b[1] = [0.11984, 0.018294, 0.0, -0.0025380]
    b[3] = [0.065231, -3.9213, 0.0, -0.13303]
    b[4] = [-0.0073465, 0.0, 0.011294, 0.0]
    b[6] = [16.004, 0.0, 1.8901, 0.0]
    b[8] = [0.80939, 0.0, -0.97827, 0.0]
    alpha0 = 0.037692
    x_trim = [180.0, alpha0, alpha0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, HOME_ALT + 3048.0]
    return F16LinearModel(
        A=a, B=b, x_trim=x_trim, u_trim=[0.0, -0.048087, 0.0, 0.2579], mass_kg=9357.6
    )


LON = [0, 1, 2, 3, 9]
LAT = [4, 5, 6, 8]


class LinearPlant:
    """The linear model itself as the plant (ZOH at DT): longitudinal and lateral blocks."""

    def __init__(self, m: F16LinearModel, x: np.ndarray) -> None:
        self.m = m
        self.G_lon, self.H_lon = zoh(m.A[np.ix_(LON, LON)], m.B[LON], DT)
        self.G_lat, self.H_lat = zoh(m.A[np.ix_(LAT, LAT)], m.B[LAT], DT)
        self.x = np.array(x, dtype=float)  # the 10 linear states
        self.psi = 0.0

    def step(self, u: np.ndarray) -> None:
        m, x = self.m, self.x
        du = u - m.u_trim
        x[LON] = m.x_trim[LON] + self.G_lon @ (x[LON] - m.x_trim[LON]) + self.H_lon @ du
        x[LAT] = m.x_trim[LAT] + self.G_lat @ (x[LAT] - m.x_trim[LAT]) + self.H_lat @ du

    def state(self) -> np.ndarray:
        """The autopilot's state vector of the linear state (level flight north)."""
        V, alpha, theta, q, beta, phi, p, _psi, r, alt = self.x
        gamma = theta - alpha
        course = _psi + beta
        s = np.zeros(S.N_STATE)
        s[S.D] = -(alt - HOME_ALT)
        s[S.VN] = V * math.cos(gamma) * math.cos(course)
        s[S.VE] = V * math.cos(gamma) * math.sin(course)
        s[S.VD] = -V * math.sin(gamma)
        s[S.PHI], s[S.THETA], s[S.PSI] = phi, theta, _psi
        s[S.P], s[S.Q], s[S.R] = p, q, r
        s[S.AIRSPEED], s[S.ALPHA], s[S.BETA] = V, alpha, beta
        s[S.ALT], s[S.AGL] = alt, alt - HOME_ALT
        s[S.FUEL] = 1000.0
        s[S.NZ] = 1.0
        return s


# --- thesis ch. 4 case III with the same controller family ------------------------------------


def test_case3_reproduced_with_the_f16_row_inversion():
    loop = case3_loop()
    # A_d = G - H K matches the printed A_d (4.45) to 1e-3 (docs/thesis.md §4.3)
    assert np.abs(loop.design.A_d - c3.A_D_PRINTED).max() < 1e-3
    mags = np.sort(np.abs(loop.design.poles))
    assert mags[0] == pytest.approx(0.7455, abs=1e-4)
    assert mags[-1] == pytest.approx(0.9116, abs=1e-4)
    # lambda1 of the alpha row is H[1] = -0.045 (the printed 1 is a typo)
    assert loop.lambda1[0, 0] == pytest.approx(-0.045, abs=1e-12)
    x = np.array(c3.X0, dtype=float)
    for _ in range(100):
        x_d = loop.desired(x, np.zeros(4))
        inv = loop.solve(x, x_d)
        fast, _ = loop.solve_rows(
            loop.desired_rows(x, np.zeros(1)), x, None, np.array([-np.inf]), np.array([np.inf]), 0
        )
        assert float(inv.u[0]) == pytest.approx(float(-(c3.K @ x)[0]), abs=1e-12)
        assert float(fast[0]) == pytest.approx(float(inv.u[0]), abs=1e-12)
        x_next = c3.G @ x + c3.H @ inv.u
        # inverting the alpha row makes the whole loop A_d (thesis eq. (4.46))
        np.testing.assert_allclose(x_next, loop.design.A_d @ x, atol=1e-12)
        x = x_next
    assert np.abs(x).max() < 0.2  # regulated from alpha = 12


def test_row_inversion_keeps_the_priority_row_when_an_input_saturates():
    rng = np.random.default_rng(3)
    G = np.eye(3) + 0.01 * rng.normal(size=(3, 3))
    H = 0.01 * rng.normal(size=(3, 2))
    design = lqr(G, H, np.eye(3), np.eye(2), dt=DT)
    loop = RowInversion(G, H, design, (0, 2), x0=np.ones(3), u0=np.array([0.1, -0.2]))
    x = np.array([1.5, 0.7, 0.2])
    x_d = loop.desired(x - np.ones(3), np.ones(3))
    u, sat = loop.solve_rows(x_d[[0, 2]], x, None, np.full(2, -np.inf), np.full(2, np.inf), 0)
    assert not sat.any()
    np.testing.assert_allclose(u, loop.solve(x, x_d).u, atol=1e-12)
    np.testing.assert_allclose(u - loop.u0, -design.K @ (x - np.ones(3)), atol=1e-9)
    # bound the second input below its solution: it is clipped, row 0 is still met exactly
    hi = np.array([np.inf, u[1] - 0.5])
    u2, sat2 = loop.solve_rows(x_d[[0, 2]], x, None, np.full(2, -np.inf), hi, 0)
    assert sat2.tolist() == [False, True] and u2[1] == hi[1]
    row0 = loop.lambda0(x)[0] + loop.lambda1[0] @ u2
    assert row0 == pytest.approx(x_d[0], abs=1e-12)


def test_a_singular_lambda1_is_refused_at_construction():
    G = np.eye(2)
    H = np.array([[0.0, 0.0], [1.0, 2.0]])  # row 0 cannot be moved
    design = lqr(np.eye(2) * 0.9, np.eye(2), np.eye(2), np.eye(2), dt=DT)
    with pytest.raises(InversionError):
        RowInversion(G, H, design, (0, 1))


# --- the autopilot on its own linear model: exactly the designed loop ---------------------------


def test_on_the_linear_model_the_longitudinal_error_follows_a_d_exactly():
    m = model()
    ap = F16Autopilot(m, dt=DT)
    x = m.x_trim.copy()
    x[0] += 2.0  # airspeed
    x[1] += 0.02  # alpha ...
    x[2] += 0.02  # ... and theta: the flight path stays level
    x[3] += 0.01  # q
    plant = LinearPlant(m, x)
    h0 = 3048.0
    sp = F16Setpoint(180.0, -h0, 0.0)
    errors = []
    for _ in range(300):
        u = ap.step(plant.state(), sp, DT)
        errors.append(ap.last.lon_error)
        plant.step(u)
    e = np.array(errors)
    # the reference is the trim: the error is the state's deviation (and the integrals)
    np.testing.assert_allclose(e[0, :4], [2.0, 0.02, 0.0, 0.01], atol=1e-9)
    A_d = ap.lon_design.A_d
    # e(k+1) = A_d e(k): the row inversion is the LQR loop on this model
    worst = max(np.abs(e[k + 1] - A_d @ e[k]).max() for k in range(len(e) - 1))
    assert worst < 1e-9
    assert np.abs(e[-1, :5]).max() < 0.2 * np.abs(e[0, :5]).max()
    assert ap.lon_design.spectral_radius < 1.0


def test_on_the_linear_model_the_lateral_error_follows_a_d_exactly():
    m = model()
    ap = F16Autopilot(m, dt=DT, limits=F16Limits(bank_rate_max=100.0))
    x = m.x_trim.copy()
    x[5] = 0.1  # bank
    x[6] = 0.05  # roll rate
    plant = LinearPlant(m, x)
    errors = []
    for _ in range(200):
        course = math.atan2(plant.state()[S.VE], plant.state()[S.VN])
        u = ap.step(plant.state(), F16Setpoint(180.0, -3048.0, course), DT)
        assert ap.last.bank_cmd == 0.0  # wings level wanted: the reference is zero
        errors.append(ap.last.lat_error)
        np.testing.assert_allclose(ap.last.lat_error, plant.x[LAT], atol=1e-15)
        plant.step(u)
    e = np.array(errors)
    worst = max(np.abs(e[k + 1] - ap.lat_design.A_d @ e[k]).max() for k in range(len(e) - 1))
    assert worst < 1e-12
    assert abs(e[-1, 1]) < 0.01 * 0.1


# --- limits ---------------------------------------------------------------------------------


def test_bank_is_limited_and_slewed():
    m = model()
    ap = F16Autopilot(m, dt=DT)
    plant = LinearPlant(m, m.x_trim.copy())
    banks = []
    for _ in range(500):
        u = ap.step(plant.state(), F16Setpoint(180.0, -3048.0, math.pi), DT)  # turn round
        banks.append(ap.last.bank_cmd)
        plant.step(u)
    banks = np.array(banks)
    assert np.abs(banks).max() == pytest.approx(math.radians(60.0), abs=1e-12)
    assert np.abs(np.diff(banks)).max() <= math.radians(20.0) * DT + 1e-12


def test_throttle_stays_at_or_below_mil_unless_the_afterburner_is_allowed():
    m = model()
    for allow, top in ((False, 0.5), (True, 1.0)):
        ap = F16Autopilot(m, dt=DT)
        plant = LinearPlant(m, m.x_trim.copy())
        throttles = []
        for _ in range(200):
            u = ap.step(plant.state(), F16Setpoint(230.0, -3048.0, 0.0, 0.0, allow), DT)
            throttles.append(u[S.THROTTLE])
            plant.step(u)
        assert max(throttles) == pytest.approx(top, abs=1e-12)  # pinned at the limit
        assert min(throttles) >= 0.0


def test_the_pitch_rate_is_clipped_to_the_load_factor_limit():
    m = model()
    limits = F16Limits(nz_max=1.2, climb_max=math.radians(30.0))
    ap = F16Autopilot(m, dt=DT, limits=limits, gains=F16Gains(pull_up_g=5.0))
    plant = LinearPlant(m, m.x_trim.copy())
    q_hi = (G0 / 180.0) * (1.2 - 1.0)
    clipped = 0
    for _ in range(300):
        u = ap.step(plant.state(), F16Setpoint(180.0, -5000.0, 0.0), DT)  # climb 2 km
        if ap.last.q_limited:
            clipped += 1
            assert ap.last.q_desired > q_hi * 0.9
        V, gamma = plant.x[0], plant.x[2] - plant.x[1]
        plant.step(u)
        assert plant.x[3] <= (G0 / V) * (1.2 - math.cos(gamma)) + 1e-9  # the model's next q
    assert clipped > 0


# --- bad inputs -----------------------------------------------------------------------------


def test_bad_inputs_are_refused_with_a_reason():
    m = model()
    ap = F16Autopilot(m, dt=DT)
    x = LinearPlant(m, m.x_trim.copy()).state()
    sp = F16Setpoint(180.0, -3048.0, 0.0)
    bad = x.copy()
    bad[S.ALPHA] = math.nan
    with pytest.raises(InvalidInputError, match="NaN or Inf"):
        ap.step(bad, sp, DT)
    with pytest.raises(InvalidInputError, match=r"designed for dt = 0\.01"):
        ap.step(x, sp, 0.02)
    with pytest.raises(InvalidInputError, match="F16Setpoint expected"):
        ap.step(x, np.zeros(4), DT)
    with pytest.raises(InvalidInputError, match="down_m"):
        F16Setpoint(180.0, math.nan, 0.0)
    with pytest.raises(InvalidInputError, match="airspeed_m_s"):
        F16Setpoint(-5.0, -3000.0, 0.0)
    with pytest.raises(InvalidInputError, match="F16LinearModel expected"):
        F16Autopilot(np.eye(4), dt=DT)
    with pytest.raises(InvalidInputError, match="bank_max"):
        F16Limits(bank_max=math.radians(85.0))
    with pytest.raises(InvalidInputError, match="nz_min < 1 g < nz_max"):
        F16Limits(nz_max=0.9)
