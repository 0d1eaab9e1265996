"""Thesis ch. 5 case studies 5.4.2 (linear) and 5.4.3 (nonlinear): the single-loop quadrotor.

The design and controller are :mod:`uautopilot.vehicles.quadrotor.thesis_single_loop` (one 12-state
LQR at hover, Ts = 0.05 s, the listing's Q and R; the vz, p, q, r rows inverted). This module
runs them from the thesis's initial state and reports what docs/thesis.md §5.4 and §5.5 say is
reproducible.

Initial state, thesis z up to our NED. The thesis starts from
[0 0 -1 0 0 0 45deg 45deg 45deg 0 0 0] in a z-up frame: z = -1 is 1 m *below* the target.
In NED (z down) 1 m below is z = +1, so ``X0_NED`` has z = +1 (the faithful conversion; the
opposite sign would be 1 m above). The measured motor range confirms it: from z = +1 the linear
loop's motors span 35.48-82.26 V^2 (docs/thesis.md §5.4: 35.5-82.3); from z = -1 they would span
-0.51-46.27 V^2 (climbing needs more collective than descending). The thesis does not fix its
x/y axes, so the sign of the three 45 deg angles in FRD is a choice; we keep +45 deg. On the
linear model every one of the eight sign choices gives the same time and motor range (the
loop is symmetric), and on the nonlinear plant torque priority converges from all eight.

Which plant the 5.4.2 figures hold on: the linear discrete model x(k+1) = G x + H (u - u_hover).
There the position is within 2 cm from 2.55 s on and the motors span 35.48-82.26 V^2. The same
linear-variant controller (u = u_hover - K x) on the nonlinear plant also converges but its
motors span 39.1-82.3 V^2 and it settles at 2.80 s: the 35.5 V^2 minimum is the linear model's.

5.4.3 on the nonlinear plant (the corrected (5.17) integrated by RK4, inputs clamped to
[0, 100] V^2, as ``sim.quadrotor.QuadrotorSim`` does): inverting the Euler-discretised rows
asks for 110-146 V^2 at the start (the tilted thrust must hold the weight and climb), a naive
per-motor clamp puts all four motors at 100 V^2, the roll/pitch/yaw differentials are lost, the
vehicle tumbles and falls; torque-priority allocation keeps the differentials, levels the
vehicle and converges (within 2 cm from 2.70 s on).

The nonlinear plant here (:func:`nonlinear_plant_step`) is the simulator's integration rule
written out on ``dynamics.derivative`` (the core must not import ``sim``); the tests check that
it matches ``QuadrotorSim`` step for step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError, InversionError
from uautopilot.thesis.report import ReportRow
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.dynamics import N_STATE, POS, THETA, derivative
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams
from uautopilot.vehicles.quadrotor.thesis_single_loop import (
    Model,
    Saturation,
    ThesisSingleLoopController,
    ThesisSingleLoopDesign,
    thesis_single_loop_design,
)

__all__ = [
    "N_STEPS",
    "POSITION_TOL_M",
    "TUMBLE_PITCH_RAD",
    "X0_NED",
    "X0_THESIS_ZUP",
    "Ch5Run",
    "diverged",
    "linear_plant_step",
    "nonlinear_plant_step",
    "report_rows",
    "settle_time",
    "simulate_linear",
    "simulate_nonlinear",
]

_DEG45 = 45.0 * math.pi / 180.0
#: Thesis initial state (5.4.2, 5.4.3) in the thesis's z-up frame, as printed.
X0_THESIS_ZUP = (0.0, 0.0, -1.0, 0.0, 0.0, 0.0, _DEG45, _DEG45, _DEG45, 0.0, 0.0, 0.0)
#: The same state in NED: 1 m below the target is z = +1 (see the module docstring).
X0_NED = (0.0, 0.0, 1.0, 0.0, 0.0, 0.0, _DEG45, _DEG45, _DEG45, 0.0, 0.0, 0.0)
#: Simulated samples: 10 s at Ts = 0.05 s.
N_STEPS = 200
#: "Within 2 cm" of docs/thesis.md §5.4 (m), on the Euclidean position error.
POSITION_TOL_M = 0.02
#: A nonlinear run stops as tumbled when |pitch| reaches this (rad): near 90 deg the Euler
#: rates of (5.16) are undefined and the plant cannot be integrated further.
TUMBLE_PITCH_RAD = math.radians(80.0)
#: RK4 substeps per control period of the nonlinear plant (as QuadrotorSim's default).
SUBSTEPS = 4


@dataclass(frozen=True, eq=False)
class Ch5Run:
    """One simulation from x0.

    t (K+1,) s; x (K+1, 12) states (NED); u (K, 4) commands sent to the plant (V^2);
    u_inverted (K, 4) the unbounded row inversion; u_lqr (K, 4) u_hover - K x(k) (the linear
    state feedback at the same state, for comparison). K < n_steps when the run stopped
    early: ``stopped`` then says why ("tumbled", or the InversionError message), else "".
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    u_inverted: np.ndarray
    u_lqr: np.ndarray
    stopped: str = ""

    @property
    def position_error_m(self) -> np.ndarray:
        """(K+1,) Euclidean distance to the origin (m)."""
        return np.linalg.norm(self.x[:, POS], axis=1)


