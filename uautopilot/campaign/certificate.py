"""Robustness certificate of the quadrotor cascade over a box of plant parameters (pure).

Thesis chapter 3's method (docs/thesis.md §3.4) in its sound discrete-time form, applied to
the flying controller (docs/thesis.md §5.6): the closed loop of the cascade, linearised about
hover, is x(k+1) = A(delta) x(k) with A affine in a few parameters delta; a box of delta is
quadratically stable when one P > 0 gives A'PA - P < 0 at every vertex (the Stein inequality,
thesis eq. (3.7) in discrete time; ``uautopilot.methods.robust``). The largest certified box
is found by bisection on its scale theta (what MATLAB's ``quadstab`` reports).

**The loop.** The controller believes the nominal vehicle (mass m, inertia I, motor constant
cm); the true vehicle has s_m m, s_I I, s_c cm. The allocation inverts the controller's M, so
the motors give s_c times the wrench asked for (thrust k cm u and drag torque b cm u both scale
with cm). The plant is the U-model the controller inverts: the Euler-discretised (5.17) at the
control period Ts (docs/thesis.md §5.4, §5.6). About hover (the integral holding the thrust
deficit) the loop splits into four independent axes (rows of A_d: ``CascadeConstants``):

- z, state [i_z, e_z, v_z]: v_z+ = (1 - rho) v_z + rho v_dz + Ts kd/m (rho - mu) v_z with
  v_dz = zi i_z + zp e_z + zv v_z, e_z+ = e_z + Ts v_z, i_z+ = i_z + Ts e_z;
- x (and y, its mirror), state [i, e, v, theta, q]: the commanded acceleration
  a = (v_d - v)/Ts + kd/m v asks for theta_d = -a / up, and up = g / rho at the equilibrium,
  so theta_d = -rho a / g; v+ = v - Ts (mu kd/m v + g theta) (T/m = g at hover);
  q+ = q + sigma (ra (theta - theta_d) + rr q - q), theta+ = theta + Ts q;
- yaw, state [psi, r]: r+ = r + sigma_z (ya psi + yr r - r), psi+ = psi + Ts r;

with rho = s_c / s_m (thrust per mass), mu = 1 / s_m (drag per mass), sigma = s_c / s_I (torque
per inertia) and pi = rho sigma (the theta_d term of the q row). A is affine in
(rho, mu, sigma, pi): the vertices of the box those span when (s_m, s_I, s_c) range over a
physical box are a polytope that contains the family: rho, mu and sigma each over their
range (their coupling through s_c and s_m is dropped: sound, possibly conservative) and pi at
rho sigma of the (rho, sigma) corners, exact because the convex hull of {(rho, sigma, rho
sigma)} over a rectangle is that of its four corner points (rho sigma is linear in each). The
Stein inequality is convex in A, so a P that holds at the vertices holds on the hull. A
certified box is therefore stable for every constant mass, inertia and motor constant in it,
and even for ones that vary in time.

What it does not cover: motor saturation, the tilt limit, motor lag, wind and noise (the
linearisation is about hover in still air), and the difference between the Euler U-model and
the RK4 simulator; the campaign's empirical boundary (``uautopilot.cli.campaign``) is where
those show.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.methods.robust import lyapunov_residual, quadratic_stability_certificate

#: the physical parameters of the box, in the order of the statement
NAMES = ("mass", "inertia", "motor_constant")
LABELS = {"mass": "mass", "inertia": "inertia", "motor_constant": "motor constant"}


@dataclass(frozen=True)
class LoopConstants:
    """What the linearised loop reads from the controller (``CascadeConstants``)."""

    ts: float
    gravity: float
    kd_over_m: float
    row_xy: tuple[float, float, float]  # [integral, position, velocity] -> next velocity
    row_z: tuple[float, float, float]
    row_att: tuple[float, float]  # [angle, Euler rate] -> next Euler rate
    row_yaw: tuple[float, float]

    @classmethod
    def of(cls, constants) -> LoopConstants:
        """From a ``QuadrotorCascade.constants``."""
        return cls(
            ts=constants.ts,
            gravity=constants.gravity,
            kd_over_m=constants.kd_over_m,
            row_xy=tuple(constants.row_xy),
            row_z=tuple(constants.row_z),
            row_att=tuple(constants.row_att),
            row_yaw=tuple(constants.row_yaw),
        )


def z_loop(lc: LoopConstants, rho: float, mu: float) -> np.ndarray:
    """[i_z, e_z, v_z] -> next (module docstring)."""
    ts, kdm = lc.ts, lc.kd_over_m
    zi, zp, zv = lc.row_z
    v_row = [rho * zi, rho * zp, 1.0 - rho + rho * zv + ts * kdm * (rho - mu)]
    return np.array([[1.0, ts, 0.0], [0.0, 1.0, ts], v_row])


def horizontal_loop(
    lc: LoopConstants, rho: float, mu: float, sigma: float, pi: float, sign: float = 1.0
) -> np.ndarray:
    """[i, e, v, tilt, rate] -> next, x axis (``sign`` = +1: tilt = theta, rate = q) or y axis
    (-1: tilt = phi, rate = p, where +phi accelerates +y); ``pi`` stands for rho sigma."""
    ts, g, kdm = lc.ts, lc.gravity, lc.kd_over_m
    ci, cp, cv = lc.row_xy
    ra, rr = lc.row_att
    # a = (v_d - v)/Ts + kd/m v with v_d = ci i + cp e + cv v; tilt_d = -sign rho a / g
    a = np.array([ci / ts, cp / ts, (cv - 1.0) / ts + kdm, 0.0, 0.0])
    # rate+ = rate + sigma (ra (tilt - tilt_d) + rr rate - rate), -sigma ra tilt_d = sign pi ra a/g
    rate_row = sign * pi * (ra / g) * a
    rate_row = rate_row + np.array([0.0, 0.0, 0.0, sigma * ra, 1.0 + sigma * (rr - 1.0)])
    return np.array(
        [
            [1.0, ts, 0.0, 0.0, 0.0],
            [0.0, 1.0, ts, 0.0, 0.0],
            [0.0, 0.0, 1.0 - ts * mu * kdm, -sign * ts * g, 0.0],
            [0.0, 0.0, 0.0, 1.0, ts],
            rate_row,
        ]
    )


def yaw_loop(lc: LoopConstants, sigma: float) -> np.ndarray:
    """[psi, r] -> next."""
    ya, yr = lc.row_yaw
    return np.array([[1.0, lc.ts], [sigma * ya, 1.0 + sigma * (yr - 1.0)]])


def axis_loops(lc: LoopConstants, s_m: float, s_i, s_c: float) -> dict[str, np.ndarray]:
    """The four axis loops of the true vehicle (s_m, (s_ix, s_iy, s_iz) or one s_i, s_c)."""
    ix, iy, iz = (float(s_i),) * 3 if np.ndim(s_i) == 0 else (float(v) for v in s_i)
    rho, mu = s_c / s_m, 1.0 / s_m
    return {
        "x": horizontal_loop(lc, rho, mu, s_c / iy, rho * s_c / iy, +1.0),
        "y": horizontal_loop(lc, rho, mu, s_c / ix, rho * s_c / ix, -1.0),
        "z": z_loop(lc, rho, mu),
        "yaw": yaw_loop(lc, s_c / iz),
    }


@dataclass(frozen=True)
class Box:
    """Ranges (lo, hi) of the true/controller ratios: mass, inertia (all axes), motor constant."""

    mass: tuple[float, float]
    inertia: tuple[float, float]
    motor_constant: tuple[float, float]

    def __post_init__(self) -> None:
        for name in NAMES:
            lo, hi = getattr(self, name)
            if not (0.0 < lo <= hi and math.isfinite(hi)):
                raise InvalidInputError(f"box {name}: [{lo}, {hi}]; need 0 < lo <= hi")

    def contains(self, mass, inertia, motor_constant) -> np.ndarray:
        ok = np.ones(np.shape(mass), dtype=bool)
        for name, v in zip(NAMES, (mass, inertia, motor_constant), strict=True):
            lo, hi = getattr(self, name)
            ok &= (np.asarray(v) >= lo) & (np.asarray(v) <= hi)
        return ok

    def scaled(self, centre: Box, theta: float) -> Box:
        """centre's midpoint +/- theta times this box's half widths."""
        out = {}
        for name in NAMES:
            lo, hi = getattr(self, name)
            c = 0.5 * sum(getattr(centre, name))
            out[name] = (c - theta * 0.5 * (hi - lo), c + theta * 0.5 * (hi - lo))
        return Box(**out)


def derived_ranges(box: Box) -> dict[str, tuple[float, float]]:
    """Ranges of rho = s_c/s_m, mu = 1/s_m, sigma = s_c/s_I, pi = rho sigma over the box."""
    (m0, m1), (i0, i1), (c0, c1) = box.mass, box.inertia, box.motor_constant
    return {
        "rho": (c0 / m1, c1 / m0),
        "mu": (1.0 / m1, 1.0 / m0),
        "sigma": (c0 / i1, c1 / i0),
        "pi": (c0 * c0 / (m1 * i1), c1 * c1 / (m0 * i0)),
    }


def box_vertices(lc: LoopConstants, box: Box) -> dict[str, tuple[np.ndarray, ...]]:
    """Per axis, the loop at every vertex of the derived box (it contains the family)."""
    r = derived_ranges(box)
    out: dict[str, list[np.ndarray]] = {"x": [], "y": [], "z": [], "yaw": []}
    # pi = rho sigma at the (rho, sigma) corners: the convex hull of {(rho, sigma, rho sigma)}
    # over a rectangle is that of its four corner points (rho sigma is linear in each)
    for rho, mu, sigma in itertools.product(r["rho"], r["mu"], r["sigma"]):
        out["x"].append(horizontal_loop(lc, rho, mu, sigma, rho * sigma, +1.0))
        out["y"].append(horizontal_loop(lc, rho, mu, sigma, rho * sigma, -1.0))
    for rho, mu in itertools.product(r["rho"], r["mu"]):
        out["z"].append(z_loop(lc, rho, mu))
    for sigma in r["sigma"]:
        out["yaw"].append(yaw_loop(lc, sigma))
    return {k: _unique(v) for k, v in out.items()}


def _unique(mats: list[np.ndarray]) -> tuple[np.ndarray, ...]:
    seen, out = set(), []
    for m in mats:
        key = m.tobytes()
        if key not in seen:
            seen.add(key)
            out.append(m)
    return tuple(out)


def certify(
    vertices: dict[str, tuple[np.ndarray, ...]],
) -> dict[str, np.ndarray] | None:
    """A common Lyapunov matrix per axis (discrete Stein LMI), or None if any axis fails."""
    found = {}
    for axis, verts in vertices.items():
        with warnings.catch_warnings():  # "may be inaccurate": the answer is checked anyway
            warnings.simplefilter("ignore", UserWarning)
            p = quadratic_stability_certificate(verts, "discrete")
        if p is None:
            return None
        found[axis] = p
    return found


def largest_scale(
    certified: Callable[[float], object | None],
    theta_max: float,
    tol: float,
    start: float = 0.0,
) -> tuple[float, object | None, int]:
    """Bisection: the largest theta in [0, theta_max] with ``certified(theta)`` not None.

    Returns (theta, its certificate, solves); theta = 0 with None if even theta = 0 fails.
    Feasibility is monotone in theta because the boxes are nested. ``start``: a scale tried
    first as the lower end (if it fails, the search goes on in [0, start]).
    """
    solves = 1
    top = certified(theta_max)
    if top is not None:
        return theta_max, top, solves
    lo, hi, best = 0.0, theta_max, None
    if 0.0 < start < theta_max:
        solves += 1
        best = certified(start)
        if best is not None:
            lo = start
        else:
            hi = start
    if best is None:
        solves += 1
        best = certified(0.0)
        if best is None:
            return 0.0, None, solves
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        solves += 1
        c = certified(mid)
        if c is not None:
            lo, best = mid, c
        else:
            hi = mid
    return lo, best, solves


@dataclass(frozen=True)
class Certificate:
    """The largest certified box: ``theta`` times the campaign box's half widths."""

    campaign_box: Box
    theta: float
    box: Box
    lyapunov: dict[str, np.ndarray] | None  # per axis
    residual: float  # max over axes and vertices of the largest eigenvalue of A'PA - P
    solves: int
    reached_cap: bool
    varying: tuple[str, ...]

    def statement(self) -> str:
        parts = [
            f"{LABELS[n]} in [{getattr(self.box, n)[0]:.3f}, {getattr(self.box, n)[1]:.3f}]"
            for n in NAMES
        ]
        what = "certified stable (common quadratic Lyapunov function, linearised about hover)"
        if self.lyapunov is None:
            return "no box certified: the nominal loop itself has no quadratic certificate"
        return (
            f"{what} for all " + " x ".join(parts) + f" (true / the controller's; theta = "
            f"{self.theta:.3f} x the campaign's box"
            + (", the search bound" if self.reached_cap else "")
            + ")"
        )


