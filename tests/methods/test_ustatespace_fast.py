"""The cheap per-step paths of the U-state-space inversion give what the array arithmetic gives.

``invert`` solves a 1 x 1 row on Python floats and skips the clip when no bounds are given;
``UStateSpaceController`` builds its ``last`` StepInfo only when asked. These tests hold them to
the numpy expressions of eq. (4.21) bit for bit (signs of zero included) and to a fresh
``invert`` call on the same numbers.
"""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.methods.design import companion
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel, invert


def _bits(a: np.ndarray) -> tuple:
    a = np.asarray(a)
    return a.shape, a.dtype, a.tobytes()


def test_scalar_row_equals_the_array_expressions_of_eq_4_21():
    rng = np.random.default_rng(11)
    values = [*rng.normal(size=300).tolist(), 0.0, -0.0, 1e-300, -1e300]
    for _ in range(2000):
        x_d, l0, gain = (float(rng.choice(values)) for _ in range(3))
        if abs(gain) <= 1e-12:
            continue
        lo, hi = sorted(rng.normal(size=2).tolist()) if rng.random() < 0.5 else (-np.inf, np.inf)
        xa, la, ga = np.array([x_d]), np.array([l0]), np.array([[gain]])
        target = xa - la
        u = np.array([target[0] / gain])
        if not np.isfinite(u).all():
            continue
        u_c = np.clip(u, lo, hi)
        inv = invert(xa, la, ga, u_min=lo, u_max=hi)
        assert _bits(inv.u_unbounded) == _bits(u)
        assert _bits(inv.u) == _bits(u_c)
        assert _bits(inv.residual) == _bits(target - ga @ u_c)
        assert _bits(inv.saturated) == _bits(u_c != u)
        assert inv.method == "scalar" and inv.condition == 1.0


def test_unbounded_mimo_skips_the_clip_without_changing_the_answer():
    rng = np.random.default_rng(12)
    for _ in range(200):
        m, p = rng.integers(1, 5, size=2)
        l1 = rng.normal(size=(m, p)) + 3.0 * np.eye(m, p)
        l0, x_d = rng.normal(size=m), rng.normal(size=m)
        free = invert(x_d, l0, l1)
        wide = invert(x_d, l0, l1, u_min=-np.inf, u_max=np.inf)  # the clip is taken here
        for name in ("u", "u_unbounded", "residual", "saturated"):
            assert _bits(getattr(free, name)) == _bits(getattr(wide, name)), name
            assert not getattr(free, name).flags.writeable


def _controller(lambda1_buffer: np.ndarray) -> UStateSpaceController:
    # x1(k+1) = x1 + x2, x2(k+1) = 0.9 x2 + lambda1 u: invert row 2 (x2)
    model = UStateSpaceModel(
        n_states=2,
        n_inputs=1,
        rows=(1,),
        lambda0=lambda x: np.array([0.9 * x[1]]),
        lambda1=lambda x: lambda1_buffer,  # the same array every step
    )
    return UStateSpaceController(model, companion([1.0, -1.0, 0.25], dt=0.1), u_min=-2.0)


def test_last_is_built_from_the_step_it_describes():
    buffer = np.array([[0.5]])
    ctrl = _controller(buffer)
    assert ctrl.last is None
    x, ref = np.array([1.0, -0.5]), np.zeros(2)
    u = ctrl.step(x, ref, 0.1)
    info = ctrl.last
    assert info is ctrl.last  # built once
    x_d = ref + ctrl.design.A_d @ (x - ref)
    want = invert(x_d[[1]], [0.9 * x[1]], buffer, u_min=-2.0)
    assert _bits(info.x_d) == _bits(x_d)
    assert _bits(info.u) == _bits(want.u) and _bits(u) == _bits(want.u)
    assert _bits(info.residual) == _bits(want.residual)
    assert _bits(info.saturated) == _bits(want.saturated)
    assert info.lambda1[0, 0] == 0.5 and info.method == "scalar"
    for arr in (info.x_d, info.lambda0, info.lambda1, info.u, info.residual, info.saturated):
        assert not arr.flags.writeable
    # the command is the caller's: writing it changes neither last nor the next step
    u[0] = 99.0
    assert info.u[0] == want.u[0]
    buffer[0, 0] = 0.25  # the model's buffer changes; the StepInfo already built keeps 0.5
    assert info.lambda1[0, 0] == 0.5
    second = ctrl.step(x, ref, 0.1)
    assert ctrl.last is not info and ctrl.last.lambda1[0, 0] == 0.25
    assert second[0] == max(2.0 * want.u_unbounded[0], -2.0)  # half the gain: twice the input
    ctrl.reset()
    assert ctrl.last is None


def test_failed_step_keeps_the_previous_last():
    buffer = np.array([[0.5]])
    ctrl = _controller(buffer)
    ctrl.step(np.array([1.0, -0.5]), np.zeros(2), 0.1)
    before = ctrl.last
    buffer[0, 0] = 0.0  # lambda1 = 0: InversionError, nothing committed
    with pytest.raises(ArithmeticError):
        ctrl.step(np.array([0.0, 0.3]), np.zeros(2), 0.1)
    assert ctrl.last is before
