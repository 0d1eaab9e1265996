"""The F-16's state and command vectors: named slices of numpy arrays, SI units, NED / FRD.

The simulator (``sim.f16``) fills the state from JSBSim every step; the autopilot reads it. The
first twelve entries have the layout of the quadrotor's state
(``uautopilot.vehicles.quadrotor.dynamics``)
so the same telemetry and HIL encoders apply::

    x = [n e d | vn ve vd | phi theta psi | p q r | airspeed alpha beta | alt agl | fuel
         | throttle_pos n2 | nz mach thrust]

==============  ====  =========================================================================
name            unit  meaning
==============  ====  =========================================================================
N, E, D         m     position in the local NED frame with its origin at home
                      (``uautopilot.geodesy.geodetic_to_ned``: down = -(alt - home alt))
VN, VE, VD      m/s   velocity over ground, NED (still air: also the air-relative velocity)
PHI THETA PSI   rad   ZYX Euler angles of the body (FRD) relative to NED; psi in (-pi, pi]
P, Q, R         rad/s body rates about the FRD axes
AIRSPEED        m/s   true airspeed
ALPHA, BETA     rad   angle of attack, sideslip
ALT             m     altitude above mean sea level (geodetic)
AGL             m     height above the terrain below
FUEL            kg    fuel on board (all tanks)
THROTTLE_POS    -     throttle position, normalised as the command: 0 idle, 0.5 MIL, 1 full AB
N2              %     engine core speed (the spool-up lag of the throttle shows here)
NZ              g     normal load factor, positive for lift up (1 in level flight)
MACH            -     Mach number
THRUST          N     engine thrust
==============  ====  =========================================================================

Command (p = 4), JSBSim's own normalised ``fcs/*-cmd-norm`` and in PX4's actuator-control order
(roll, pitch, yaw, throttle) so that the wire mapping is one-to-one::

    u = [aileron elevator rudder throttle]

- aileron in [-1, 1]: + rolls right (right stick).
- elevator in [-1, 1]: + is trailing edge down, nose down (stick forward); the trim is part of
  the command (no hidden pitch trim).
- rudder in [-1, 1]: + yaws the nose left (JSBSim's sign).
- throttle in [0, 1]: 0 idle, 0.5 MIL (full dry thrust), above 0.5 afterburner.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uautopilot.frames import ned_to_body
from uautopilot.validate import finite_array

#: the start fuel of a flight (kg in the internal tanks): 4,000 lb, 15 min at MIL near sea
#: level with 29 % left (``sim.f16``'s docstring); the simulator starts with it and the
#: autopilot is designed at it
DEFAULT_FUEL_KG = 4000.0 * 0.45359237

# --- state indices ----------------------------------------------------------------------------
N, E, D = 0, 1, 2
VN, VE, VD = 3, 4, 5
PHI, THETA, PSI = 6, 7, 8
P, Q, R = 9, 10, 11
AIRSPEED, ALPHA, BETA = 12, 13, 14
ALT, AGL = 15, 16
FUEL = 17
THROTTLE_POS, N2 = 18, 19
NZ, MACH, THRUST = 20, 21, 22
N_STATE = 23

POS = slice(0, 3)
VEL = slice(3, 6)
EULER = slice(6, 9)
RATES = slice(9, 12)

STATE_NAMES = (
    "n_m",
    "e_m",
    "d_m",
    "vn_m_s",
    "ve_m_s",
    "vd_m_s",
    "phi_rad",
    "theta_rad",
    "psi_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
    "airspeed_m_s",
    "alpha_rad",
    "beta_rad",
    "alt_amsl_m",
    "agl_m",
    "fuel_kg",
    "throttle_pos",
    "n2_pct",
    "nz_g",
    "mach",
    "thrust_n",
)

# --- command indices --------------------------------------------------------------------------
AILERON, ELEVATOR, RUDDER, THROTTLE = 0, 1, 2, 3
N_COMMAND = 4
COMMAND_NAMES = ("aileron", "elevator", "rudder", "throttle")
COMMAND_MIN = np.array([-1.0, -1.0, -1.0, 0.0])
COMMAND_MAX = np.array([1.0, 1.0, 1.0, 1.0])
COMMAND_MIN.setflags(write=False)
COMMAND_MAX.setflags(write=False)
#: Throttle command of full dry thrust (military power); above it the afterburner lights.
THROTTLE_MIL = 0.5


def still_air_data(phi, theta, psi, vn, ve, vd) -> tuple[float, float, float]:
    """(airspeed, alpha, beta) from the attitude and the NED velocity, in still air.

    The velocity rotated into the body (FRD, ZYX Euler angles) is (u, v, w); airspeed =
    |(u, v, w)|, alpha = atan2(w, u), beta = asin(v / airspeed). With no wind this is the
    simulator's air data (JSBSim's f16: to 1e-10 rad along a mission), so an autopilot that
    only gets attitude and velocity (MAVLink's HIL_STATE_QUATERNION, ODOMETRY) can fill
    AIRSPEED, ALPHA and BETA.
    """
    u, v, w = ned_to_body((vn, ve, vd), phi, theta, psi)
    speed = float(np.sqrt(u * u + v * v + w * w))
    if speed <= 0.0:
        return 0.0, 0.0, 0.0
    return speed, float(np.arctan2(w, u)), float(np.arcsin(v / speed))


def check_state(state, name: str = "state") -> np.ndarray:
    """Return ``state`` as a finite (N_STATE,) float array or raise InvalidInputError."""
    return finite_array(state, name, (N_STATE,))


def check_command(command, name: str = "command") -> np.ndarray:
    """Return ``command`` as a finite (4,) float array or raise InvalidInputError."""
    return finite_array(command, name, (N_COMMAND,))


@dataclass(frozen=True)
class F16State:
    """A readable view of one state vector (the fields of the table in the module docstring)."""

    n_m: float
    e_m: float
    d_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    p_rad_s: float
    q_rad_s: float
    r_rad_s: float
    airspeed_m_s: float
    alpha_rad: float
    beta_rad: float
    alt_amsl_m: float
    agl_m: float
    fuel_kg: float
    throttle_pos: float
    n2_pct: float
    nz_g: float
    mach: float
    thrust_n: float

    @classmethod
    def from_array(cls, state) -> F16State:
        x = check_state(state)
        return cls(*(float(v) for v in x))

    def as_array(self) -> np.ndarray:
        return np.array([getattr(self, name) for name in STATE_NAMES], dtype=float)

    @property
    def flight_path_rad(self) -> float:
        """Flight-path angle gamma (climb positive) from the NED velocity."""
        return float(np.arctan2(-self.vd_m_s, np.hypot(self.vn_m_s, self.ve_m_s)))

    @property
    def course_rad(self) -> float:
        """Course over ground (0 north, clockwise positive), from the NED velocity."""
        return float(np.arctan2(self.ve_m_s, self.vn_m_s))
