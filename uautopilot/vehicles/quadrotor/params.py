"""Physical parameters of the thesis quadrotor (Table 5.1 and the Appendix listing), as data.

Units are SI except the motor input, which is the squared motor voltage u = v^2 in V^2
(thesis eq. 5.9: omega^2 = cm v^2, so a rotor's thrust is k omega^2 = k cm u newtons).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass

from uautopilot.errors import InvalidInputError


@dataclass(frozen=True)
class QuadrotorParams:
    """Rigid-body quadrotor with four rotors on a plus-shaped frame (thesis section 5.2).

    Fields (unit; source for the thesis values in ``THESIS_QUADROTOR``):

    - ``mass_kg``: m, total mass (kg; Table 5.1).
    - ``arm_length_m``: L, rotor distance from the centre (m; Table 5.1 "radius").
    - ``thrust_coeff``: k, rotor lift coefficient, f_i = k omega_i^2 (N s^2; Table 5.1).
    - ``drag_torque_coeff``: b, rotor drag-torque coefficient, tau_i = b omega_i^2
      (N m s^2; Table 5.1).
    - ``linear_drag_kg_s``: kd, translational air friction F_D = -kd v_air (kg/s; listing).
    - ``ixx_kg_m2``, ``iyy_kg_m2``, ``izz_kg_m2``: principal moments of inertia about the FRD
      body axes (kg m^2; listing, typos corrected).
    - ``motor_const``: cm, omega^2 = cm v^2 (V^-2 s^-2; listing).
    - ``gravity_m_s2``: g (m/s^2; Table 5.1).
    - ``u_min_v2``, ``u_max_v2``: range of each squared motor voltage (V^2; thesis 5.4.2:
      0 <= u <= 100 V^2).
    - ``motor_time_constant_s``: first-order lag of each rotor's effective input (s), or None
      for the thesis's instantaneous motors (eq. 5.8: "the dynamics of the motors ... not taken
      into account").
    """

    mass_kg: float
    arm_length_m: float
    thrust_coeff: float
    drag_torque_coeff: float
    linear_drag_kg_s: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float
    motor_const: float
    gravity_m_s2: float
    u_min_v2: float = 0.0
    u_max_v2: float = 100.0
    motor_time_constant_s: float | None = None

    def __post_init__(self) -> None:
        positive = (
            "mass_kg",
            "arm_length_m",
            "thrust_coeff",
            "drag_torque_coeff",
            "ixx_kg_m2",
            "iyy_kg_m2",
            "izz_kg_m2",
            "motor_const",
            "gravity_m_s2",
        )
        for name in positive:
            _check_number(self, name, lower=0.0, strict=True)
        _check_number(self, "linear_drag_kg_s", lower=0.0, strict=False)
        _check_number(self, "u_min_v2", lower=0.0, strict=False)
        _check_number(self, "u_max_v2", lower=0.0, strict=True)
        if self.u_max_v2 <= self.u_min_v2:
            raise InvalidInputError(
                f"QuadrotorParams: u_max_v2 = {self.u_max_v2} must exceed "
                f"u_min_v2 = {self.u_min_v2}; give the motor input range in V^2"
            )
        if self.motor_time_constant_s is not None:
            _check_number(self, "motor_time_constant_s", lower=0.0, strict=True)
        if self.max_thrust_to_weight <= 1.0:
            raise InvalidInputError(
                f"QuadrotorParams: maximum thrust to weight {self.max_thrust_to_weight:.3f} "
                "<= 1, the vehicle cannot hover; raise u_max_v2 or thrust_coeff, or lower mass_kg"
            )

    # --- derived quantities -------------------------------------------------------------

    @property
    def thrust_per_u(self) -> float:
        """Thrust of one rotor per unit squared voltage, k cm (N / V^2); 0.03 for the thesis."""
        return self.thrust_coeff * self.motor_const

    @property
    def yaw_torque_per_u(self) -> float:
        """Drag torque of one rotor per unit squared voltage, b cm (N m / V^2)."""
        return self.drag_torque_coeff * self.motor_const

    @property
    def weight_n(self) -> float:
        """m g (N)."""
        return self.mass_kg * self.gravity_m_s2

    @property
    def hover_u_per_motor_v2(self) -> float:
        """Squared voltage per motor that balances the weight, m g / (4 k cm) (V^2).

        40.875 V^2 for the thesis vehicle (docs/thesis.md §5.1: sum u = 163.5 V^2).
        """
        return self.weight_n / (4.0 * self.thrust_per_u)

    @property
    def max_thrust_to_weight(self) -> float:
        """4 k cm u_max / (m g): 2.45 for the thesis vehicle."""
        return 4.0 * self.thrust_per_u * self.u_max_v2 / self.weight_n

    @property
    def inertia_kg_m2(self) -> tuple[float, float, float]:
        """(Ixx, Iyy, Izz) in kg m^2."""
        return (self.ixx_kg_m2, self.iyy_kg_m2, self.izz_kg_m2)

    # --- variants -----------------------------------------------------------------------

    def with_mismatch(
        self,
        *,
        mass_scale: float = 1.0,
        inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0),
        linear_drag_scale: float = 1.0,
        thrust_coeff_scale: float = 1.0,
        drag_torque_coeff_scale: float = 1.0,
    ) -> QuadrotorParams:
        """Return a copy with scaled parameters, e.g. the "true" plant of a robustness test.

        ``inertia_scale`` scales (Ixx, Iyy, Izz). Every scale must be a finite number > 0
        (``linear_drag_scale`` may be 0: no air friction).
        """
        scales = {
            "mass_scale": mass_scale,
            "linear_drag_scale": linear_drag_scale,
            "thrust_coeff_scale": thrust_coeff_scale,
            "drag_torque_coeff_scale": drag_torque_coeff_scale,
        }
        try:
            ix, iy, iz = (float(s) for s in inertia_scale)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(
                f"with_mismatch: inertia_scale must be three numbers (Ixx, Iyy, Izz), "
                f"got {inertia_scale!r}"
            ) from exc
        scales.update(inertia_scale_x=ix, inertia_scale_y=iy, inertia_scale_z=iz)
        for name, value in scales.items():
            ok = isinstance(value, numbers.Real) and math.isfinite(value)
            ok = ok and (value >= 0.0 if name == "linear_drag_scale" else value > 0.0)
            if not ok:
                raise InvalidInputError(
                    f"with_mismatch: {name} = {value!r}; give a finite factor > 0 "
                    "(1.0 leaves the parameter unchanged)"
                )
        return dataclasses.replace(
            self,
            mass_kg=self.mass_kg * mass_scale,
            ixx_kg_m2=self.ixx_kg_m2 * ix,
            iyy_kg_m2=self.iyy_kg_m2 * iy,
            izz_kg_m2=self.izz_kg_m2 * iz,
            linear_drag_kg_s=self.linear_drag_kg_s * linear_drag_scale,
            thrust_coeff=self.thrust_coeff * thrust_coeff_scale,
            drag_torque_coeff=self.drag_torque_coeff * drag_torque_coeff_scale,
        )


def _check_number(params: QuadrotorParams, name: str, *, lower: float, strict: bool) -> None:
    value = getattr(params, name)
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InvalidInputError(
            f"QuadrotorParams: {name} = {value!r} is not a number; give a float in SI units"
        )
    if not math.isfinite(value) or (value <= lower if strict else value < lower):
        bound = f"> {lower}" if strict else f">= {lower}"
        raise InvalidInputError(
            f"QuadrotorParams: {name} = {value!r}; it must be finite and {bound}"
        )
    object.__setattr__(params, name, float(value))


# Thesis Table 5.1 (m, L, k, b, g; from Agudelo and Moor 2014) and the Appendix MATLAB listing
# (kd, Ixx, Iyy, Izz, cm), with the listing's typos corrected: it prints "Ixx = 5-3;",
# "Iyy = 5-3;" and "Izz = 1-2;", which MATLAB evaluates to 2, 2 and -1 kg m^2 (that is where
# the printed B of (5.30) and H of (5.33) come from: L k cm / 2 = 0.00375, b cm / -1 = -0.001).
# The intended values are 5e-3, 5e-3 and 1e-2 kg m^2 (docs/thesis.md §5.1).
THESIS_QUADROTOR = QuadrotorParams(
    mass_kg=0.5,
    arm_length_m=0.25,
    thrust_coeff=3e-6,
    drag_torque_coeff=1e-7,
    linear_drag_kg_s=0.25,
    ixx_kg_m2=5e-3,
    iyy_kg_m2=5e-3,
    izz_kg_m2=1e-2,
    motor_const=1e4,
    gravity_m_s2=9.81,
    u_min_v2=0.0,
    u_max_v2=100.0,
    motor_time_constant_s=None,
)