def largest_certified_box(
    lc: LoopConstants, campaign_box: Box, tol: float = 1e-3, theta_max: float | None = None
) -> Certificate:
    """The largest box centred on the campaign's, scaled from it, that is certified.

    Parameters the campaign does not vary keep their value. ``theta_max`` defaults to the
    largest scale that keeps every lower bound > 0 (capped at 20).
    """
    varying = tuple(n for n in NAMES if getattr(campaign_box, n)[1] > getattr(campaign_box, n)[0])
    if not varying:
        raise InvalidInputError(
            "certificate: the campaign varies none of mass, inertia, motor constant"
        )
    if theta_max is None:
        theta_max = default_cap(campaign_box)

    def attempt(theta: float):
        box = campaign_box.scaled(campaign_box, theta)
        verts = box_vertices(lc, box)
        cert = certify(verts)
        return None if cert is None else (box, verts, cert)

    theta, found, solves = largest_scale(attempt, theta_max, tol)
    if found is None:
        return Certificate(campaign_box, 0.0, campaign_box.scaled(campaign_box, 0.0), None,
                           math.nan, solves, False, varying)  # fmt: skip
    box, verts, cert = found
    residual = max(lyapunov_residual(cert[a], verts[a], "discrete") for a in verts)
    return Certificate(
        campaign_box, theta, box, cert, residual, solves, theta == theta_max, varying
    )