def linear_plant_step(design: ThesisSingleLoopDesign, x: np.ndarray, u: np.ndarray):
    """The linear discrete model of 5.4.2: x(k+1) = G x + H (u - u_hover) (thesis (5.31))."""
    return design.G @ x + design.H @ (u - design.u_hover)


def nonlinear_plant_step(
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    params: QuadrotorParams = THESIS_QUADROTOR,
    substeps: int = SUBSTEPS,
) -> np.ndarray:
    """The nonlinear plant: u clamped to [u_min, u_max], held over dt, ``substeps`` RK4 steps
    of the corrected (5.17) (``dynamics.derivative``), still air, no ground, instant motors.
    """
    if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
        raise InvalidInputError(f"substeps = {substeps!r}: give an integer >= 1")
    s = finite_array(x, "x", (N_STATE,))
    cmd = np.clip(finite_array(u, "u", (4,)), params.u_min_v2, params.u_max_v2)
    h = float(dt) / substeps
    for _ in range(substeps):
        k1 = derivative(s, cmd, params)
        k2 = derivative(s + 0.5 * h * k1, cmd, params)
        k3 = derivative(s + 0.5 * h * k2, cmd, params)
        k4 = derivative(s + h * k3, cmd, params)
        s = s + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    return s


def _run(ctrl: ThesisSingleLoopController, plant, x0, n_steps: int, guard: bool) -> Ch5Run:
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        raise InvalidInputError(f"n_steps = {n_steps!r}: give an integer >= 1")
    design = ctrl.design
    x = finite_array(x0, "x0", (N_STATE,)).copy()
    ref = np.zeros(N_STATE)
    xs, us, uinv, ulqr = [x.copy()], [], [], []
    stopped = ""
    for _ in range(n_steps):
        if guard and abs(x[THETA]) >= TUMBLE_PITCH_RAD:
            stopped = "tumbled"
            break
        try:
            u = ctrl.step(x, ref, design.dt)
        except InversionError as exc:  # the loop has lost control authority: an outcome
            stopped = str(exc)
            break
        assert ctrl.last is not None
        us.append(u)
        uinv.append(np.array(ctrl.last.u_inverted))
        ulqr.append(design.u_hover - design.K @ x)
        x = plant(x, u)
        xs.append(x.copy())
    k = len(us)
    empty = np.zeros((0, 4))
    return Ch5Run(
        t=design.dt * np.arange(k + 1),
        x=np.array(xs),
        u=np.array(us) if k else empty,
        u_inverted=np.array(uinv) if k else empty,
        u_lqr=np.array(ulqr) if k else empty,
        stopped=stopped,
    )


def simulate_linear(
    saturation: Saturation = "none",
    *,
    n_steps: int = N_STEPS,
    x0=X0_NED,
    design: ThesisSingleLoopDesign | None = None,
) -> Ch5Run:
    """5.4.2: the linear-variant controller on the linear discrete model (no plant clamp).

    design: the 5.4.2 design (built by ``thesis_single_loop_design()`` when None).
    """
    design = thesis_single_loop_design() if design is None else design
    ctrl = ThesisSingleLoopController(design, model="linear", saturation=saturation)
    return _run(ctrl, lambda x, u: linear_plant_step(design, x, u), x0, n_steps, guard=False)


def simulate_nonlinear(
    saturation: Saturation = "torque_priority",
    *,
    model: Model = "nonlinear",
    n_steps: int = N_STEPS,
    x0=X0_NED,
    substeps: int = SUBSTEPS,
    design: ThesisSingleLoopDesign | None = None,
) -> Ch5Run:
    """5.4.3: the controller (``model`` variant, ``saturation``) on the nonlinear plant.

    Stops early (``stopped`` = "tumbled") when |pitch| reaches 80 deg. design: as for
    :func:`simulate_linear`; the plant has the design's parameters (true parameters).
    """
    design = thesis_single_loop_design() if design is None else design
    ctrl = ThesisSingleLoopController(design, model=model, saturation=saturation)
    params, ts = design.params, design.dt
    return _run(
        ctrl,
        lambda x, u: nonlinear_plant_step(x, u, ts, params, substeps),
        x0,
        n_steps,
        guard=True,
    )


