"""The thesis's own single-loop 12-state quadrotor design (thesis sections 5.4.2 and 5.4.3).

One discrete LQR on the whole hover linearisation gives the desired closed loop
x_d(k+1) = A_d x(k) (thesis eqs. (5.34), (5.39)); the four rows the motors act on directly
(vz, p, q, r: the rows where H is nonzero) are inverted for the four squared motor voltages
(thesis eqs. (5.40)-(5.41) linear, (5.45)-(5.46) nonlinear). Position, velocity in x and y and
the attitude are not inverted: they follow through the plant, steered by the gains of K that
sit in the inverted rows. This is not the production flight controller (that is the cascade of
:mod:`uautopilot.vehicles.quadrotor.cascade`); it is the thesis's design, kept as a case study.

What is reproduced, and the departures from the printed text (docs/thesis.md §5.4):

- True parameters (``THESIS_QUADROTOR``). The printed B (5.30) and H (5.33) come from the
  listing's "Ixx = 5-3" typo (2 kg m^2) and its Ts = 0.5 s (H = 0.5 B); we use the intended
  inertias.
- The hover linearisation of the corrected (5.17) (``dynamics.hover_linearisation``): the
  tilt columns are +/- g. The listing puts (k cm / m) * sum(v^2) = 0.24 there, evaluated at
  v = 1 V instead of the hover voltage.
- Ts = 0.05 s (the text of 5.4.1), not the listing's 0.5 s: at 0.5 s the loop diverges on the
  nonlinear model. Forward Euler, as the listing does (G = I + Ts A, H = Ts B).
- The listing's weights as it runs them: Q = diag(4, 4, 25, 0.1, 0.1, 0.1, 0.04 x 6) (it
  writes Q(4,4) = v_max = 0.1, not its square inverse) and R = (1/10)^2 I = 0.01 I.
- NED, z down, where the thesis has z up: the vz row of H is -k cm Ts / m per V^2.
- The four rows are solved together as one 4x4 system
  (:func:`uautopilot.methods.ustatespace.invert`);
  the listing's mixer that turns the four row solutions into motor inputs is not the inverse
  of the torque rows (docs/thesis.md §5.3), and its lambda1 is the continuous B, not Ts B.

The linear variant (``model="linear"``) inverts the rows of x(k+1) = G x + H (u - u_hover):
lambda0 = G[rows] x - H[rows] u_hover, lambda1 = H[rows]. Since A_d = G - H K and H[rows] is
invertible, it returns u = u_hover - K (x - x_ref) exactly (to rounding).

The nonlinear variant (``model="nonlinear"``) inverts the Euler-discretised corrected (5.17),
x(k+1) = x + Ts (drift(x) + input_matrix(x) u): lambda0 = (x + Ts drift(x))[rows],
lambda1 = Ts input_matrix(x)[rows] (thesis (5.45)-(5.46), with the thrust-axis and
gyroscopic-sign corrections of ``dynamics``). At the 45 deg start the vz row needs far more
collective than the motors have, and a per-motor clamp then loses the torque differentials
(docs/thesis.md §5.5); ``saturation="torque_priority"`` keeps them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.design import LinearDesign, lqr
from uautopilot.methods.discretise import euler
from uautopilot.methods.ustatespace import StepInfo, UStateSpaceController, UStateSpaceModel
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.allocation import Allocation, TorquePriorityAllocator
from uautopilot.vehicles.quadrotor.dynamics import (
    N_INPUT,
    N_STATE,
    PHI,
    PSI,
    RATE,
    STATE_NAMES,
    THETA,
    VEL,
    VZ,
    P,
    Q,
    R,
    drift,
    hover_input,
    hover_linearisation,
    input_matrix,
    wrench_from_inputs,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams

__all__ = [
    "ACTUATED_ROWS",
    "LISTING_Q_DIAG",
    "LISTING_R",
    "THESIS_TS",
    "Model",
    "Saturation",
    "SingleLoopStep",
    "ThesisSingleLoopController",
    "ThesisSingleLoopDesign",
    "thesis_single_loop_design",
]

#: Sample time of thesis 5.4.1 (s). The listing's Ts = 0.5 s diverges on the nonlinear model.
THESIS_TS = 0.05
#: Diagonal of the listing's Q over [x y z vx vy vz phi theta psi p q r]:
#: (1/0.5)^2, (1/0.5)^2, (1/0.2)^2, v_max = 0.1 (x3, not squared in the listing), (1/5)^2 (x6).
LISTING_Q_DIAG = (4.0, 4.0, 25.0, 0.1, 0.1, 0.1, 0.04, 0.04, 0.04, 0.04, 0.04, 0.04)
#: The listing's input weight per motor, (1/v_max)^2 with v_max = 10 (R = 0.01 I).
LISTING_R = 0.01
#: The rows the motors act on directly (H nonzero): vz, p, q, r (thesis (5.37)-(5.38)).
ACTUATED_ROWS = (VZ, P, Q, R)

Model = Literal["linear", "nonlinear"]
Saturation = Literal["none", "clamp", "torque_priority"]
_MODELS = ("linear", "nonlinear")
_SATURATIONS = ("none", "clamp", "torque_priority")


def _frozen(arr) -> np.ndarray:
    out = np.array(arr, dtype=float, copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class ThesisSingleLoopDesign:
    """The 12-state hover design of thesis 5.4.2.

    params: the vehicle the design is for. dt: sample time (s).
    A, B: continuous hover linearisation (12, 12), (12, 4) (deviations from hover, NED).
    G, H: its Euler discretisation at dt (thesis (5.31)).
    Q, R: the LQR weights. loop: the desired closed loop A_d = G - H K (thesis (5.39)).
    u_hover: (4,) squared voltages at hover (V^2). rows: the inverted (actuated) rows.
    """

    params: QuadrotorParams
    dt: float
    A: np.ndarray
    B: np.ndarray
    G: np.ndarray
    H: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    loop: LinearDesign
    u_hover: np.ndarray
    rows: tuple[int, ...]

    @property
    def K(self) -> np.ndarray:
        """(4, 12) LQR gain, u = u_hover - K x."""
        assert self.loop.K is not None
        return self.loop.K

    @property
    def A_d(self) -> np.ndarray:
        """(12, 12) desired closed loop G - H K."""
        return self.loop.A_d


def thesis_single_loop_design(
    params: QuadrotorParams = THESIS_QUADROTOR,
    dt: float = THESIS_TS,
    *,
    q_diag=LISTING_Q_DIAG,
    r_weight: float = LISTING_R,
) -> ThesisSingleLoopDesign:
    """Build the 5.4.2 design: hover linearisation at yaw 0, Euler at ``dt``, discrete LQR.

    q_diag: the 12 diagonal entries of Q; r_weight: R = r_weight I (per motor, per V^4).

    Raises InvalidInputError (bad params, dt, weights) or DesignError (the rows where H is
    nonzero are not (vz, p, q, r), or H[rows] is singular, or the LQR fails).
    """
    if not isinstance(params, QuadrotorParams):
        raise InvalidInputError(
            f"params: {type(params).__name__} given, a QuadrotorParams expected"
        )
    A, B = hover_linearisation(params)  # thesis (5.28)-(5.30), corrected: +/- g tilt columns
    G, H = euler(A, B, dt)  # thesis (5.31), the listing's A_Hov = I + Ts A, B_Hov = Ts B
    q = np.diag(finite_array(q_diag, "q_diag", (N_STATE,)))
    r_value = float(finite_array(r_weight, "r_weight", ()))
    r = r_value * np.eye(N_INPUT)
    loop = lqr(G, H, q, r, dt=dt)  # thesis (5.39): A_d = G - H K
    rows = tuple(int(i) for i in np.flatnonzero(np.any(H != 0.0, axis=1)))
    if rows != ACTUATED_ROWS:
        raise DesignError(
            f"the rows where H is nonzero are {rows}, but the single loop inverts (vz, p, q, r) "
            f"= {ACTUATED_ROWS}; these parameters do not give the thesis's input structure",
            reason="design",
        )
    if np.linalg.cond(H[list(rows)]) > 1e12:
        raise DesignError(
            "H[vz, p, q, r] is singular: the four motors cannot set collective and the three "
            "torques independently (check arm length, thrust and drag-torque coefficients)",
            reason="uncontrollable",
        )
    return ThesisSingleLoopDesign(
        params=params,
        dt=float(loop.dt),
        A=_frozen(A),
        B=_frozen(B),
        G=_frozen(G),
        H=_frozen(H),
        Q=_frozen(q),
        R=_frozen(r),
        loop=loop,
        u_hover=_frozen(hover_input(params)),
        rows=rows,
    )


@dataclass(frozen=True, eq=False)
class SingleLoopStep:
    """What one step of :class:`ThesisSingleLoopController` computed.

    u_inverted: (4,) the exact solution of the four row equations (V^2, unbounded).
    u: (4,) the command returned (after saturation). saturated: u differs from u_inverted.
    inversion: the U-state-space step (x_d, lambda0, lambda1, residual).
    allocation: the torque-priority allocation (``saturation="torque_priority"``) or None.
    """

    u_inverted: np.ndarray
    u: np.ndarray
    saturated: bool
    inversion: StepInfo
    allocation: Allocation | None = None


class ThesisSingleLoopController:
    """Thesis 5.4.2 / 5.4.3: invert the vz, p, q, r rows for x_d(k+1) = x_ref + A_d (x - x_ref).

    ``step(state, setpoint, dt) -> u`` (the project's Controller signature): state (12,) NED,
    setpoint (12,) the reference state (usually zeros: hover at the origin), dt must be the
    design's. Returns the four squared motor voltages (V^2).

    model: "linear" (rows of G x + H (u - u_hover)) or "nonlinear" (rows of the
        Euler-discretised corrected (5.17)).
    saturation: "none" (the inverted u as is), "clamp" (each motor clipped to
        [u_min, u_max]: the naive clamp of 5.4.3) or "torque_priority"
        (:class:`~uautopilot.vehicles.quadrotor.allocation.TorquePriorityAllocator` on the wrench of
        the inverted u).

    The reference must be a hover equilibrium at the design's heading: any position, zero
    velocity, roll, pitch, yaw and body rates. (The single loop's position gains are those of
    the yaw-0 linearisation; it does not rotate them with the heading, the cascade does.)
    """

    def __init__(
        self,
        design: ThesisSingleLoopDesign,
        *,
        model: Model = "linear",
        saturation: Saturation = "none",
    ) -> None:
        if not isinstance(design, ThesisSingleLoopDesign):
            raise InvalidInputError(
                f"design: {type(design).__name__} given, a ThesisSingleLoopDesign expected "
                "(build one with thesis_single_loop_design())"
            )
        if model not in _MODELS:
            raise InvalidInputError(f"model: {model!r} given, one of {_MODELS} expected")
        if saturation not in _SATURATIONS:
            raise InvalidInputError(
                f"saturation: {saturation!r} given, one of {_SATURATIONS} expected"
            )
        self.design = design
        self.model: Model = model
        self.saturation: Saturation = saturation
        self._allocator = (
            TorquePriorityAllocator(design.params) if saturation == "torque_priority" else None
        )
        self._u_model = self._row_model()
        self.inner = UStateSpaceController(self._u_model, design.loop, form="tracking")
        self.last: SingleLoopStep | None = None

    @property
    def dt(self) -> float:
        """The design's sample time (s); the only dt ``step`` accepts."""
        return self.design.dt

    def _row_model(self) -> UStateSpaceModel:
        d = self.design
        rows = list(d.rows)
        if self.model == "linear":
            g_rows = np.array(d.G[rows])
            h_rows = np.array(d.H[rows])
            offset = h_rows @ d.u_hover

            # thesis (5.40): x(k+1)[rows] = G[rows] x + H[rows] (u - u_hover)
            def lambda0(x):
                return g_rows @ x - offset

            def lambda1(x):
                return h_rows

        else:
            params, ts = d.params, d.dt

            # thesis (5.45): Euler step of the corrected (5.17), x + Ts (drift + input_matrix u)
            def lambda0(x):
                return x[rows] + ts * drift(x, params)[rows]

            def lambda1(x):
                return ts * input_matrix(x, params)[rows]

        return UStateSpaceModel(
            n_states=N_STATE,
            n_inputs=N_INPUT,
            rows=tuple(rows),
            lambda0=lambda0,
            lambda1=lambda1,
            state_names=STATE_NAMES,
        )

    def reset(self) -> None:
        """Forget the last step (the loop has no other memory)."""
        self.inner.reset()
        self.last = None

    @staticmethod
    def _check_setpoint(setpoint) -> np.ndarray:
        ref = finite_array(setpoint, "setpoint (reference state x_ref)", (N_STATE,))
        moving = [VEL.start, VEL.start + 1, VEL.start + 2, PHI, THETA, PSI]
        moving += list(range(RATE.start, RATE.stop))
        bad = [STATE_NAMES[i] for i in moving if ref[i] != 0.0]
        if bad:
            raise InvalidInputError(
                f"setpoint: {', '.join(bad)} nonzero; the single loop regulates to a hover "
                "equilibrium at heading 0 (give a position, and zero velocity, attitude and "
                "rates), or use the cascade to fly other references"
            )
        return ref

    def step(self, state, setpoint, dt: float) -> np.ndarray:
        """Return the four squared voltages (V^2) for this period.

        Raises InvalidInputError (shape, NaN/Inf, dt not the design's, a non-hover reference)
        or InversionError (lambda1 singular: the thrust axis is horizontal).
        """
        ref = self._check_setpoint(setpoint)
        u_inv = self.inner.step(state, ref, dt)  # thesis (5.41) / (5.46): 4x4 solve
        info = self.inner.last
        assert info is not None
        allocation = None
        if self.saturation == "clamp":
            p = self.design.params
            u = np.clip(u_inv, p.u_min_v2, p.u_max_v2)
            saturated = bool(np.any(u != u_inv))
        elif self.saturation == "torque_priority":
            assert self._allocator is not None
            allocation = self._allocator.allocate(wrench_from_inputs(u_inv, self.design.params))
            u = np.array(allocation.u, dtype=float)
            saturated = bool(allocation.saturated)
        else:
            u = np.array(u_inv, dtype=float)
            saturated = False
        self.last = SingleLoopStep(
            u_inverted=_frozen(u_inv),
            u=_frozen(u),
            saturated=saturated,
            inversion=info,
            allocation=allocation,
        )
        return u
