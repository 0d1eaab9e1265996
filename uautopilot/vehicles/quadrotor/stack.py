"""The quadrotor's flight stack: guidance, the U-state-space cascade, and the motor gate.

``QuadrotorStack`` is what the MAVLink runtime (``mavlink_bridge.runtime``) and the in-process
flight (``sim.flight.fly_mission``) both run each control step, so the two fly the same code
(``uautopilot.vehicles.stack`` describes the interface):

1. guidance (``Guidance``): what the ground station asked -> a position setpoint, or None;
2. controller: the cascade (or any ``step(state, setpoint, dt) -> u``, e.g. a baseline) while
   armed with a setpoint; reset when it starts flying;
3. ``motor_gate``: motors off unless armed and flying, NaN or Inf -> off, each motor clipped
   to the vehicle's range ``[u_min_v2, u_max_v2]`` (``QuadrotorParams``).

The stack's tunables have PX4's parameter names where PX4 has one (``to_navigator_params``,
``to_cascade_gains``); the parameter protocol's table (``mavlink_bridge.gcs.parameters``)
defines their defaults, ranges and units.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.mission.feasibility import DEFAULT_LIMITS, FeasibilityLimits, check_feasibility
from uautopilot.mission.geofence import LocalFence
from uautopilot.mission.model import HomePosition, Mission
from uautopilot.vehicles.quadrotor.cascade import CascadeGains, QuadrotorCascade
from uautopilot.vehicles.quadrotor.guidance import Guidance, GuidanceOutput
from uautopilot.vehicles.quadrotor.navigator import NavigatorParams, NavPhase
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams


def motor_gate(u: np.ndarray, flying: bool, params: QuadrotorParams) -> np.ndarray:
    """The command the motors may be given: zeros unless ``flying`` (armed with a setpoint) and
    finite, else each motor clipped to ``[params.u_min_v2, params.u_max_v2]`` (a new array)."""
    if not flying:
        return np.zeros(4)
    lo, hi = params.u_min_v2, params.u_max_v2
    if len(u) == 4:  # the common case without numpy calls: all four within the range
        a, b, c, d = u.tolist()
        if lo <= a <= hi and lo <= b <= hi and lo <= c <= hi and lo <= d <= hi:
            return u.copy()  # what np.clip returns for it (-0.0 stays -0.0); NaN fails
    if not np.all(np.isfinite(u)):
        return np.zeros(4)
    return np.clip(u, lo, hi)


def to_navigator_params(values: Mapping[str, float], base: NavigatorParams) -> NavigatorParams:
    """``base`` with the mission and navigator parameters of ``values`` (SI units)."""
    return replace(
        base,
        takeoff_alt_m=values["MIS_TAKEOFF_ALT"],
        acceptance_radius_m=values["NAV_ACC_RAD"],
        alt_acceptance_m=values["NAV_MC_ALT_RAD"],
        cruise_speed_m_s=values["MPC_XY_CRUISE"],
        max_speed_xy_m_s=values["MPC_XY_VEL_MAX"],
        max_climb_speed_m_s=values["MPC_Z_VEL_MAX_UP"],
        max_descent_speed_m_s=values["MPC_Z_VEL_MAX_DN"],
        accel_xy_m_s2=values["MPC_ACC_HOR"],
        jerk_m_s3=values["MPC_JERK_AUTO"],
        land_speed_m_s=values["MPC_LAND_SPEED"],
        land_alt1_m=values["MPC_LAND_ALT1"],
        land_alt2_m=values["MPC_LAND_ALT2"],
        yaw_rate_max_rad_s=math.radians(values["MPC_YAWRAUTO_MAX"]),
        rtl_alt_m=values["RTL_RETURN_ALT"],
    )


def to_cascade_gains(values: Mapping[str, float], base: CascadeGains) -> CascadeGains:
    """``base`` (its dt kept) with the controller weights and limits of ``values`` (SI)."""
    return replace(
        base,
        q_xy=(values["UAP_Q_XY_INT"], values["UAP_Q_XY_POS"], values["UAP_Q_XY_VEL"]),
        r_xy=values["UAP_R_XY"],
        q_z=(values["UAP_Q_Z_INT"], values["UAP_Q_Z_POS"], values["UAP_Q_Z_VEL"]),
        r_z=values["UAP_R_Z"],
        q_att=(values["UAP_Q_ATT"], values["UAP_Q_ATT_RATE"]),
        r_att=values["UAP_R_ATT"],
        q_yaw=(values["UAP_Q_YAW"], values["UAP_Q_YAW_RATE"]),
        r_yaw=values["UAP_R_YAW"],
        tilt_max_rad=math.radians(values["MPC_TILTMAX_AIR"]),
        min_up_accel_m_s2=values["UAP_MIN_UP_ACC"],
        integral_limit_m_s=values["UAP_INT_LIM"],
        integral_error_band_m=values["UAP_INT_BAND"],
        integral_velocity_band_m_s=values["UAP_INT_VBAND"],
        # PX4's convention for its filter cutoffs: 0 disables
        disturbance_cutoff_hz=values["UAP_DIST_FC"] or None,
        disturbance_limit_m_s2=values["UAP_DIST_LIM"],
    )


def cascade_attitude_target(controller: QuadrotorCascade):
    """A callable reading the cascade's desired attitude (roll, pitch, yaw) and body rates
    (p, q, r) of its last step, for ATTITUDE_TARGET (built only when telemetry sends it)."""

    def read() -> tuple[float, ...]:
        last = controller.last
        return (
            *(float(v) for v in last.attitude_desired[0]),
            *(float(v) for v in last.rate_desired[0]),
        )

    return read


class QuadrotorStack:
    """The quadrotor's guidance, controller and gate (module docstring).

    home: the NED origin. dt: the control period, s. params: the vehicle as the controller
    believes it (and its motor range, which the gate enforces). navigator: the guidance's
    parameters. controller: any ``step(state, setpoint, dt) -> u`` with ``reset()``; default
    the U-state-space cascade designed for ``params`` at ``dt``.
    """

    n_command = 4

    def __init__(
        self,
        home: HomePosition,
        dt: float,
        *,
        params: QuadrotorParams = THESIS_QUADROTOR,
        navigator: NavigatorParams | None = None,
        controller=None,
    ) -> None:
        self.params = params
        self._nav_base = navigator if navigator is not None else NavigatorParams()
        self.gains_base = CascadeGains(dt=dt)
        self.controller = (
            controller if controller is not None else QuadrotorCascade(params, self.gains_base)
        )
        self.guidance = Guidance(home, self._nav_base)
        self.feasibility = DEFAULT_LIMITS
        self._flying = False
        self._zeros = np.zeros(4)

    @property
    def flying(self) -> bool:
        """The controller flew the last step (armed, with a setpoint)."""
        return self._flying

    def set_mission(self, mission: Mission | None) -> None:
        self.guidance.set_mission(mission)

    def validate(self, mission: Mission) -> None:
        """PX4's feasibility checks (``uautopilot.mission.feasibility``) with this stack's
        limits and the mission's own geofence (a .plan's geoFence; over MAVLink the fence is
        the mission protocol's, checked there): MissionError naming every item that cannot
        be flown from home."""
        fence = LocalFence(mission.fence, mission.home) if mission.fence.shapes else None
        check_feasibility(mission, self.feasibility, fence)

    def step(self, x: np.ndarray, dt: float, offboard=None) -> tuple[np.ndarray, GuidanceOutput]:
        """Guidance -> controller -> gate: the motor command (4,) V^2 and the guidance's step."""
        g = self.guidance.step(x, dt, offboard)
        flying = g.armed and g.setpoint is not None
        if flying and not self._flying:
            self.controller.reset()
        self._flying = flying
        u = self.controller.step(x, g.setpoint, dt) if flying else self._zeros
        return motor_gate(u, flying, self.params), g

    def saturated(self, u: np.ndarray) -> bool:
        """Did the allocation (or the gate) change the controller's command this step? The
        cascade says so without building its step record; another controller through its
        ``last.allocation`` if it has one; otherwise: a motor at an end of the range."""
        if not self._flying:
            return False
        c = self.controller
        if isinstance(c, QuadrotorCascade) and c.last_saturated is not None:
            return c.last_saturated
        alloc = getattr(getattr(c, "last", None), "allocation", None)
        if alloc is not None:
            return bool(np.any(alloc.saturated))
        return bool(np.any((u <= self.params.u_min_v2) | (u >= self.params.u_max_v2)))

    def limit_flags(self, g: GuidanceOutput) -> tuple[float, float, float]:
        """Which limits bound this step, for the flight record's limit shares: (tilt,
        horizontal acceleration, velocity), 1.0 bound, 0.0 not, NaN not reported. The tilt
        and acceleration limits are the controller's (its ``last_limits``: the cascade's, or a
        baseline's that has one; NaN for a controller without); the velocity limit is the
        guidance's reference (``GuidanceOutput.speed_limited``). Not flying: all 0.0."""
        if not self._flying:
            return 0.0, 0.0, 0.0
        velocity = 1.0 if g.speed_limited else 0.0
        flags = getattr(self.controller, "last_limits", None)
        if flags is None:
            return math.nan, math.nan, velocity
        tilt, accel = flags
        return (
            math.nan if tilt is None else float(tilt),
            math.nan if accel is None else float(accel),
            velocity,
        )

    def apply_params(self, values: Mapping[str, float]) -> list[str]:
        """The navigator's and the cascade's parameters; a cascade that cannot be designed
        with the new gains is kept as it was, with a warning."""
        self.guidance.set_navigator_params(to_navigator_params(values, self._nav_base))
        if "MIS_DIST_1WP" in getattr(values, "names", values):  # ParamValues or a dict
            self.feasibility = FeasibilityLimits(
                max_first_waypoint_m=float(values["MIS_DIST_1WP"]),
                max_altitude_m=float(values["GF_MAX_VER_DIST"]),
                max_distance_m=float(values["GF_MAX_HOR_DIST"]),
            )
        if not isinstance(self.controller, QuadrotorCascade):
            return []
        gains = to_cascade_gains(values, self.gains_base)
        if gains != self.controller.gains:
            try:
                self.controller = QuadrotorCascade(self.params, gains)
            except (DesignError, InvalidInputError) as exc:  # or a cutoff beyond Nyquist
                return [f"controller not changed: {exc}"]
        return []

    def telemetry_command(self, u: np.ndarray) -> np.ndarray:
        return u

    @property
    def telemetry_max(self) -> float:
        """The top of ``telemetry_command``'s range: the motors' u_max_v2."""
        return self.params.u_max_v2

    def attitude_target(self):
        """For ATTITUDE_TARGET: the cascade's last desired attitude and rates, or None when
        not flying (or flying another controller)."""
        if self._flying and isinstance(self.controller, QuadrotorCascade):
            return cascade_attitude_target(self.controller)
        return None

    def alpha_deg(self, x: np.ndarray) -> None:
        return None  # a multicopter reports no angle of attack

    def record_row(self, g: GuidanceOutput, x: np.ndarray) -> tuple:
        """(setpoint position, cruising a leg, allocation saturated, ``limit_flags``) for the
        runtime's record."""
        sp = g.setpoint.position_ned if g.setpoint is not None else x[:3]
        cruising = g.phase == NavPhase.CRUISE
        return sp, cruising, self._flying and self.controller.last_saturated, self.limit_flags(g)