def spectral_radius(lc: LoopConstants, s_m: float, s_i: float, s_c: float) -> float:
    """Largest |eigenvalue| over the four axis loops of one frozen vehicle."""
    return max(
        float(np.max(np.abs(np.linalg.eigvals(a)))) for a in axis_loops(lc, s_m, s_i, s_c).values()
    )


def frozen_scale(
    lc: LoopConstants, campaign_box: Box, theta_max: float, tol: float = 1e-3, grid: int = 5
) -> float:
    """The largest theta at which every frozen vehicle on a grid^3 of the scaled box has a
    stable linear loop (spectral radius < 1): an upper estimate of what can be certified."""

    def stable(theta: float):
        box = campaign_box.scaled(campaign_box, theta)
        axes = [np.linspace(*getattr(box, n), grid) for n in NAMES]
        for m, i, c in itertools.product(*axes):
            if spectral_radius(lc, m, i, c) >= 1.0:
                return None
        return True

    return largest_scale(stable, theta_max, tol)[0]


def default_cap(campaign_box: Box) -> float:
    """The largest scale that keeps every varying lower bound >= 0.1 x its centre (and at
    most 20): a vehicle of a tenth of the mass or inertia it is believed to have is far
    outside anything a campaign asks about."""
    caps = [20.0]
    for n in NAMES:
        lo, hi = getattr(campaign_box, n)
        if hi > lo:
            caps.append(0.9 * (0.5 * (lo + hi)) / (0.5 * (hi - lo)))
    return min(caps)


