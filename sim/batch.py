"""Batched in-process flights: many runs of one mission at once (issue 14).

``fly_batch(mission, configs)`` flies one vehicle per ``FlightConfig`` (each with its own true
plant, wind, gusts and sensor noise: a campaign's dispersed runs) and returns what
``sim.flight.fly_mission`` returns for each, step for step the same flight:

- the plant of all vehicles in one call per step (``BatchPlant``: per-vehicle constants,
  motor lag, gusts, ground, the same RK4 of ``sim.quadrotor``), compiled by numba or on numpy
  rows (the reference);
- the cascade of all flying vehicles in one call (``cascade_kernel`` compiled, or on numpy
  rows), its per-vehicle integral and held yaw reset when each starts flying;
- the guidance (navigator) of each vehicle is the single-vehicle ``Guidance`` object, stepped
  in a loop: every mission item ``fly`` supports is supported, and its Python cost is what is
  left per vehicle (the profile: ~30 us of ~40 us per vehicle-step, bench/README.md);
- the link rounding of ``fly`` (``hil.messages.measure`` per vehicle, the float32 command
  rounding of ``hil.quadrotor.measure_actuators`` on rows), the motor gate, the record and the
  summary (``uautopilot.mission.metrics.summarise``) per vehicle.

The random streams are the single flight's: each vehicle's gust and noise generators, drawn
in blocks (a block of k draws is the next k single draws of the same generator).

The reference the kernel sees is assembled in one place (``_references``): a stage that
changes it (e.g. a disturbance estimate added to the reference acceleration) goes between
that call and the kernel's.
"""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np

from mavlink_bridge.hil.messages import measure
from mavlink_bridge.hil.quadrotor import U_MAX_V2, U_MIN_V2
from sim import compiled as _compiled
from sim.flight import _FIRST_CAPACITY, FlightConfig, FlightResult, _nominal_duration, _Record
from sim.quadrotor import _ZEROED, QuadrotorSim, _rk4
from uautopilot.errors import InvalidInputError, UAutopilotError
from uautopilot.mission.metrics import summarise
from uautopilot.mission.model import Mission
from uautopilot.vehicles.events import ItemReached, MissionComplete
from uautopilot.vehicles.quadrotor.cascade import (
    QuadrotorCascade,
    _non_finite_wrench,
    cascade_kernel,
)
from uautopilot.vehicles.quadrotor.disturbance import disturbance_kernel, feed_forward
from uautopilot.vehicles.quadrotor.dynamics import (
    PSI,
    VZ,
    ModelConstants,
    Z,
    input_accels,
    model_constants,
)
from uautopilot.vehicles.quadrotor.guidance import Guidance
from uautopilot.vehicles.quadrotor.kernel_ops import ARRAY_OPS
from uautopilot.vehicles.quadrotor.navigator import NavPhase
from uautopilot.vehicles.quadrotor.stack import QuadrotorStack

#: the ModelConstants fields the kernels read, in the order of BatchPlant's constant rows
_CONSTANTS = tuple(f.name for f in dataclasses.fields(ModelConstants))[:-1]
assert dataclasses.fields(ModelConstants)[-1].name == "input_accel"  # (not read by a kernel)
#: draws per block of each vehicle's gust and noise generators
_BLOCK = 256


def default_compiled() -> bool:
    """The fast path when numba is installed, the numpy rows otherwise."""
    return _compiled.AVAILABLE


class _Draws:
    """Each vehicle's generator (or None) drawn ``width`` normals per step, in blocks of
    ``_BLOCK`` steps: ``next(rows)`` is the next draw of each of ``rows``, which all have drawn
    equally often (the vehicles start together; a finished one draws no more)."""

    def __init__(self, rngs: list, width: int):
        self.rngs = rngs
        self.block = np.zeros((len(rngs), _BLOCK, width))
        self.at = _BLOCK

    def next(self, rows: np.ndarray) -> np.ndarray:
        if self.at == _BLOCK:
            for i in rows.tolist():
                if self.rngs[i] is not None:
                    self.block[i] = self.rngs[i].standard_normal(self.block.shape[1:])
            self.at = 0
        self.at += 1
        return self.block[rows, self.at - 1]