def settle_time(run: Ch5Run, tol: float = POSITION_TOL_M) -> float:
    """First time (s) from which the position error stays below ``tol`` to the end of the run.

    inf when the last sample is not within ``tol`` (or the run stopped early).
    """
    inside = run.position_error_m < tol
    if run.stopped or not inside[-1]:
        return math.inf
    outside = np.flatnonzero(~inside)
    first = 0 if outside.size == 0 else int(outside[-1]) + 1
    return float(run.t[first])


def diverged(run: Ch5Run) -> bool:
    """True when the run stopped early (tumbled, lost authority) or ended farther from the
    origin than it started."""
    err = run.position_error_m
    return bool(run.stopped) or bool(err[-1] > err[0])


def report_rows() -> list[ReportRow]:
    """Reproduced numbers of thesis 5.4.2 and 5.4.3 (docs/thesis.md §5.4, §5.5)."""
    s = "ch5 quadrotor"
    design = thesis_single_loop_design()
    lin = simulate_linear(design=design)
    lin_on_nl = simulate_nonlinear("none", model="linear", design=design)
    clamp = simulate_nonlinear("clamp", design=design)
    tp = simulate_nonlinear("torque_priority", design=design)
    tp_u = tp.u
    excursion = float(
        max(np.max(tp_u - design.params.u_max_v2), np.max(design.params.u_min_v2 - tp_u), 0.0)
    )
    first = clamp.u[0]
    at_bound = int(np.sum((first == design.params.u_min_v2) | (first == design.params.u_max_v2)))
    nl_note = (
        f"the same loop (u = u_hover - K x) on the nonlinear plant: {lin_on_nl.u.min():.2f}-"
        f"{lin_on_nl.u.max():.2f} V^2, within 2 cm from {settle_time(lin_on_nl):.2f} s; the "
        "figure is the linear model's"
    )
    return [
        ReportRow(
            s,
            "hover input per motor (V^2)",
            "-",
            40.875,
            float(design.u_hover[0]),
            1e-9,
            "m g / (4 k cm); docs/thesis.md §5.1: sum 163.5 V^2",
        ),
        ReportRow(
            s,
            "5.4.2 max |u inverted - (u_hover - K x)| (V^2)",
            "(5.41)",
            0.0,
            float(np.max(np.abs(lin.u_inverted - lin.u_lqr))),
            1e-12,
            "vz, p, q, r rows of G x + H (u - u_hover), Ts = 0.05 s, listing Q and R",
        ),
        ReportRow(
            s,
            "5.4.2 time to |pos| < 2 cm, linear model (s)",
            "about 3 (Fig. 5.6 plot)",
            3.0,
            settle_time(lin),
            0.5,
            f"docs/thesis.md §5.4: about 3 s; we measure {settle_time(lin):.2f} s from z = +1 m "
            "NED (thesis z = -1 m, z up)",
        ),
        ReportRow(
            s,
            "5.4.2 min motor input, linear model (V^2)",
            "Fig. 5.5 plot",
            35.5,
            float(lin.u.min()),
            0.1,
            "docs/thesis.md §5.4: 35.5-82.3 V^2; " + nl_note,
        ),
        ReportRow(
            s,
            "5.4.2 max motor input, linear model (V^2)",
            "Fig. 5.5 plot",
            82.3,
            float(lin.u.max()),
            0.1,
        ),
        ReportRow(
            s,
            "5.4.3 naive clamp diverges (1 = yes)",
            "-",
            1.0,
            float(diverged(clamp)),
            0.0,
            f"nonlinear plant; |pos| = {clamp.position_error_m[-1]:.1f} m after "
            f"{clamp.t[-1]:.1f} s{' (' + clamp.stopped + ')' if clamp.stopped else ''}",
        ),
        ReportRow(
            s,
            "5.4.3 naive clamp: motors at a bound at k = 0",
            "-",
            4.0,
            float(at_bound),
            0.0,
            "all four saturate: the torque differentials are lost",
        ),
        ReportRow(
            s,
            "5.4.3 torque priority: final |pos| after 10 s (m)",
            "-",
            0.0,
            float(tp.position_error_m[-1]),
            POSITION_TOL_M,
            "converges (docs/thesis.md §5.5)",
        ),
        ReportRow(
            s,
            "5.4.3 torque priority: time to |pos| < 2 cm (s)",
            "as linear (Fig. 5.9 plot)",
            3.0,
            settle_time(tp),
            0.5,
            "the thesis: 'the same performance as ... the linear case'",
        ),
        ReportRow(
            s,
            "5.4.3 torque priority: motor input outside [0, 100] (V^2)",
            "0 <= u <= 100",
            0.0,
            excursion,
            0.0,
        ),
    ]
