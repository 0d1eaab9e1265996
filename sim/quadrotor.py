"""The quadrotor plant: integrates the corrected thesis eq. (5.17) of
``uautopilot.vehicles.quadrotor``.

``QuadrotorSim.step(state, command, dt) -> state`` is the project's vehicle-model signature.
The rigid-body state (12,) or (N, 12) is passed explicitly; the plant's hidden states (motor
lag, gust filter, ground-contact flags, the random generator) live in the object, like a
controller's memory, and ``reset()`` re-initialises them. The same code steps one vehicle or a
batch of N: the equations are evaluated by ``dynamics.state_rates`` on Python floats for N = 1
(a fast path: numpy calls on 12-element arrays cost more than the arithmetic) and on rows of N
vehicles otherwise. There is no loop over vehicles.

What the plant adds to the equations:

- Input clamp: each command is clamped to [u_min, u_max] (0..100 V^2) — the motors cannot do
  more, whatever the controller asks. NaN or Inf commands raise InvalidInputError.
- Integration: the command is held over the control period dt (zero-order hold) and the
  physics advance by ``substeps`` fixed classical Runge-Kutta-4 steps of dt / substeps.
- Motor lag (``params.motor_time_constant_s`` not None): each rotor's effective input u_eff
  (its omega^2 / cm) follows the clamped command as a first-order lag,
  du_eff/dt = (u_cmd - u_eff) / tau, integrated exactly (exponential) and evaluated at the RK4
  stage times.
- Wind (``WindModel``): a constant mean wind plus a gust per vehicle and NED axis, a
  first-order Gauss-Markov process (the first-order form of the Dryden longitudinal gust
  filter, H(s) = sigma sqrt(2 tau) / (1 + tau s)), exactly discretised over each control period
  g(k+1) = a g(k) + sigma sqrt(1 - a^2) xi(k), a = exp(-dt / tau), xi ~ N(0, 1) from a seeded
  numpy Generator; held over the substeps. The gust starts from its stationary distribution.
- Ground (``ground_z_m`` not None, NED down coordinate of flat ground): after every substep a
  vehicle at or below the ground is put on it: z = ground, velocity and body rates zero, roll
  and pitch zero (it stands level on its landing gear), yaw kept. It does not fall through or
  bounce; it takes off when the vertical thrust exceeds the weight (then the free substep moves
  it up, away from the ground). ``landed`` tells which vehicles rest on the ground after the
  last step; ``touchdown_speed_mps`` the downward speed at the latest touchdown (at substep
  resolution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array
from uautopilot.vehicles.quadrotor.dynamics import (
    N_INPUT,
    N_STATE,
    PHI,
    THETA,
    VZ,
    ModelConstants,
    Z,
    input_accels,
    model_constants,
    state_rates,
)
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams

_ZEROED = (3, 4, 5, PHI, THETA, 9, 10, 11)  # velocity, roll, pitch, rates: zero on the ground


@dataclass(frozen=True)
class WindModel:
    """Constant wind plus first-order Gauss-Markov gusts (see the module docstring).

    mean_ned_mps: mean wind velocity in NED (m/s; the air moves towards +x for (5, 0, 0)).
    gust_std_ned_mps: stationary standard deviation of the gust per NED axis (m/s).
    gust_time_constant_s: correlation time tau of the gust (s); for a Dryden-like gust
        tau = L / V (turbulence scale length over airspeed).
    seed: seed of the numpy Generator that draws the gusts (reproducible runs).
    """

    mean_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_std_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_time_constant_s: float = 2.0
    seed: int = 0

    def __post_init__(self) -> None:
        mean = finite_array(self.mean_ned_mps, "WindModel.mean_ned_mps", (3,))
        std = finite_array(self.gust_std_ned_mps, "WindModel.gust_std_ned_mps", (3,))
        if np.any(std < 0.0):
            raise InvalidInputError(
                f"WindModel.gust_std_ned_mps = {std.tolist()}: standard deviations must be >= 0"
            )
        tau = float(finite_array(self.gust_time_constant_s, "WindModel.gust_time_constant_s", ()))
        if tau <= 0.0:
            raise InvalidInputError(
                f"WindModel.gust_time_constant_s = {tau}: give a correlation time > 0 s"
            )
        object.__setattr__(self, "mean_ned_mps", tuple(mean.tolist()))
        object.__setattr__(self, "gust_std_ned_mps", tuple(std.tolist()))
        object.__setattr__(self, "gust_time_constant_s", tau)
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def has_gusts(self) -> bool:
        return any(s > 0.0 for s in self.gust_std_ned_mps)


def _rk4(s, a1, a2, a3, bias, c: ModelConstants, trig, h: float):
    """One classical RK4 step of the 12 components ``s`` (floats or rows of N vehicles).

    a1, a2, a3: input accelerations at the start, middle and end of the step (equal unless the
    motors lag). Written out component by component: on Python floats this is several times
    faster than comprehensions, and it is the same code for rows.
    """
    hh = 0.5 * h
    h6 = h / 6.0
    x0, x1, x2, x3, x4, x5, x6, x7, x8, x9, x10, x11 = s
    # k1..k4 are (da, db, dc, dd). The kernel does not read position, so the stage states
    # carry the start position, and the RK4 position update
    #   x + h/6 (v1 + 2 v2 + 2 v3 + v4), v2 = v + h/2 dv1, v3 = v + h/2 dv2, v4 = v + h dv3,
    # is written in its equal form x + h (v + h/6 (dv1 + dv2 + dv3)).
    # stage 1
    _, _, _, da3, da4, da5, da6, da7, da8, da9, da10, da11 = state_rates(s, a1, bias, c, trig)
    s2 = (
        x0, x1, x2,
        x3 + hh * da3, x4 + hh * da4, x5 + hh * da5, x6 + hh * da6, x7 + hh * da7, x8 + hh * da8,
        x9 + hh * da9, x10 + hh * da10, x11 + hh * da11,
    )  # fmt: skip
    # stage 2
    _, _, _, db3, db4, db5, db6, db7, db8, db9, db10, db11 = state_rates(s2, a2, bias, c, trig)
    s3 = (
        x0, x1, x2,
        x3 + hh * db3, x4 + hh * db4, x5 + hh * db5, x6 + hh * db6, x7 + hh * db7, x8 + hh * db8,
        x9 + hh * db9, x10 + hh * db10, x11 + hh * db11,
    )  # fmt: skip
    # stage 3
    _, _, _, dc3, dc4, dc5, dc6, dc7, dc8, dc9, dc10, dc11 = state_rates(s3, a2, bias, c, trig)
    s4 = (
        x0, x1, x2,
        x3 + h * dc3, x4 + h * dc4, x5 + h * dc5, x6 + h * dc6, x7 + h * dc7, x8 + h * dc8,
        x9 + h * dc9, x10 + h * dc10, x11 + h * dc11,
    )  # fmt: skip
    # stage 4
    _, _, _, dd3, dd4, dd5, dd6, dd7, dd8, dd9, dd10, dd11 = state_rates(s4, a3, bias, c, trig)
    return [
        x0 + h * (x3 + h6 * (da3 + db3 + dc3)),
        x1 + h * (x4 + h6 * (da4 + db4 + dc4)),
        x2 + h * (x5 + h6 * (da5 + db5 + dc5)),
        x3 + h6 * (da3 + 2.0 * (db3 + dc3) + dd3),
        x4 + h6 * (da4 + 2.0 * (db4 + dc4) + dd4),
        x5 + h6 * (da5 + 2.0 * (db5 + dc5) + dd5),
        x6 + h6 * (da6 + 2.0 * (db6 + dc6) + dd6),
        x7 + h6 * (da7 + 2.0 * (db7 + dc7) + dd7),
        x8 + h6 * (da8 + 2.0 * (db8 + dc8) + dd8),
        x9 + h6 * (da9 + 2.0 * (db9 + dc9) + dd9),
        x10 + h6 * (da10 + 2.0 * (db10 + dc10) + dd10),
        x11 + h6 * (da11 + 2.0 * (db11 + dc11) + dd11),
    ]


class QuadrotorSim:
    """Plant of N quadrotors with the TRUE parameters ``params`` (may differ from the
    controller's: model mismatch).

    params: the vehicle (``THESIS_QUADROTOR`` by default; ``params.with_mismatch(...)``).
    n_vehicles: N, fixed for the life of the object (hidden states are per vehicle).
    substeps: RK4 physics steps per control step (e.g. 250 Hz control, 1 kHz physics: 4).
    ground_z_m: NED z of the ground (0.0: ground at the origin's height), or None: free space.
    wind: ``WindModel`` or None (still air).
    """

    def __init__(
        self,
        params: QuadrotorParams = THESIS_QUADROTOR,
        *,
        n_vehicles: int = 1,
        substeps: int = 4,
        ground_z_m: float | None = None,
        wind: WindModel | None = None,
    ) -> None:
        if not isinstance(params, QuadrotorParams):
            raise InvalidInputError(
                f"params: {type(params).__name__} given, a QuadrotorParams expected"
            )
        if isinstance(n_vehicles, bool) or not isinstance(n_vehicles, int) or n_vehicles < 1:
            raise InvalidInputError(f"n_vehicles = {n_vehicles!r}: give an integer >= 1")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise InvalidInputError(f"substeps = {substeps!r}: give an integer >= 1")
        if ground_z_m is not None:
            ground_z_m = float(finite_array(ground_z_m, "ground_z_m", ()))
        if wind is not None and not isinstance(wind, WindModel):
            raise InvalidInputError(f"wind: {type(wind).__name__} given, a WindModel expected")
        self.params = params
        self.n_vehicles = n_vehicles
        self.substeps = substeps
        self.ground_z_m = ground_z_m
        self.wind = wind
        self._c = model_constants(params)
        self._u_min = params.u_min_v2
        self._u_max = params.u_max_v2
        self._tau = params.motor_time_constant_s
        self._lag_cache: tuple[float, float, float] = (math.nan, 0.0, 0.0)  # h, e^-h/2tau, e^-h/tau
        self._mean_bias = self._bias_from_wind(
            (0.0, 0.0, 0.0) if wind is None else wind.mean_ned_mps
        )
        self.reset()

    # --- hidden state -----------------------------------------------------------------------

    def reset(self, motor_u=None) -> None:
        """Forget contact flags, reseed the gusts, and set the motor-lag state.

        motor_u: (4,) or (N, 4) effective rotor inputs (V^2) to start the lag from, or None: the
        motors start settled at the first command. Ignored without motor lag.
        """
        n = self.n_vehicles
        self._landed = np.zeros(n, dtype=bool)
        self._touchdown = np.zeros(n)
        self._last_u: np.ndarray | list[float] | None = None  # applied inputs, see applied_u
        self._motor = None  # (4, N) array, or a list of 4 floats for N = 1
        if motor_u is not None and self._tau is not None:
            mu = finite_array(motor_u, "motor_u")
            if mu.shape not in ((N_INPUT,), (n, N_INPUT)):
                raise InvalidInputError(
                    f"motor_u: shape {mu.shape} given, (4,) or ({n}, 4) expected"
                )
            mu = np.clip(np.broadcast_to(mu, (n, N_INPUT)), self._u_min, self._u_max)
            self._motor = mu[0].tolist() if n == 1 else np.ascontiguousarray(mu.T)
        self._rng = np.random.default_rng(0 if self.wind is None else self.wind.seed)
        self._gust = np.zeros((n, 3))
        if self.wind is not None and self.wind.has_gusts:
            self._gust = self._rng.standard_normal((n, 3)) * np.asarray(self.wind.gust_std_ned_mps)

    @property
    def landed(self) -> np.ndarray:
        """(N,) bool: resting on the ground after the last step."""
        return self._landed.copy()

    @property
    def touchdown_speed_mps(self) -> np.ndarray:
        """(N,) downward speed (m/s) at each vehicle's latest touchdown (0 if none yet)."""
        return self._touchdown.copy()

    @property
    def wind_ned_mps(self) -> np.ndarray:
        """(N, 3) wind (mean plus gust) used in the last step, NED m/s."""
        mean = np.zeros(3) if self.wind is None else np.asarray(self.wind.mean_ned_mps)
        return mean + self._gust

    @property
    def applied_u(self) -> np.ndarray | None:
        """(N, 4) inputs the rotors saw at the end of the last step: the clamped command, or
        the lagged motor state with motor lag. None before the first step."""
        if self._last_u is None:
            return None
        if self.n_vehicles == 1:
            return np.array([self._last_u])
        return np.array(self._last_u).T

    # --- stepping ---------------------------------------------------------------------------

    def step(self, state, command, dt: float) -> np.ndarray:
        """Advance every vehicle by one control period dt (s) under ``command``.

        state: (12,) or (1, 12) for one vehicle, (N, 12) for a batch; command: (4,) or (1, 4),
        (N, 4): squared voltages in V^2, clamped to [u_min, u_max]. Returns the new state with
        the shape of ``state``.
        """
        if not (isinstance(dt, float | int) and 0.0 < dt < math.inf):
            dt = float(finite_array(dt, "dt", ()))
            if dt <= 0.0:
                raise InvalidInputError(f"dt = {dt}: give a control period > 0 s")
        if self.n_vehicles == 1:
            return self._step_one(state, command, float(dt))
        return self._step_batch(state, command, float(dt))

    def _bias_from_wind(self, wind):
        """g e3 + (kd/m) wind: 3 floats or 3 rows."""
        kdm = self._c.kd_over_m
        return (kdm * wind[0], kdm * wind[1], self._c.gravity + kdm * wind[2])

    def _advance_gust(self, dt: float) -> None:
        wind = self.wind
        a = math.exp(-dt / wind.gust_time_constant_s)
        sig = np.asarray(wind.gust_std_ned_mps) * math.sqrt(1.0 - a * a)
        self._gust = a * self._gust + sig * self._rng.standard_normal(self._gust.shape)

    def _lag_factors(self, h: float) -> tuple[float, float]:
        cached_h, e_half, e_full = self._lag_cache
        if h != cached_h:
            e_half = math.exp(-0.5 * h / self._tau)
            e_full = math.exp(-h / self._tau)
            self._lag_cache = (h, e_half, e_full)
        return e_half, e_full

    def _bad_command(self, command, shape) -> InvalidInputError:
        try:
            finite_array(command, "command", shape)
        except InvalidInputError as exc:
            return InvalidInputError(f"{exc} (squared motor voltages, V^2)")
        return InvalidInputError(f"command: shape {np.shape(command)} given, {shape} expected")

    def _bad_state(self, state, shape) -> InvalidInputError:
        try:
            finite_array(state, "state", shape)
        except InvalidInputError as exc:
            return exc
        return InvalidInputError(f"state: shape {np.shape(state)} given, {shape} expected")

    @staticmethod
    def _diverged(state_in) -> InvalidInputError:
        theta = np.asarray(state_in, dtype=float).reshape(-1, N_STATE)[:, THETA]
        return InvalidInputError(
            "state: the integration produced NaN or Inf; pitch theta must stay away from "
            f"+/- 90 deg (Euler singularity of (5.16)); |theta| up to "
            f"{np.max(np.abs(theta)):.6g} rad at the start of the step"
        )

    def _step_one(self, state, command, dt: float) -> np.ndarray:
        # fast path: Python floats through the same kernel (no numpy call per substep)
        x = state if type(state) is np.ndarray else np.asarray(state, dtype=float)
        if x.shape != (N_STATE,) and x.shape != (1, N_STATE):
            raise self._bad_state(state, (N_STATE,))
        s = x.ravel().tolist()
        if not math.isfinite(sum(s)):
            raise self._bad_state(state, x.shape)
        cmd = command if type(command) is np.ndarray else np.asarray(command, dtype=float)
        if cmd.shape != (N_INPUT,) and cmd.shape != (1, N_INPUT):
            raise self._bad_command(command, (N_INPUT,))
        u1, u2, u3, u4 = cmd.ravel().tolist()
        if not math.isfinite(u1 + u2 + u3 + u4):
            raise self._bad_command(command, cmd.shape)
        lo, hi = self._u_min, self._u_max
        u = [
            lo if u1 < lo else hi if u1 > hi else u1,
            lo if u2 < lo else hi if u2 > hi else u2,
            lo if u3 < lo else hi if u3 > hi else u3,
            lo if u4 < lo else hi if u4 > hi else u4,
        ]
        if self.wind is not None and self.wind.has_gusts:
            self._advance_gust(dt)
            mean = self.wind.mean_ned_mps
            g = self._gust[0].tolist()
            bias = self._bias_from_wind((mean[0] + g[0], mean[1] + g[1], mean[2] + g[2]))
        else:
            bias = self._mean_bias
        c = self._c
        h = dt / self.substeps
        ground = self.ground_z_m
        contact = bool(self._landed[0])
        lag = self._tau is not None
        if lag:
            e_half, e_full = self._lag_factors(h)
            m = u if self._motor is None else self._motor
        else:
            a = input_accels(u, c)
        for _ in range(self.substeps):
            if lag:
                m_mid = [uc + (mi - uc) * e_half for uc, mi in zip(u, m, strict=True)]
                m_end = [uc + (mi - uc) * e_full for uc, mi in zip(u, m, strict=True)]
                s = _rk4(
                    s,
                    input_accels(m, c),
                    input_accels(m_mid, c),
                    input_accels(m_end, c),
                    bias,
                    c,
                    math,
                    h,
                )
                m = m_end
            else:
                s = _rk4(s, a, a, a, bias, c, math, h)
            if ground is not None:
                if s[Z] >= ground:
                    if not contact:
                        self._touchdown[0] = s[VZ]
                    s[Z] = ground
                    for i in _ZEROED:
                        s[i] = 0.0
                    contact = True
                else:
                    contact = False
        if lag:
            self._motor = m
            self._last_u = m
        else:
            self._last_u = u
        self._landed[0] = contact
        if not math.isfinite(sum(s)):
            raise self._diverged(state)
        out = np.array(s)
        return out if x.ndim == 1 else out.reshape(x.shape)

    def _step_batch(self, state, command, dt: float) -> np.ndarray:
        n = self.n_vehicles
        x = state if type(state) is np.ndarray else np.asarray(state, dtype=float)
        if x.shape != (n, N_STATE):
            raise self._bad_state(state, (n, N_STATE))
        if not np.isfinite(x.sum()):
            raise self._bad_state(state, (n, N_STATE))
        cmd = command if type(command) is np.ndarray else np.asarray(command, dtype=float)
        if cmd.shape != (n, N_INPUT):
            raise self._bad_command(command, (n, N_INPUT))
        if not np.isfinite(cmd.sum()):
            raise self._bad_command(command, (n, N_INPUT))
        # (4, N) and (12, N) layouts: contiguous rows, one per component
        u = np.ascontiguousarray(np.clip(cmd, self._u_min, self._u_max).T)
        s = list(np.array(x.T, dtype=float, order="C"))
        if self.wind is not None and self.wind.has_gusts:
            self._advance_gust(dt)
            w = (np.asarray(self.wind.mean_ned_mps) + self._gust).T
            bias = self._bias_from_wind(w)
        else:
            bias = self._mean_bias
        c = self._c
        h = dt / self.substeps
        ground = self.ground_z_m
        contact = self._landed.copy()
        lag = self._tau is not None
        if lag:
            e_half, e_full = self._lag_factors(h)
            m = u if self._motor is None else self._motor
        else:
            a = input_accels(u, c)
        for _ in range(self.substeps):
            if lag:
                m_mid = u + (m - u) * e_half
                m_end = u + (m - u) * e_full
                s = _rk4(
                    s,
                    input_accels(m, c),
                    input_accels(m_mid, c),
                    input_accels(m_end, c),
                    bias,
                    c,
                    np,
                    h,
                )
                m = m_end
            else:
                s = _rk4(s, a, a, a, bias, c, np, h)
            if ground is not None:
                now = s[Z] >= ground
                if now.any():
                    first = now & ~contact
                    self._touchdown[first] = s[VZ][first]
                    s[Z] = np.where(now, ground, s[Z])
                    for i in _ZEROED:
                        s[i] = np.where(now, 0.0, s[i])
                contact = now
        if lag:
            self._motor = m
            self._last_u = m
        else:
            self._last_u = u
        self._landed = np.asarray(contact, dtype=bool)
        out = np.stack(s, axis=1)
        if not np.isfinite(out.sum()):
            raise self._diverged(state)
        return out