class BatchPlant:
    """N quadrotors, each with its own true parameters and wind (``QuadrotorSim`` of one
    vehicle each, stepped together). ``step(rows, x, u, dt)`` advances the vehicles ``rows``
    (indices into the N) from states x (len(rows), 12) under commands u (len(rows), 4), both
    already finite and u within the motor range (the flight's gate and rounding)."""

    def __init__(self, params, winds, *, substeps: int, ground_z_m: float, compiled: bool):
        n = len(params)
        self.n = n
        self.substeps = substeps
        self.ground = float(ground_z_m)
        self.compiled = compiled
        cs = [model_constants(p) for p in params]
        self.c = np.array([[getattr(c, f) for f in _CONSTANTS] for c in cs])  # (N, 9)
        self.u_min = np.array([p.u_min_v2 for p in params])
        self.u_max = np.array([p.u_max_v2 for p in params])
        self.tau = np.array([p.motor_time_constant_s or 0.0 for p in params])
        self.lag = np.array([p.motor_time_constant_s is not None for p in params])
        self.motor = np.zeros((n, 4))
        self.landed = np.zeros(n, dtype=bool)
        self.touchdown = np.zeros(n)
        mean = np.zeros((n, 3))
        std = np.zeros((n, 3))
        tau_g = np.ones(n)
        self.gusty = np.zeros(n, dtype=bool)
        rngs = []
        for i, w in enumerate(winds):
            if w is not None:
                mean[i], std[i] = w.mean_ned_mps, w.gust_std_ned_mps
                tau_g[i] = w.gust_time_constant_s
                self.gusty[i] = w.has_gusts
            # QuadrotorSim.reset: the gust starts from one draw of (1, 3), then one per step
            rngs.append(np.random.default_rng(w.seed) if self.gusty[i] else None)
        self.mean, self.std, self.tau_gust = mean, std, tau_g
        self._gusts = _Draws(rngs, 3)
        self.gust = self._gusts.next(np.arange(n)) * std
        self._gust_dt = math.nan
        self._first = True
        self._lag_h = math.nan
        if compiled:
            self._rows = _compiled.kernels().plant_rows

    def _lag_factors(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(N,) e^(-h/2 tau), e^(-h/tau) (0 without lag), by math.exp as QuadrotorSim."""
        if self._lag_h != h:
            self._lag_h = h
            self._e = (
                np.array([math.exp(-0.5 * h / t) if t > 0 else 0.0 for t in self.tau]),
                np.array([math.exp(-h / t) if t > 0 else 0.0 for t in self.tau]),
            )
        return self._e

    def _bias(self, rows: np.ndarray, dt: float) -> np.ndarray:
        """(3, len(rows)) g e3 + (kd/m) wind, the gusts advanced one period first."""
        if self._gust_dt != dt:  # QuadrotorSim._advance_gust's factors, by math.exp
            self._gust_dt = dt
            a = [math.exp(-dt / t) for t in self.tau_gust]
            self._gust_a = np.array(a)[:, None]
            self._gust_sig = self.std * np.array([math.sqrt(1.0 - e * e) for e in a])[:, None]
        xi = self._gusts.next(rows)
        if self.gusty.any():
            g = self._gust_a[rows] * self.gust[rows] + self._gust_sig[rows] * xi
            self.gust[rows] = np.where(self.gusty[rows, None], g, 0.0)
        w = np.where(self.gusty[rows, None], self.mean[rows] + self.gust[rows], self.mean[rows])
        kdm = self.c[rows, _CONSTANTS.index("kd_over_m")]
        g = self.c[rows, _CONSTANTS.index("gravity")]
        return np.array([kdm * w[:, 0], kdm * w[:, 1], g + kdm * w[:, 2]])

    def step(self, rows: np.ndarray, x: np.ndarray, u: np.ndarray, dt: float):
        """(new states (len(rows), 12), diverged (len(rows),) bool)."""
        u = np.minimum(np.maximum(u, self.u_min[rows, None]), self.u_max[rows, None])
        if self._first:  # QuadrotorSim: the lagged motors start at the first command
            self.motor[rows] = u
            self._first = False
        bias = self._bias(rows, dt)
        h = dt / self.substeps
        lag = self.lag[rows]
        e_half, e_full = self._lag_factors(h)
        e_half, e_full = e_half[rows], e_full[rows]
        if self.compiled:
            out = np.empty_like(x)
            motor = np.ascontiguousarray(self.motor[rows])
            landed = self.landed[rows].copy()
            touchdown = self.touchdown[rows].copy()
            self._rows(
                np.ascontiguousarray(x), np.ascontiguousarray(u), np.ascontiguousarray(bias.T),
                np.ascontiguousarray(self.c[rows]), lag, e_half, e_full, motor,
                self.substeps, h, self.ground, landed, touchdown, out,
            )  # fmt: skip
        else:
            out, motor, landed, touchdown = self._step_rows(
                rows, x, u, bias, h, lag, e_half, e_full
            )
        self.motor[rows] = motor
        self.landed[rows] = landed
        self.touchdown[rows] = touchdown
        return out, ~np.isfinite(out.sum(axis=1))

    def _step_rows(self, rows, x, u, bias, h, lag, e_half, e_full):
        """The numpy reference: ``QuadrotorSim._step_batch``'s rows, constants per vehicle."""
        c = SimpleNamespace(**{f: self.c[rows, j] for j, f in enumerate(_CONSTANTS)})
        s = list(np.array(x.T, order="C"))
        uc = u.T
        m = self.motor[rows].T
        a = input_accels(uc, c)
        contact = self.landed[rows].copy()
        touchdown = self.touchdown[rows].copy()
        e_half, e_full = e_half[None, :], e_full[None, :]
        for _ in range(self.substeps):
            m_mid = uc + (m - uc) * e_half
            m_end = uc + (m - uc) * e_full
            a1 = tuple(np.where(lag, v, w) for v, w in zip(input_accels(m, c), a, strict=True))
            a2 = tuple(np.where(lag, v, w) for v, w in zip(input_accels(m_mid, c), a, strict=True))
            a3 = tuple(np.where(lag, v, w) for v, w in zip(input_accels(m_end, c), a, strict=True))
            s = _rk4(s, a1, a2, a3, bias, c, np, h)
            m = np.where(lag, m_end, uc)
            now = s[Z] >= self.ground
            if now.any():
                first = now & ~contact
                touchdown[first] = s[VZ][first]
                s[Z] = np.where(now, self.ground, s[Z])
                for i in _ZEROED:
                    s[i] = np.where(now, 0.0, s[i])
            contact = now
        return np.stack(s, axis=1), m.T, contact, touchdown


class BatchCascade:
    """The cascade of N vehicles with per-vehicle memory (integral, held yaw), as each
    vehicle's ``QuadrotorCascade`` of the single flight; the kernel compiled or on rows."""

    def __init__(self, controller: QuadrotorCascade, n: int, *, compiled: bool):
        self.constants = controller.constants
        self.compiled = compiled
        self.integral = np.zeros((n, 3))
        self.yaw_hold = np.full(n, math.nan)  # NaN: not held yet (reset)
        # the disturbance estimate's memory (QuadrotorCascade.disturbance), per vehicle
        est = controller.disturbance
        self.disturbance = None if est is None else est.constants
        self.has_prev = np.zeros(n, dtype=bool)  # False: no previous state and command
        self.v_prev, self.b3_prev, self.d = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3))
        self.u_prev = np.zeros((n, 4))
        if compiled:
            ns = _compiled.kernels()
            self._rows, self._dist_rows = ns.cascade_rows, ns.disturbance_rows
            self._record = _compiled.as_record(self.constants)
            if est is not None:
                self._dist_record = _compiled.as_record(est.constants)

    def reset(self, i: int) -> None:
        self.integral[i] = 0.0
        self.yaw_hold[i] = math.nan
        self.has_prev[i] = False
        self.d[i] = 0.0

    def _estimate(self, rows: np.ndarray, states: np.ndarray) -> np.ndarray:
        """(n, 3) the disturbance estimates (``AccelDisturbanceEstimator.update_components``
        of each vehicle: zeros on its first step after a reset)."""
        n = len(rows)
        args = (self.v_prev[rows], self.b3_prev[rows], self.u_prev[rows], self.d[rows])
        if self.compiled:
            d, b3 = np.empty((n, 3)), np.empty((n, 3))
            self._dist_rows(states, *args, self._dist_record, d, b3)
        else:
            v, b, u, dp = (tuple(a.T) for a in args)
            d, b3 = disturbance_kernel(tuple(states.T), v, b, u, dp, self.disturbance, ARRAY_OPS)
            d, b3 = np.stack(d, axis=1), np.stack(b3, axis=1)
        d = np.where(self.has_prev[rows, None], d, 0.0)
        self.d[rows], self.b3_prev[rows], self.v_prev[rows] = d, b3, states[:, 3:6]
        self.has_prev[rows] = True
        return d

    def step(self, rows: np.ndarray, states: np.ndarray, refs: np.ndarray, yaw: np.ndarray):
        """rows: vehicle indices; states (n, 12), refs (n, 12), yaw (n,) (NaN: hold). Returns
        (u (n, 4), flags (n, 4): saturated, tilt limited, tilt bound, accel bound, finite
        wrench (n,))."""
        held = np.isnan(yaw)
        fresh = held & np.isnan(self.yaw_hold[rows])
        self.yaw_hold[rows[fresh]] = states[fresh, PSI]
        yaw_d = np.where(held, self.yaw_hold[rows], yaw)
        self.yaw_hold[rows] = yaw_d
        n = len(rows)
        if self.disturbance is not None:  # the stage between the state and the kernel
            d = self._estimate(rows, states)
            acc, jerk = feed_forward(tuple(refs[:, 6:9].T), tuple(refs[:, 9:12].T), tuple(d.T),
                                     self.constants.kd_over_m)  # fmt: skip
            refs = refs.copy()
            refs[:, 6:9], refs[:, 9:12] = np.stack(acc, axis=1), np.stack(jerk, axis=1)
        if self.compiled:
            u, integ = np.empty((n, 4)), np.empty((n, 3))
            flags, wrench = np.empty((n, 4), dtype=bool), np.empty((n, 4))
            self._rows(states, refs, np.ascontiguousarray(self.integral[rows]), yaw_d,
                       self._record, u, integ, flags, wrench)  # fmt: skip
        else:
            with np.errstate(over="ignore", invalid="ignore"):
                r = cascade_kernel(
                    np.ascontiguousarray(states.T), np.ascontiguousarray(refs.T),
                    tuple(self.integral[rows].T), yaw_d, self.constants, ARRAY_OPS,
                )  # fmt: skip
            u, integ = np.stack(r[6][1], axis=1), np.stack(r[8], axis=1)
            flags = np.stack([r[6][2], r[7], r[9][0], r[9][1]], axis=1)
            wrench = np.stack(r[5], axis=1)
        self.integral[rows] = integ
        self.u_prev[rows] = u
        return u, flags, np.isfinite(wrench.sum(axis=1))