def box_corners(box: Box) -> list[tuple[float, float, float]]:
    """The (mass, inertia, motor constant) corners of a box (fewer where a range is a point)."""
    axes = [sorted(set(getattr(box, n))) for n in NAMES]
    return list(itertools.product(*axes))


def empirical_scale(
    converge: Callable[[list[tuple[float, float, float]]], list[bool]],
    campaign_box: Box,
    theta_max: float,
    tol: float = 0.05,
    start: float = 0.0,
) -> float:
    """The largest scale whose box corners all converge, by bisection on [0, theta_max]
    (``start``, e.g. the certified scale, tried first as the lower end).

    ``converge(corners)`` flies (or simulates) each frozen vehicle and says which converged
    (the command line flies the mission on the cluster). Corners only: an interior vehicle
    that fails while every corner flies is not looked for.
    """

    def ok(theta: float):
        corners = box_corners(campaign_box.scaled(campaign_box, theta))
        return True if all(converge(corners)) else None

    return largest_scale(ok, theta_max, tol, start)[0]


def single_parameter_boxes(campaign_box: Box) -> dict[str, Box]:
    """For each varying parameter, the campaign box with only that one varying."""
    out = {}
    for n in NAMES:
        lo, hi = getattr(campaign_box, n)
        if hi > lo:
            fixed = {m: (0.5 * sum(getattr(campaign_box, m)),) * 2 for m in NAMES if m != n}
            out[n] = Box(**{n: (lo, hi)}, **fixed)
    return out


def format_interval_table(rows: list[tuple[str, Box, dict[str, float]]]) -> str:
    """rows: (what varies, the campaign box, {method: theta}); prints each box's intervals."""
    methods = list(rows[0][2]) if rows else []
    lines = [f"{'varied':<22}" + "".join(f"{m:>38}" for m in methods)]
    for label, box, thetas in rows:
        for n in NAMES:
            lo, hi = getattr(box, n)
            if hi == lo:
                continue
            cells = []
            for m in methods:
                b = box.scaled(box, thetas[m])
                a, z = getattr(b, n)
                cells.append(f"{LABELS[n]} [{a:.3f}, {z:.3f}] {thetas[m]:5.2f}x")
            lines.append(f"{label:<22}" + "".join(f"{c:>38}" for c in cells))
            label = ""
    return "\n".join(lines)


__all__ = [
    "NAMES",
    "Box",
    "Certificate",
    "LoopConstants",
    "axis_loops",
    "box_corners",
    "box_vertices",
    "certify",
    "default_cap",
    "derived_ranges",
    "empirical_scale",
    "format_interval_table",
    "frozen_scale",
    "horizontal_loop",
    "largest_certified_box",
    "largest_scale",
    "single_parameter_boxes",
    "spectral_radius",
    "yaw_loop",
    "z_loop",
]
