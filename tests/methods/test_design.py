"""Desired closed loop designs against closed-form answers."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.design import (
    LinearDesign,
    companion,
    from_gain,
    lqr,
    place,
    reference_gain,
    uncontrollable_modes,
)
from uautopilot.methods.discretise import euler, zoh


@pytest.mark.parametrize(("q", "r", "T"), [(1.0, 1.0, 0.1), (4.0, 0.01, 0.05), (0.3, 2.0, 1.0)])
def test_scalar_integrator_dlqr_matches_closed_form_dare(q, r, T):
    # x+ = x + T u. DARE: P = q + P - P^2 T^2 / (r + T^2 P)  =>  T^2 P^2 - q T^2 P - q r = 0.
    P = (q + np.sqrt(q**2 + 4.0 * q * r / T**2)) / 2.0
    K_closed = T * P / (r + T**2 * P)
    d = lqr([[1.0]], [[T]], [[q]], r, dt=T)
    assert d.K[0, 0] == pytest.approx(K_closed, rel=1e-10)
    assert d.S[0, 0] == pytest.approx(P, rel=1e-10)
    assert d.A_d[0, 0] == pytest.approx(1.0 - T * K_closed, rel=1e-12)


@pytest.mark.parametrize("seed", range(5))
def test_lqr_equals_python_controls_dlqr(seed):
    # the Riccati solve is scipy's, as python-control's dlqr does it without slycot: the
    # reference peer for the gain, on random MIMO models and weights
    rng = np.random.default_rng(seed)
    n, p = 3 + seed % 3, 1 + seed % 2
    G, H = zoh(rng.normal(size=(n, n)), rng.normal(size=(n, p)), 0.05)
    M = rng.normal(size=(n, n))
    Q, R = M @ M.T + 0.1 * np.eye(n), np.diag(rng.uniform(0.5, 2.0, size=p))
    d = lqr(G, H, Q, R, dt=0.05)
    K, S, E = control.dlqr(G, H, Q, R)
    np.testing.assert_allclose(d.K, K, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(d.S, S, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(E), atol=1e-12)


def test_flight_processes_do_not_import_python_control():
    # python-control pulls in matplotlib, scipy.signal and scipy.stats (1.5-3 s at every
    # process start); the autopilot, the simulator and fly need only the Riccati solver
    import subprocess
    import sys

    code = (
        "import sys, mavlink_bridge.runtime, sim.server, sim.flight, uautopilot.cli.main;"
        "print(sorted(m for m in ('control', 'scipy.signal', 'matplotlib') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_continuous_limit_gives_sqrt_q_over_r():
    # x' = u with cost int(Q x^2 + R u^2): K = sqrt(Q / R). Discretise finely and weight by dt.
    Qc, Rc, dt = 9.0, 0.25, 1e-4
    G, H = euler([[0.0]], [[1.0]], dt)
    d = lqr(G, H, [[Qc * dt]], Rc * dt, dt=dt)
    assert d.K[0, 0] == pytest.approx(np.sqrt(Qc / Rc), rel=1e-3)
    Kc, _, _ = control.lqr([[0.0]], [[1.0]], [[Qc]], [[Rc]])
    assert Kc[0, 0] == pytest.approx(np.sqrt(Qc / Rc), rel=1e-12)


def test_lqr_mimo_solves_the_dare_and_fills_the_design():
    rng = np.random.default_rng(7)
    A = rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    G, H = zoh(A, B, 0.1)
    Q = np.diag([1.0, 2.0, 3.0, 4.0])
    R = np.diag([0.5, 2.0])
    d = lqr(G, H, Q, R, dt=0.1)
    S = scipy.linalg.solve_discrete_are(G, H, Q, R)
    K = np.linalg.solve(R + H.T @ S @ H, H.T @ S @ G)
    np.testing.assert_allclose(d.S, S, rtol=1e-8)
    np.testing.assert_allclose(d.K, K, rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(d.A_d, G - H @ d.K, atol=1e-14)
    np.testing.assert_array_equal(d.B_d, H)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(np.linalg.eigvals(d.A_d)))
    assert d.spectral_radius < 1.0
    assert d.method == "lqr" and d.dt == 0.1 and d.n_states == 4 and d.n_references == 2
    with pytest.raises(ValueError, match="read-only"):
        d.A_d[0, 0] = 1.0


def test_lqr_unstabilisable_raises_design_error_naming_the_mode():
    G = np.diag([0.5, 2.0])
    H = np.array([[1.0], [0.0]])
    with pytest.raises(DesignError, match=r"not stabilisable.*2") as err:
        lqr(G, H, np.eye(2), 1.0, dt=0.1)
    assert err.value.reason == "not_stabilisable"
    np.testing.assert_allclose(uncontrollable_modes(G, H, only_unstable=True), [2.0])


def test_lqr_undetectable_marginal_mode_raises():
    # integrator with zero state weight: the Riccati "solution" K = 0 leaves the pole at 1
    with pytest.raises(DesignError, match="detectable") as err:
        lqr([[1.0]], [[1.0]], [[0.0]], 1.0, dt=1.0)
    assert err.value.reason == "not_detectable"


def test_lqr_validates_weights():
    G, H = np.eye(2), np.array([[1.0], [1.0]])
    with pytest.raises(InvalidInputError, match="R"):
        lqr(G, H, np.eye(2), 0.0, dt=0.1)
    with pytest.raises(InvalidInputError, match="symmetric"):
        lqr(G, H, [[1.0, 0.5], [0.0, 1.0]], 1.0, dt=0.1)
    with pytest.raises(InvalidInputError, match="semidefinite"):
        lqr(G, H, np.diag([1.0, -1.0]), 1.0, dt=0.1)
    with pytest.raises(InvalidInputError, match="Q"):
        lqr(G, H, np.eye(3), 1.0, dt=0.1)
    with pytest.raises(InvalidInputError, match="H"):
        lqr(G, np.ones((3, 1)), np.eye(2), 1.0, dt=0.1)


def test_place_puts_eigenvalues_where_asked_siso():
    T = 0.1
    G, H = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], T)
    want = [0.5 + 0.2j, 0.5 - 0.2j]
    d = place(G, H, want, dt=T)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(want), atol=1e-12)
    # closed form: trace(G - H K) = 2 - T^2 k1 / 2 - T k2 = 1.0, det = 1 - T k2 + T^2 k1 / 2
    # = 0.29, so T^2 k1 = 0.29 and T k2 = 0.855
    np.testing.assert_allclose(d.K, [[0.29 / T**2, 0.855 / T]], rtol=1e-10)
    np.testing.assert_allclose(d.K[0], np.ravel(control.acker(G, H, want)), rtol=1e-9)
    assert d.method == "place"


def test_place_puts_eigenvalues_where_asked_mimo():
    rng = np.random.default_rng(11)
    G = rng.normal(size=(4, 4))
    H = rng.normal(size=(4, 2))
    want = [0.1, 0.2, 0.3 + 0.1j, 0.3 - 0.1j]
    d = place(G, H, want, dt=0.02)
    np.testing.assert_allclose(np.sort_complex(d.poles), np.sort_complex(want), atol=1e-9)


def test_place_rejects_uncontrollable_and_bad_poles():
    G = np.diag([0.5, 0.9])
    H = np.array([[1.0], [0.0]])
    with pytest.raises(DesignError, match="not controllable") as err:
        place(G, H, [0.1, 0.2], dt=0.1)
    assert err.value.reason == "uncontrollable"
    G2, H2 = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], 0.1)
    with pytest.raises(InvalidInputError, match="2 expected"):
        place(G2, H2, [0.1], dt=0.1)
    with pytest.raises(InvalidInputError, match="conjugate"):
        place(G2, H2, [0.1 + 0.2j, 0.3], dt=0.1)
    with pytest.raises(DesignError, match="repeated") as err:
        place(G2, H2, [0.5, 0.5], dt=0.1)
    assert err.value.reason == "placement_failed"


def test_companion_form_of_thesis_case_polynomial():
    d = companion([1.0, -0.2, 0.3], dt=1.0)  # thesis (4.35), (4.38)
    np.testing.assert_array_equal(d.A_d, [[0.0, 1.0], [-0.3, 0.2]])
    np.testing.assert_array_equal(d.B_d, [[0.0], [1.0]])
    np.testing.assert_allclose(np.abs(d.poles), [np.sqrt(0.3)] * 2, rtol=1e-12)
    np.testing.assert_allclose(np.sort(d.poles.imag), [-np.sqrt(0.29), np.sqrt(0.29)])
    assert d.K is None and d.method == "companion"
    # the characteristic polynomial of A_d is the one given
    np.testing.assert_allclose(np.poly(d.A_d), [1.0, -0.2, 0.3], atol=1e-14)


def test_from_gain_and_reference_gain():
    T = 0.1
    G, H = zoh([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], T)
    K = np.array([2.0, 3.0])  # 1-D accepted for one input
    d = from_gain(G, H, K, dt=T)
    np.testing.assert_allclose(d.A_d, G - H @ K.reshape(1, 2))
    N = reference_gain(d, [1.0, 0.0])
    x_ss = np.linalg.solve(np.eye(2) - d.A_d, d.B_d @ N @ [0.7])
    assert x_ss[0] == pytest.approx(0.7, rel=1e-12)
    with pytest.raises(InvalidInputError, match="K"):
        from_gain(G, H, np.ones((2, 2)), dt=T)
    with pytest.raises(DesignError, match="eigenvalue at 1") as err:
        reference_gain(LinearDesign(np.eye(2), np.ones((2, 1)), 0.1, "gain"), [1.0, 0.0])
    assert err.value.reason == "no_dc_gain"
    # a DesignError raised without a reason still carries the generic tag
    assert DesignError("no reason given").reason == "design"


def test_design_rejects_bad_dt():
    with pytest.raises(InvalidInputError, match="dt"):
        companion([1.0, 0.5], dt=0.0)