def _check_configs(configs: list[FlightConfig]) -> FlightConfig:
    first = configs[0]
    for c in configs[1:]:
        for name in ("control_hz", "physics_hz", "controller_params", "navigator", "timeout_s"):
            if getattr(c, name) != getattr(first, name):
                raise InvalidInputError(
                    f"fly_batch: every config must share {name} (the batch steps together); "
                    "fly runs that differ in it in separate batches"
                )
    return first


def _column(rec: _Record, name: str, i: int, n: int) -> np.ndarray:
    """Vehicle i's first n steps of one of the batch record's arrays."""
    return np.ascontiguousarray(getattr(rec, name)[:n, i])


def _references(setpoints: list, rows: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """(refs (n, 12): position, velocity, acceleration, jerk (zeros where not given), yaw (n,)
    (NaN: hold)) of the flying vehicles' setpoints."""
    refs = np.zeros((len(rows), 12))
    yaw = np.full(len(rows), math.nan)
    for j, i in enumerate(rows):
        sp = setpoints[i]
        refs[j, 0:3] = sp.position_ned
        for k, v in enumerate((sp.velocity_ned, sp.acceleration_ned, sp.jerk_ned)):
            if v is not None:
                refs[j, 3 + 3 * k : 6 + 3 * k] = v
        if sp.yaw_rad is not None:
            yaw[j] = sp.yaw_rad
    return refs, yaw


def fly_batch(
    mission: Mission, configs: list[FlightConfig], *, compiled: bool | None = None
) -> list[FlightResult | UAutopilotError]:
    """Fly ``mission`` once per config (module docstring): for each, the ``FlightResult`` of
    ``sim.flight.fly_mission(mission, config)`` (its ``events`` left empty: the summary has
    what it needs of them), or the ``UAutopilotError`` it raised. The configs must share the
    rates, time limit, navigator and controller parameters. compiled: numba kernels (default
    when numba is installed) or the numpy rows."""
    if not configs:
        return []
    compiled = default_compiled() if compiled is None else bool(compiled)
    if compiled:
        _compiled.require()
    cfg = _check_configs(configs)
    n = len(configs)
    dt = cfg.dt
    stack = QuadrotorStack(mission.home, dt, params=cfg.controller_params, navigator=cfg.navigator)
    try:
        stack.validate(mission)  # the same for every run: the mission and limits are shared
    except UAutopilotError as exc:
        return [exc] * n
    guidance = []
    for _ in range(n):
        g = Guidance(mission.home, cfg.navigator)  # QuadrotorStack's, one per vehicle
        g.set_mission(mission)
        g.set_rally_points(mission.rally_points)
        guidance.append(g)
    cascade = BatchCascade(stack.controller, n, compiled=compiled)
    plant = BatchPlant(
        [c.plant_params for c in configs], [c.wind for c in configs],
        substeps=cfg.substeps, ground_z_m=0.0, compiled=compiled,
    )  # fmt: skip
    u_lo, u_hi = cfg.controller_params.u_min_v2, cfg.controller_params.u_max_v2
    timeout = (
        cfg.timeout_s
        if cfg.timeout_s is not None
        else 3.0 * _nominal_duration(mission, cfg.navigator)
    )
    n_steps = math.ceil(timeout / dt)
    rec = _Record(min(n_steps, _FIRST_CAPACITY), n)
    noisy = np.array([c.sensor_noise_std is not None for c in configs])
    noise_std = np.array([c.sensor_noise_std or (0.0,) * 12 for c in configs])
    noise = _Draws(
        [np.random.default_rng(c.sensor_noise_seed) if noisy[i] else None
         for i, c in enumerate(configs)], 12,
    )  # fmt: skip
    x = np.zeros((n, 12))
    reached: list[list[int]] = [[] for _ in range(n)]
    takeoff = np.full(n, math.nan)
    was_flying = np.zeros(n, dtype=bool)
    results: list = [None] * n
    ends = np.zeros(n, dtype=int)
    completed = np.zeros(n, dtype=bool)
    reasons = ["timeout"] * n
    active = list(range(n))
    setpoints: list = [None] * n
    y = np.zeros((n, 12))
    for k in range(n_steps):
        if not active:
            break
        t = k * dt
        flying_rows, outputs, failed = [], {}, []
        rows = np.array(active, dtype=int)
        seen = x[rows] + noise_std[rows] * noise.next(rows)  # a noisy sensor, where asked for
        seen = np.where(noisy[rows, None], seen, x[rows])
        for j, i in enumerate(active):  # --- per vehicle: the link's state, guidance --------
            try:
                y[i] = measure(seen[j])  # the state as the vehicle link reports it
                gi = guidance[i]
                if k == 1:
                    for ok, why in (gi.can_arm(False), gi.start_mission()):
                        if not ok:
                            raise InvalidInputError(f"the mission cannot start: {why}")
                    gi.set_armed(True)
                g = gi.step(y[i], dt)
            except UAutopilotError as exc:
                results[i] = exc
                failed.append(i)
                continue
            outputs[i] = g
            flying = g.armed and g.setpoint is not None
            if flying and not was_flying[i]:
                cascade.reset(i)
            was_flying[i] = flying
            if flying:
                flying_rows.append(i)
                setpoints[i] = g.setpoint
                if math.isnan(takeoff[i]):
                    takeoff[i] = t
        for i in failed:
            active.remove(i)
        if not active:
            break
        rows = np.array(active, dtype=int)
        u = np.zeros((len(rows), 4))
        flags = np.zeros((len(rows), 4), dtype=bool)
        if flying_rows:  # --- the cascade of the flying vehicles -----------------------------
            fr = np.array(flying_rows, dtype=int)
            refs, yaw = _references(setpoints, flying_rows)
            uf, ff, finite = cascade.step(fr, y[fr], refs, yaw)
            where = np.searchsorted(rows, fr)
            # the gate (stack.motor_gate) and the link's float32 command (measure_actuators)
            uf = np.clip(uf, u_lo, u_hi)
            uf = (uf / U_MAX_V2).astype(np.float32).astype(float) * U_MAX_V2
            u[where] = np.minimum(np.maximum(uf, U_MIN_V2), U_MAX_V2)
            flags[where] = ff
            for j in np.flatnonzero(~finite):
                i = int(fr[j])
                results[i] = _non_finite_wrench(0)
        bad = [i for i in active if results[i] is not None]
        if bad:
            keep = np.array([results[i] is None for i in active])
            rows, u, flags = rows[keep], u[keep], flags[keep]
            active = [i for i in active if results[i] is None]
            if not active:
                break
        x_new, diverged = plant.step(rows, x[rows], u, dt)  # --- the plant ------------------
        for j in np.flatnonzero(diverged):
            i = int(rows[j])
            results[i] = QuadrotorSim._diverged(x[i])
        x[rows] = x_new
        if k == rec.capacity:  # --- the record ---------------------------------------------
            rec.grow()
        rec.states[k, rows] = x_new
        rec.commands[k, rows] = u
        flying_mask = np.array([was_flying[i] for i in rows], dtype=bool)
        rec.saturated[k, rows] = flags[:, 0] & flying_mask
        done = []
        for j, i in enumerate(rows.tolist()):
            if results[i] is not None:
                done.append(i)
                continue
            g = outputs[i]
            rec.setpoints[k, i] = g.setpoint.position_ned if g.setpoint is not None else y[i, 0:3]
            if flying_mask[j]:
                rec.limits[k, i] = (float(flags[j, 2]), float(flags[j, 3]),
                                    1.0 if g.speed_limited else 0.0)  # fmt: skip
            rec.cruising[k, i] = g.phase == NavPhase.CRUISE
            rec.item_index[k, i] = -1 if g.mission_seq is None else g.mission_seq
            for ev in g.events:
                if isinstance(ev, ItemReached):
                    reached[i].append(ev.seq)
                elif isinstance(ev, MissionComplete):
                    completed[i] = True
            if completed[i]:
                reasons[i] = "mission complete"
                ends[i] = k + 1
                done.append(i)
        if done:
            active = [i for i in active if i not in done]
    for i in active:  # the time limit
        ends[i] = n_steps
    for i in range(n):
        if results[i] is not None:
            continue
        m = int(ends[i])
        cols = {name: _column(rec, name, i, m) for name, _, _ in _Record._FIELDS}
        summary = summarise(
            states=cols["states"], commands=cols["commands"], setpoints=cols["setpoints"],
            saturated=cols["saturated"], cruising=cols["cruising"],
            item_index=cols["item_index"], dt=dt, reached=reached[i],
            items_total=len(mission.items), completed=bool(completed[i]), reason=reasons[i],
            takeoff_time_s=takeoff[i], limits=cols["limits"],
            record=guidance[i].mission_record, mission=mission,
        )  # fmt: skip
        results[i] = FlightResult(
            summary=summary, t=np.arange(1, m + 1) * dt, states=cols["states"],
            commands=cols["commands"], setpoints=cols["setpoints"],
            saturated=cols["saturated"], cruising=cols["cruising"],
            item_index=cols["item_index"], limits=cols["limits"], events=(),
        )  # fmt: skip
    return results


def warm_up() -> None:
    """Compile the batch's kernels (numba compiles on the first call, once per process, a few
    seconds) with one step of two hovering vehicles: start-up time, not flight time."""
    from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

    params = THESIS_QUADROTOR
    plant = BatchPlant([params, params], [None, None], substeps=1, ground_z_m=0.0, compiled=True)
    rows = np.arange(2)
    x = np.zeros((2, 12))
    x[:, 2] = -1.0
    cascade = BatchCascade(QuadrotorCascade(params), 2, compiled=True)
    u, _, _ = cascade.step(rows, x, np.zeros((2, 12)), np.zeros(2))
    plant.step(rows, x, u, 0.004)
