"""The F-16 autopilot: U-state-space control designed on JSBSim's own linearisation (pure).

``F16Autopilot(model, dt=...).step(state, setpoint, dt) -> command`` (the project's controller
signature): the state of :mod:`uautopilot.vehicles.f16.state`, an :class:`F16Setpoint` (airspeed,
altitude, course), the command [aileron, elevator, rudder, throttle].

The method is the thesis's (ch. 4, eqs. (4.14)-(4.21)), the same as its case III on the
linearised F-16 (:func:`case3_loop` rebuilds that case with this module's :class:`RowInversion`):

1. A discrete model x(k+1) = x0 + G (x - x0) + H (u - u0) [+ E (w - w0)] from the continuous
   linearisation at a trim (zero-order hold at the control period).
2. A desired closed loop from LQR (``uautopilot.methods.design.lqr``), A_d = G - H K, on the
   tracking
   error e = x - x_ref (augmented with integrators where a steady offset must vanish):
   x_d(k+1) = x_ref(k+1) + A_d e(k) (thesis eq. (4.14) in tracking form).
3. The command is the solution of the model's rows for x_d (thesis eqs. (4.20), (4.21),
   ``uautopilot.methods.ustatespace.invert``): as many rows as inputs, lambda0 the rows' free motion
   (including the input already decided: the aileron in the pitch rows), lambda1 the rows of
   H. On the linear model this is exactly u = u_ref - K e; on the aircraft lambda0 carries what
   the wings-level design does not: the trim, the flaperon lift of the aileron just commanded;
   and the reference is the equilibrium of the banked, climbing flight.

The two loops of one step, lateral first:

- Lateral-directional, states [beta, phi, p, r], inputs [aileron, rudder]. Guidance: course
  error (beyond 150 deg the turn goes on the way it began, so that a course behind the
  aircraft does not flip the turn from side to side) -> turn rate (``course_gain`` plus the
  setpoint's feed-forward) -> bank
  phi_c = atan(V omega / g), within ``bank_max``, slewed at ``bank_rate_max``. The reference is
  the steady coordinated turn at phi_c: beta 0, p = -(g / V) tan(phi) sin(theta) and the yaw
  rate at which the beta, p, r rows rest (the beta row with the nonlinear gravity term
  (g / V) sin(phi) cos(theta)). The rows p and r are inverted through aileron and rudder
  together (2 x 2 lambda1); the rudder coordinates and works against the yaw damper of the
  model's FCS, which is in A[r, r] (``sim.f16`` explains why it cannot cancel it in a steady
  turn: expect about 2 deg of sideslip at 60 deg of bank).
- Longitudinal, states [airspeed, alpha, gamma, q, h] (JSBSim's [Vt, alpha, theta, q, alt]
  with gamma = theta - alpha, so that the kinematics h' = V sin(gamma) hold in any bank) plus
  the integrals of the airspeed and height errors; inputs [elevator, throttle]; the aileron a
  known input (f16.xml's flaperon coupling, B[:, aileron] of the linearisation: +0.1 aileron is
  about -4,000 lb of lift). Guidance: the altitude reference h_ref approaches the setpoint
  (``altitude_time_constant_s``) on a flight path gamma_ref within the climb and descent limits,
  which changes at most at ``pull_up_g`` of load factor. Reference: V_c, gamma_ref, q_ref the
  turn's pitch rate (g / V) sin(phi) tan(phi) cos(theta), alpha_ref where the airspeed, alpha
  and q rows rest with the aileron just commanded (so the flaperon's lift loss is made up by
  alpha: in roll reversals this halves the altitude error) and with the gravity term
  (g / V)(cos(gamma) cos(phi) - 1) in the alpha row that the wings-level linearisation lacks.
  In a bank the lift moves the flight path only through cos(phi): the gamma and height errors
  are given to the design as lift-plane errors (divided by cos(phi)), where the banked
  aircraft behaves as the wings-level model. The rows airspeed and q are inverted through
  throttle and elevator.

Limits (``F16Limits``): bank <= 60 deg; the desired pitch rate is clipped so that the load
factor stays within [nz_min, nz_max] (q = (g / V)(n - cos(gamma) cos(phi))) and below the
pitch rate at which alpha would rest at alpha_max - margin (the alpha row); gamma_ref within
[-descent_max, climb_max]; throttle <= MIL (0.5) unless the setpoint allows the afterburner;
surfaces in [-1, 1]. When an input saturates, the priority row (q, p) is still met with the
other input, and integrators stop while their input is pinned against the error.

Not modelled: the engine's spool-up lag (the airspeed loop is slow enough to ignore it), the
leading-edge flaps that the FCS lowers above 5 deg alpha (feedback and integrators absorb
them), wind (the course is taken from the ground velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.methods.design import LinearDesign, from_gain, lqr
from uautopilot.methods.discretise import zoh
from uautopilot.methods.internal_dynamics import (
    DesignCheck,
    OperatingPoint,
    check_operating_points,
    require_stable,
)
from uautopilot.methods.ustatespace import Inversion, invert
from uautopilot.validate import finite_array
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.model import G0, LATERAL_STATES, LONGITUDINAL_STATES, F16LinearModel

__all__ = [
    "F16Autopilot",
    "F16Gains",
    "F16Limits",
    "F16Setpoint",
    "F16StepInfo",
    "RowInversion",
    "case3_loop",
]


def _finite(value, name: str) -> float:
    if type(value) is float and math.isfinite(value):
        return value  # fast path: the navigator's setpoints, every step
    return float(finite_array(value, name, ()))


# --- the controller family ---------------------------------------------------------------------


class RowInversion:
    """One U-state-space loop: desired next state from a linear design, rows inverted.

    Model (discrete, deviations from a trim x0, u0, with an optional known input w)::

        x(k+1) = x0 + G (x(k) - x0) + H (u - u0) + E (w - w0)

    design: the desired loop on the error e = [x - x_ref, extra states...] (its first n
    entries are the physical error; more entries are e.g. integrators): x_d(k+1) =
    x_ref(k+1) + (A_d e)[:n] (thesis eq. (4.14), tracking form).
    rows: the rows of x inverted (as many as inputs), thesis eqs. (4.20), (4.21):
    lambda0 = x0 + G (x - x0) - H u0 + E (w - w0) of those rows, lambda1 = H[rows].
    u_min, u_max: bounds of u for :meth:`solve` (clipped by ``invert``).

    lambda1 does not depend on the state here, so it is checked once (``invert`` raises
    InversionError if it is singular) and inverted once; :meth:`solve_rows` is the per-step
    path the autopilot uses, :meth:`solve` the general one
    (``uautopilot.methods.ustatespace.invert``).

    The internal dynamics are checked once too (thesis section 4.4,
    :mod:`uautopilot.methods.internal_dynamics`), on the model the design was made on
    (``design.G``, ``design.H``: with the integrators, if any) or on (G, H): the zero dynamics
    of the rows and the loop the design makes. An unstable loop raises DesignError (reason
    "unstable_internal_dynamics") unless ``allow_unstable_internal_dynamics``; the result is
    :attr:`internal_dynamics`. state_names: names of the design's states, for the report.
    """

    def __init__(
        self,
        G,
        H,
        design: LinearDesign,
        rows: tuple[int, ...],
        *,
        x0=None,
        u0=None,
        E=None,
        w0=None,
        labels: tuple[str, ...] | None = None,
        u_min=None,
        u_max=None,
        state_names: tuple[str, ...] | None = None,
        allow_unstable_internal_dynamics: bool = False,
    ) -> None:
        g = np.array(finite_array(G, "G"), dtype=float)
        h = np.array(finite_array(H, "H"), dtype=float)
        if h.ndim == 1:
            h = h.reshape(-1, 1)
        n, p = h.shape
        if g.shape != (n, n):
            raise InvalidInputError(f"G: shape {g.shape} given, ({n}, {n}) expected")
        if design.n_states < n:
            raise InvalidInputError(f"design: {design.n_states} states, fewer than the model's {n}")
        rows = tuple(int(r) for r in rows)
        if len(rows) != p or len(set(rows)) != p or any(not 0 <= r < n for r in rows):
            raise InvalidInputError(
                f"rows: {rows} given; give {p} distinct rows in 0..{n - 1} (one per input)"
            )
        self.G, self.H, self.design, self.rows = g, h, design, rows
        self.x0 = np.zeros(n) if x0 is None else np.array(finite_array(x0, "x0", (n,)))
        self.u0 = np.zeros(p) if u0 is None else np.array(finite_array(u0, "u0", (p,)))
        if E is None:
            e = np.zeros((n, 0))
        else:
            e = np.array(finite_array(E, "E"), dtype=float).reshape(n, -1)
        self.E = e
        self.w0 = (
            np.zeros(e.shape[1]) if w0 is None else np.array(finite_array(w0, "w0", (e.shape[1],)))
        )
        self.labels = labels
        self.u_min, self.u_max = u_min, u_max
        r = list(rows)
        self._r = r
        self._ad_rows = np.array(design.A_d[r])
        self._g_rows = g[r]
        self._h_rows = h[r]
        self._e_rows = e[r]
        # lambda0 = c + G[rows] x + E[rows] w
        self._c = (
            self.x0[r] - self._g_rows @ self.x0 - self._h_rows @ self.u0 - self._e_rows @ self.w0
        )
        # lambda1 = H[rows] does not depend on the state: check it once, invert it once.
        invert(np.zeros(p), np.zeros(p), self._h_rows, labels=labels)
        self._h_inv = np.linalg.inv(self._h_rows)
        self._h_inv_t = tuple(tuple(r) for r in self._h_inv.tolist())
        self._h_rows_t = tuple(tuple(r) for r in self._h_rows.tolist())
        self.internal_dynamics: DesignCheck = self._check_internal_dynamics(
            state_names, allow_unstable_internal_dynamics
        )

    def _check_internal_dynamics(self, state_names, allow_unstable: bool) -> DesignCheck:
        """Thesis 4.4 on the design's own model (docs/thesis.md §4.4); no effect on the loop."""
        d = self.design
        if d.G is not None and d.H is not None and d.G.shape == (d.n_states, d.n_states):
            point = OperatingPoint("design model", d.G, d.H)
        else:  # a design that keeps no model (companion form): the model given here
            point = OperatingPoint("design model", self.G, self.H)
        names = state_names
        if names is None:
            names = [f"x{i + 1}" for i in range(point.G.shape[0])]
            for r, label in zip(self.rows, self.labels or (), strict=False):
                names[r] = label
        check = check_operating_points((point,), self.rows, d.A_d, state_names=tuple(names))
        what = f"RowInversion of rows ({', '.join(check.reports[0].rows)})"
        return require_stable(check, what=what, allow_unstable=bool(allow_unstable))

    @property
    def n(self) -> int:
        return self.G.shape[0]

    def desired(self, error, ref_next) -> np.ndarray:
        """x_d(k+1) = x_ref(k+1) + (A_d e(k))[:n] (thesis eq. (4.14), tracking form)."""
        return np.asarray(ref_next, dtype=float) + (self.design.A_d @ error)[: self.n]

    def desired_rows(self, error, ref_next_rows) -> np.ndarray:
        """The inverted rows of :meth:`desired` only."""
        return ref_next_rows + self._ad_rows @ error

    def lambda0(self, x, w=None) -> np.ndarray:
        """lambda0 (m,) of the inverted rows at state x and known input w (eq. (4.15))."""
        l0 = self._c + self._g_rows @ x
        if self._e_rows.shape[1]:
            l0 = l0 + self._e_rows @ (self.w0 if w is None else w)
        return l0

    @property
    def lambda1(self) -> np.ndarray:
        """lambda1 (m, p) = H[rows]."""
        return self._h_rows

    def solve(self, x, x_d, w=None) -> Inversion:
        """The input that takes the rows to x_d (eqs. (4.20), (4.21)), by
        ``uautopilot.methods.ustatespace.invert`` (bounds clipped componentwise)."""
        return invert(
            np.asarray(x_d, dtype=float)[self._r],
            self.lambda0(x, w),
            self._h_rows,
            u_min=self.u_min,
            u_max=self.u_max,
            labels=self.labels,
        )

    def solve_rows(
        self, x_d_rows, x, w, u_min: np.ndarray, u_max: np.ndarray, keep: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Per-step square solve u = lambda1^-1 (x_d - lambda0) with a priority row.

        If an input leaves [u_min, u_max] it is clipped and the row ``keep`` (an index into
        ``rows``) is solved again with the other input, so the row that matters most (pitch
        rate, roll rate) is still met exactly; the other row takes the error. Two-input loops
        only re-solve; with more inputs the clipped solution is returned. Returns
        (u, saturated).
        """
        target = x_d_rows - self.lambda0(x, w)
        if self._h_inv.shape != (2, 2):
            u = self._h_inv @ target
            sat = (u < u_min) | (u > u_max)
            return np.minimum(np.maximum(u, u_min), u_max), sat
        # two inputs, in floats (this runs every control step)
        (a00, a01), (a10, a11) = self._h_inv_t
        t0, t1 = target.tolist()
        u0, u1 = a00 * t0 + a01 * t1, a10 * t0 + a11 * t1
        lo0, lo1 = u_min.tolist()
        hi0, hi1 = u_max.tolist()
        s0, s1 = not lo0 <= u0 <= hi0, not lo1 <= u1 <= hi1
        if s0 or s1:
            u0, u1 = min(max(u0, lo0), hi0), min(max(u1, lo1), hi1)
            if s0 != s1:  # one input pinned: meet the priority row with the other
                h = self._h_rows_t[keep]
                tk = t0 if keep == 0 else t1
                if s1 and h[0] != 0.0:
                    value = (tk - h[1] * u1) / h[0]
                    u0 = min(max(value, lo0), hi0)
                    s0 = not lo0 <= value <= hi0
                elif s0 and h[1] != 0.0:
                    value = (tk - h[0] * u0) / h[1]
                    u1 = min(max(value, lo1), hi1)
                    s1 = not lo1 <= value <= hi1
        return np.array([u0, u1]), np.array([s0, s1])


def case3_loop() -> RowInversion:
    """Thesis ch. 4 case III with this module's loop: printed G, H, K, alpha row inverted.

    thesis eqs. (4.44)-(4.48); lambda1 = H[1] = -0.045 (the printed lambda1 = 1 is a typo,
    docs/thesis.md §4.3); dt = 0.1 s (the printed G is a 0.1 s discretisation).
    """
    from uautopilot.thesis.cases import f16_case3 as c3

    design = from_gain(c3.G, c3.H, c3.K, dt=c3.DT)
    return RowInversion(
        c3.G, c3.H, design, (c3.ALPHA_ROW,), labels=("delta_alpha",), state_names=c3.STATE_NAMES
    )


# --- parameters ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class F16Setpoint:
    """What the navigation asks of the autopilot this step.

    airspeed_m_s: true airspeed. down_m: altitude as NED down relative to home (-height).
    course_rad: course over ground to fly (0 north, clockwise). course_rate_rad_s: feed-forward
    turn rate (an orbit's V / R), 0 on straight legs. allow_afterburner: throttle above MIL.
    """

    airspeed_m_s: float
    down_m: float
    course_rad: float
    course_rate_rad_s: float = 0.0
    allow_afterburner: bool = False

    def __post_init__(self) -> None:
        for name in ("airspeed_m_s", "down_m", "course_rad", "course_rate_rad_s"):
            object.__setattr__(self, name, _finite(getattr(self, name), f"setpoint {name}"))
        if self.airspeed_m_s <= 0.0:
            raise InvalidInputError(f"setpoint airspeed_m_s = {self.airspeed_m_s}: must be > 0")
        object.__setattr__(self, "allow_afterburner", bool(self.allow_afterburner))


@dataclass(frozen=True)
class F16Limits:
    """Envelope the autopilot keeps to (angles in rad, load factor in g).

    bank_max: 60 deg. alpha_max: 15 deg, with alpha_margin below it where the pitch-rate limit
    acts. nz_max / nz_min: load factor (the airframe's limits are 9 g and -3 g, JSBSim's FBW
    allows 9 / -4; 4 / -1 g is the autopilot's). climb_max / descent_max: flight-path angle of
    the altitude reference. throttle_max: MIL (0.5); throttle_max_afterburner: 1.0.
    bank_rate_max: slew rate of the bank command, rad/s.
    """

    bank_max: float = math.radians(60.0)
    alpha_max: float = math.radians(15.0)
    alpha_margin: float = math.radians(1.0)
    nz_max: float = 4.0
    nz_min: float = -1.0
    climb_max: float = math.radians(10.0)
    descent_max: float = math.radians(5.0)
    throttle_max: float = S.THROTTLE_MIL
    throttle_max_afterburner: float = 1.0
    bank_rate_max: float = math.radians(20.0)

    def __post_init__(self) -> None:
        for f in (
            "bank_max",
            "alpha_max",
            "alpha_margin",
            "nz_max",
            "climb_max",
            "descent_max",
            "throttle_max",
            "throttle_max_afterburner",
            "bank_rate_max",
        ):
            value = _finite(getattr(self, f), f"limits {f}")
            if value <= 0.0:
                raise InvalidInputError(f"limits {f} = {value}: must be > 0")
            object.__setattr__(self, f, value)
        object.__setattr__(self, "nz_min", _finite(self.nz_min, "limits nz_min"))
        if self.bank_max >= math.radians(80.0):
            raise InvalidInputError("limits bank_max: must be < 80 deg")
        if not self.nz_min < 1.0 < self.nz_max:
            raise InvalidInputError("limits: need nz_min < 1 g < nz_max (level flight)")
        if self.throttle_max > self.throttle_max_afterburner or self.throttle_max_afterburner > 1:
            raise InvalidInputError("limits: need throttle_max <= throttle_max_afterburner <= 1")


@dataclass(frozen=True)
class F16Gains:
    """LQR weights (Bryson's rule: 1 / acceptable deviation^2) and guidance gains.

    Longitudinal state deviations: airspeed_m_s, alpha_rad, gamma_rad, q_rad_s, height_m;
    integrals: airspeed_int_m, height_int_m_s; inputs: elevator, throttle (normalised).
    Lateral: beta_rad, phi_rad, p_rad_s, r_rad_s; inputs aileron, rudder.
    course_gain: turn rate per course error, 1/s. altitude_time_constant_s: how the altitude
    reference approaches the setpoint (below the climb / descent limits). pull_up_g: the load
    factor increment at which the flight-path reference may change, g.
    """

    airspeed_m_s: float = 1.0
    alpha_rad: float = math.radians(2.0)
    gamma_rad: float = math.radians(2.0)
    q_rad_s: float = math.radians(3.0)
    height_m: float = 3.0
    airspeed_int_m: float = 10.0
    height_int_m_s: float = 20.0
    elevator: float = 0.05
    throttle: float = 0.05
    beta_rad: float = math.radians(0.5)
    phi_rad: float = math.radians(2.0)
    p_rad_s: float = math.radians(10.0)
    r_rad_s: float = math.radians(5.0)
    aileron: float = 0.05
    rudder: float = 0.1
    course_gain: float = 0.25
    altitude_time_constant_s: float = 6.0
    pull_up_g: float = 0.5

    def __post_init__(self) -> None:
        for f in self.__dataclass_fields__:
            value = _finite(getattr(self, f), f"gains {f}")
            if value <= 0.0:
                raise InvalidInputError(f"gains {f} = {value}: must be > 0")
            object.__setattr__(self, f, value)


@dataclass(frozen=True, eq=False)
class F16StepInfo:
    """What one step computed (for logs and tests). Angles rad, SI units.

    bank_cmd, turn_rate_cmd: the lateral guidance. gamma_ref, height_ref (m above home): the
    altitude reference. alpha_ref, q_ref: the longitudinal reference state;
    r_ref: the lateral one. q_desired: the pitch rate A_d asked for; q_limited: it was clipped
    by the load-factor or alpha limit. saturated: (4,) per command input. lon_error (7,):
    the design's error [V, alpha, gamma (lift plane), q, h (lift plane), the integrals of the
    airspeed and height errors]; lat_error (4,): [beta, phi, p, r] minus their reference.
    """

    bank_cmd: float
    turn_rate_cmd: float
    gamma_ref: float
    height_ref: float
    alpha_ref: float
    q_ref: float
    r_ref: float
    q_desired: float
    q_limited: bool
    saturated: np.ndarray = field(repr=False)
    lon_error: np.ndarray = field(repr=False)
    lat_error: np.ndarray = field(repr=False)


# --- the autopilot --------------------------------------------------------------------------

_LON = LONGITUDINAL_STATES  # airspeed alpha theta q altitude
_V, _A, _GM, _Q, _H = range(5)  # airspeed alpha gamma q h
_LAT = LATERAL_STATES  # beta phi p r
_B, _PH, _P, _R = range(4)
#: The longitudinal design's states: the error of [V, alpha, gamma, q, h] and two integrals.
_LON_DESIGN_STATES = ("airspeed", "alpha", "gamma", "q", "h", "integral airspeed", "integral h")
_LAT_ROWS = [_P, _R]
#: a course error beyond this (150 deg) keeps the direction of turn already begun
_TURN_HYSTERESIS = math.radians(150.0)


class F16Autopilot:
    """U-state-space autopilot of JSBSim's F-16 (see the module docstring).

    model: the linearisation at a trim (``sim.f16.linearise``). dt: control period, s (the
    design is only valid at it). limits, gains: see F16Limits, F16Gains.
    """

    def __init__(
        self,
        model: F16LinearModel,
        *,
        dt: float,
        limits: F16Limits | None = None,
        gains: F16Gains | None = None,
    ) -> None:
        if not isinstance(model, F16LinearModel):
            raise InvalidInputError(
                f"model: {type(model).__name__} given, an F16LinearModel expected "
                "(sim.f16.linearise)"
            )
        self.dt = _finite(dt, "dt")
        if not 0.0 < self.dt <= 0.1:
            raise InvalidInputError(f"dt = {dt}: give a control period in (0, 0.1] s")
        self.model = model
        self.limits = limits if limits is not None else F16Limits()
        self.gains = gains if gains is not None else F16Gains()
        self._build_longitudinal()
        self._build_lateral()
        self.last: F16StepInfo | None = None
        self.reset()

    # --- design -----------------------------------------------------------------------------

    def _build_longitudinal(self) -> None:
        m, g, dt = self.model, self.gains, self.dt
        a_theta, b = m.block(_LON, ("elevator", "throttle", "aileron"))
        # [V, alpha, theta, q, h] -> [V, alpha, gamma, q, h], gamma = theta - alpha
        T = np.eye(5)
        T[_GM, _A] = -1.0
        a = T @ a_theta @ np.linalg.inv(T)
        b = T @ b
        G, Hall = zoh(a, b, dt)
        H, E = Hall[:, :2], Hall[:, 2:]
        # integrators of the airspeed and height errors: z(k+1) = z(k) + dt e(k)
        n = 5
        Ga = np.zeros((n + 2, n + 2))
        Ga[:n, :n] = G
        Ga[n, n] = Ga[n + 1, n + 1] = 1.0
        Ga[n, _V] = dt
        Ga[n + 1, _H] = dt
        Ha = np.vstack([H, np.zeros((2, 2))])
        weights = [g.airspeed_m_s, g.alpha_rad, g.gamma_rad, g.q_rad_s, g.height_m]
        weights += [g.airspeed_int_m, g.height_int_m_s]
        Q = np.diag(1.0 / np.square(weights))
        R = np.diag(1.0 / np.square([g.elevator, g.throttle]))
        design = lqr(Ga, Ha, Q, R, dt=dt)
        self.lon_design = design
        self.lon_A, self.lon_B = a, b
        self._lon_x0 = T @ m.trim_of(_LON)
        self._lon_u0 = np.array([m.u_trim[S.ELEVATOR], m.u_trim[S.THROTTLE]])
        self.lon = RowInversion(
            G,
            H,
            design,
            (_V, _Q),
            x0=self._lon_x0,
            u0=self._lon_u0,
            E=E,
            w0=np.array([m.u_trim[S.AILERON]]),
            labels=("airspeed", "q"),
            state_names=_LON_DESIGN_STATES,
        )
        # turn / climb equilibrium: unknowns [d alpha, d elevator, d throttle] of the
        # airspeed, alpha and q rows (gamma is the reference's)
        rows = [_V, _A, _Q]
        self._ref_a = a[rows]
        self._ref_inv = np.linalg.inv(np.column_stack([a[rows, _A], b[rows, :2]]))
        inv0 = self._ref_inv[0]
        self._ref_k = (
            float(inv0 @ a[rows, _V]),
            float(inv0 @ a[rows, _GM]),
            float(inv0 @ a[rows, _Q]),
            float(inv0 @ b[rows, 2]),
            float(inv0[1]),  # the gravity term enters the alpha row
        )
        x0 = self._lon_x0
        self._ref_trim = (
            float(x0[_V]),
            float(x0[_A]),
            float(x0[_GM]),
            math.cos(float(x0[_GM] + x0[_A])),
            float(m.u_trim[S.AILERON]),
        )
        self._alpha_row = a[_A].copy()
        lim = self.limits
        self._lon_lo = np.array([-1.0, 0.0])
        self._lon_hi = np.array([1.0, lim.throttle_max])
        self._lon_hi_ab = np.array([1.0, lim.throttle_max_afterburner])
        self._cos_min = math.cos(lim.bank_max)

    def _build_lateral(self) -> None:
        m, g, dt = self.model, self.gains, self.dt
        a, b = m.block(_LAT, ("aileron", "rudder"))
        G, H = zoh(a, b, dt)
        Q = np.diag(1.0 / np.square([g.beta_rad, g.phi_rad, g.p_rad_s, g.r_rad_s]))
        R = np.diag(1.0 / np.square([g.aileron, g.rudder]))
        design = lqr(G, H, Q, R, dt=dt)
        self.lat_design = design
        self.lat = RowInversion(
            G,
            H,
            design,
            (_P, _R),
            x0=m.trim_of(_LAT),
            u0=np.array([m.u_trim[S.AILERON], m.u_trim[S.RUDDER]]),
            labels=("p", "r"),
            u_min=-1.0,
            u_max=1.0,
            state_names=_LAT,
        )
        self._lat_lo = np.array([-1.0, -1.0])
        self._lat_hi = np.array([1.0, 1.0])
        # turn equilibrium: unknowns [r, d aileron, d rudder] of rows beta, p, r
        self._lat_a = a[[_B, _P, _R]]
        m3 = np.column_stack([a[[_B, _P, _R], _R], b[[_B, _P, _R]]])
        self._lat_ref_inv = np.linalg.inv(m3)
        self._lat_ref_p = tuple(self._lat_a[:, _P].tolist())  # the rows' p coefficients
        self._lat_ref_r = tuple(self._lat_ref_inv[0].tolist())  # r of the solve

    # --- state ------------------------------------------------------------------------------

    def reset(self) -> None:
        """Forget the references and integrators (they restart from the next state)."""
        self._started = False
        self._h_ref = 0.0
        self._gamma_ref = 0.0
        self._bank_cmd = 0.0
        self._z_v = 0.0
        self._z_h = 0.0
        self._turn_sign = 0.0
        self.last = None

    # --- step -------------------------------------------------------------------------------

    def step(self, state, setpoint: F16Setpoint, dt: float) -> np.ndarray:
        """Return [aileron, elevator, rudder, throttle] for this control period."""
        if abs(float(dt) - self.dt) > 1e-9 * self.dt:
            raise InvalidInputError(
                f"dt = {dt!r} s given but the autopilot was designed for dt = {self.dt:g} s; "
                "call it at its own period or build it for this one"
            )
        x = S.check_state(state)
        if not isinstance(setpoint, F16Setpoint):
            raise InvalidInputError(
                f"setpoint: {type(setpoint).__name__} given, an F16Setpoint expected"
            )
        lim, gains, dt = self.limits, self.gains, self.dt
        V = max(float(x[S.AIRSPEED]), 1.0)
        phi, theta = float(x[S.PHI]), float(x[S.THETA])
        h = -float(x[S.D])
        vn, ve, vd = float(x[S.VN]), float(x[S.VE]), float(x[S.VD])
        gamma = math.atan2(-vd, math.hypot(vn, ve))
        if not self._started:
            self._h_ref = h
            self._gamma_ref = gamma
            self._bank_cmd = phi
            self._started = True

        # --- lateral: course -> turn rate -> bank (slewed, limited) -> coordinated turn -------
        eta = wrap_angle(setpoint.course_rad - math.atan2(ve, vn))
        if abs(eta) > _TURN_HYSTERESIS and eta * self._turn_sign < 0.0:
            eta -= math.copysign(2.0 * math.pi, eta)  # near 180 deg: keep turning the same way
        if eta != 0.0:
            self._turn_sign = math.copysign(1.0, eta)
        omega = setpoint.course_rate_rad_s + gains.course_gain * eta
        bank_target = max(-lim.bank_max, min(lim.bank_max, math.atan(V * omega / G0)))
        slew = lim.bank_rate_max * dt
        self._bank_cmd += max(-slew, min(slew, bank_target - self._bank_cmd))
        bank = self._bank_cmd
        x_lat = np.array([x[S.BETA], phi, x[S.P], x[S.R]])
        ref_lat = self._lateral_reference(V, bank, theta)
        e_lat = x_lat - ref_lat
        x_d_lat = self.lat.desired_rows(e_lat, ref_lat[_LAT_ROWS])
        u_lat, sat_lat = self.lat.solve_rows(x_d_lat, x_lat, None, self._lat_lo, self._lat_hi, 0)
        aileron, rudder = float(u_lat[0]), float(u_lat[1])

        # --- longitudinal: altitude reference -> gamma_ref -> equilibrium -> V, q rows ------
        v_c = setpoint.airspeed_m_s
        h_c = -setpoint.down_m
        # flight path towards the altitude setpoint (first order), within the climb and
        # descent limits, changed at most at a load-factor increment of pull_up_g
        gamma_target = (h_c - self._h_ref) / (gains.altitude_time_constant_s * v_c)
        gamma_target = max(-lim.descent_max, min(lim.climb_max, gamma_target))
        gamma_step = gains.pull_up_g * G0 / v_c * dt
        self._gamma_ref += max(-gamma_step, min(gamma_step, gamma_target - self._gamma_ref))
        gamma_ref = self._gamma_ref
        h_ref = self._h_ref
        h_ref_next = h_ref + v_c * math.sin(gamma_ref) * dt
        alpha_ref, q_ref = self._reference(v_c, gamma_ref, phi, aileron)
        # errors of gamma and h in the lift plane (the banked aircraft moves its flight path
        # through cos(phi) of its lift): there it behaves as the wings-level design model
        lift_plane = 1.0 / max(math.cos(phi), self._cos_min)
        e_h = h - h_ref
        x_lon = np.array([V, x[S.ALPHA], gamma, x[S.Q], h])
        err = np.array(
            [
                V - v_c,
                x[S.ALPHA] - alpha_ref,
                (gamma - gamma_ref) * lift_plane,
                x[S.Q] - q_ref,
                e_h * lift_plane,
                self._z_v,
                self._z_h,
            ]
        )
        x_d = self.lon.desired_rows(err, np.array([v_c, q_ref]))
        q_desired = float(x_d[1])
        q_hi, q_lo = self._q_limits(V, gamma, phi)
        q_limited = not q_lo <= q_desired <= q_hi
        x_d[1] = min(q_hi, max(q_lo, q_desired))
        hi = self._lon_hi_ab if setpoint.allow_afterburner else self._lon_hi
        u_lon, sat_lon = self.lon.solve_rows(
            x_d, x_lon, np.array([aileron]), self._lon_lo, hi, keep=1
        )
        elevator, throttle = float(u_lon[0]), float(u_lon[1])

        # --- integrators, held while their input is pinned against the error (anti-windup) --
        e_v = V - v_c
        if not (sat_lon[1] and (throttle > 0.0) == (e_v < 0.0)):
            self._z_v += dt * e_v
        if not (q_limited or sat_lon[0]):
            self._z_h += dt * e_h * lift_plane
        self._h_ref = h_ref_next

        u = np.array([aileron, elevator, rudder, throttle])
        self.last = F16StepInfo(
            bank_cmd=bank,
            turn_rate_cmd=omega,
            gamma_ref=gamma_ref,
            height_ref=h_ref,
            alpha_ref=alpha_ref,
            q_ref=q_ref,
            r_ref=float(ref_lat[_R]),
            q_desired=q_desired,
            q_limited=q_limited,
            saturated=np.array([sat_lat[0], sat_lon[0], sat_lat[1], sat_lon[1]]),
            lon_error=err,
            lat_error=e_lat,
        )
        return u

    def _lateral_reference(self, V: float, bank: float, theta: float) -> np.ndarray:
        """Steady coordinated turn at ``bank``: beta 0, p = -(g / V) tan(phi) sin(theta) and
        the yaw rate r at which the beta, p and r rows of the linear model rest, the beta row
        with the nonlinear gravity term (g / V) sin(phi) cos(theta) in place of the linear
        A[beta, phi] phi (at 60 deg bank sin(phi) is 0.83 phi), with the aileron and rudder
        that hold it (the rudder's side force is why r differs slightly from (g / V) sin(phi)).
        """
        p = -(G0 / V) * math.tan(bank) * math.sin(theta)
        (a0, a1, a2), (i0, i1, i2) = self._lat_ref_p, self._lat_ref_r
        rhs0 = -a0 * p - (G0 / V) * math.sin(bank) * math.cos(theta)
        r = i0 * rhs0 - (i1 * a1 + i2 * a2) * p
        return np.array([0.0, bank, p, r])

    def _reference(
        self, v_c: float, gamma: float, phi: float, aileron: float
    ) -> tuple[float, float]:
        """Equilibrium alpha and q of the linear model at (V_c, gamma, bank phi, aileron).

        q is the steady turn's pitch rate (g / V) sin(phi) tan(phi) cos(theta0); alpha, with
        the elevator and throttle that hold it, solves the airspeed, alpha and q rows of
        A dx + B du = 0 with the aileron as a known input (its flaperon lift), the alpha row
        with the gravity term of bank and climb (g / V)(cos(gamma) cos(phi) - 1) that the
        wings-level linearisation lacks.
        """
        v0, alpha0, gamma0, cos_theta0, ail0 = self._ref_trim
        k_v, k_gamma, k_q, k_ail, k_gravity = self._ref_k
        q = (G0 / v_c) * math.sin(phi) * math.tan(phi) * cos_theta0
        gravity = (G0 / v_c) * (math.cos(gamma) * math.cos(phi) - 1.0)
        # d alpha = first row of M^-1 applied to the rows' right-hand side, term by term
        d_alpha = -(
            k_v * (v_c - v0)
            + k_gamma * (gamma - gamma0)
            + k_q * q
            + k_ail * (aileron - ail0)
            + k_gravity * gravity
        )
        return alpha0 + d_alpha, q

    def _q_limits(self, V: float, gamma: float, phi: float) -> tuple[float, float]:
        """Pitch-rate bounds from the load factor and the alpha limit."""
        lim = self.limits
        level = math.cos(gamma) * math.cos(phi)
        q_hi = (G0 / V) * (lim.nz_max - level)
        q_lo = (G0 / V) * (lim.nz_min - level)
        # the pitch rate at which alpha rests at alpha_max - margin (alpha row of the model)
        a_row = self._alpha_row
        x0 = self._lon_x0
        rest = a_row[_A] * (lim.alpha_max - lim.alpha_margin - x0[_A])
        rest += a_row[_V] * (V - x0[_V]) + (G0 / V) * (level - 1.0)
        if a_row[_Q] > 0.0:
            q_hi = min(q_hi, -rest / a_row[_Q])
        return q_hi, q_lo
