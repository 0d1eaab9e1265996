"""The quadrotor's battery: charge, voltage under load, and the low-battery levels (pure).

Model (one lumped LiPo pack, ``BatteryParams``):

- each motor is seen as its winding resistance R_m, so the squared voltage the controller
  commands is its electrical power times R_m: P = sum(u_i) / R_m (W; u in V^2). R_m = 1 ohm
  gives 164 W at the thesis vehicle's hover (4 x 40.9 V^2), a small quadrotor's hover power
  (a modelling choice: the thesis gives no electrical data);
- the pack: open-circuit voltage OCV(soc) per cell (a typical LiPo discharge curve, 4.20 V
  full, 3.27 V empty) in series, an internal resistance R_i; the terminal voltage V and current
  I satisfy V = OCV - R_i I with I = P / V + I_idle (avionics), the larger root of
  V^2 - (OCV - R_i I_idle) V + R_i P = 0; a demand beyond what the pack can give (negative
  discriminant) collapses the voltage to half the open-circuit value (a brown-out);
- the charge drops by I dt: soc -= I dt / (3600 C) with C in Ah.

As PX4's SITL battery simulator, the battery lives with the autopilot and does not feed back
into the simulated thrust (the plant's 0..100 V^2 range is the thesis's, whatever the charge).

Levels and actions (PX4's BAT_LOW_THR / BAT_CRIT_THR / BAT_EMERGEN_THR and COM_LOW_BAT_ACT:
0 warn only, 2 land at critical, 3 return at critical and land at emergency) are decided by
``BatteryLevels.level(remaining)``; the runtime applies them.
"""

from __future__ import annotations

import bisect
import enum
import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError

#: open-circuit voltage of one LiPo cell against its state of charge (typical curve)
_SOC = np.array([0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0])
_CELL_OCV_V = np.array([3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.93, 4.00, 4.08, 4.20])
_SOC_LIST = _SOC.tolist()
_OCV_LIST = _CELL_OCV_V.tolist()


@dataclass(frozen=True)
class BatteryParams:
    """cells (BAT1_N_CELLS), capacity_ah (BAT1_CAPACITY / 1000), internal_resistance_ohm
    (BAT1_R_INTERNAL, the pack's), motor_resistance_ohm (R_m above), idle_current_a (what the
    avionics draw with the motors off)."""

    cells: int = 3
    capacity_ah: float = 5.0
    internal_resistance_ohm: float = 0.03
    motor_resistance_ohm: float = 1.0
    idle_current_a: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.cells, bool) or not isinstance(self.cells, int) or self.cells < 1:
            raise InvalidInputError(f"BatteryParams.cells = {self.cells!r}; give an int >= 1")
        for name, strict in (
            ("capacity_ah", True),
            ("internal_resistance_ohm", False),
            ("motor_resistance_ohm", True),
            ("idle_current_a", False),
        ):
            v = getattr(self, name)
            ok = isinstance(v, int | float) and math.isfinite(v) and (v > 0 if strict else v >= 0)
            if not ok:
                bound = "> 0" if strict else ">= 0"
                raise InvalidInputError(
                    f"BatteryParams.{name} = {v!r}; give a finite number {bound}"
                )

    def ocv_v(self, soc: float) -> float:
        """The pack's open-circuit voltage at state of charge ``soc`` (0..1): the curve
        interpolated linearly (as ``np.interp``, in plain floats: a step costs ~2 us, not 16)."""
        if soc <= 0.0:
            return self.cells * _OCV_LIST[0]
        if soc >= 1.0:
            return self.cells * _OCV_LIST[-1]
        i = bisect.bisect_right(_SOC_LIST, soc) - 1
        s0, s1 = _SOC_LIST[i], _SOC_LIST[i + 1]
        v0, v1 = _OCV_LIST[i], _OCV_LIST[i + 1]
        return self.cells * (v0 + (v1 - v0) * (soc - s0) / (s1 - s0))


THESIS_BATTERY = BatteryParams()


@dataclass
class Battery:
    """The pack's state: ``soc`` (0..1), and after each ``step`` the terminal ``voltage_v``
    and ``current_a`` and the charge used, ``consumed_mah``."""

    params: BatteryParams = THESIS_BATTERY
    soc: float = 1.0
    voltage_v: float = math.nan
    current_a: float = 0.0
    consumed_mah: float = 0.0

    def __post_init__(self) -> None:
        self.voltage_v = self.params.ocv_v(self.soc)

    def step(self, u_v2, dt: float) -> None:
        """Draw the power of the squared motor voltages ``u_v2`` for ``dt`` seconds."""
        p = self.params
        u = u_v2.tolist() if isinstance(u_v2, np.ndarray) else u_v2
        power = sum(u) / p.motor_resistance_ohm
        ocv = p.ocv_v(self.soc)
        r = p.internal_resistance_ohm
        b = ocv - r * p.idle_current_a
        disc = b * b - 4.0 * r * power
        voltage = 0.5 * (b + math.sqrt(disc)) if disc >= 0.0 else 0.5 * ocv
        current = power / voltage + p.idle_current_a
        self.voltage_v, self.current_a = voltage, current
        used_ah = current * dt / 3600.0
        self.consumed_mah += 1000.0 * used_ah
        self.soc = max(0.0, self.soc - used_ah / p.capacity_ah)

    @property
    def remaining(self) -> float:
        """0..1."""
        return self.soc


class BatteryLevel(enum.IntEnum):
    OK = 0
    LOW = 1
    CRITICAL = 2
    EMERGENCY = 3


class LowBatteryAction(enum.IntEnum):
    """COM_LOW_BAT_ACT (PX4's numbering; 1 is unused there too)."""

    WARN = 0
    LAND = 2
    RETURN_THEN_LAND = 3


@dataclass(frozen=True)
class BatteryLevels:
    """BAT_LOW_THR, BAT_CRIT_THR, BAT_EMERGEN_THR (fractions, PX4's defaults) and the action."""

    low: float = 0.15
    critical: float = 0.07
    emergency: float = 0.05
    action: LowBatteryAction = LowBatteryAction.RETURN_THEN_LAND

    def __post_init__(self) -> None:
        if not (0.0 <= self.emergency < self.critical < self.low < 1.0):
            raise InvalidInputError(
                f"battery thresholds: need 0 <= BAT_EMERGEN_THR ({self.emergency}) < "
                f"BAT_CRIT_THR ({self.critical}) < BAT_LOW_THR ({self.low}) < 1"
            )

    def level(self, remaining: float) -> BatteryLevel:
        if remaining <= self.emergency:
            return BatteryLevel.EMERGENCY
        if remaining <= self.critical:
            return BatteryLevel.CRITICAL
        if remaining <= self.low:
            return BatteryLevel.LOW
        return BatteryLevel.OK

    def response(self, level: BatteryLevel) -> str | None:
        """What to do on reaching ``level``: "return", "land" or None (a warning only)."""
        a = self.action
        if level is BatteryLevel.EMERGENCY and a is not LowBatteryAction.WARN:
            return "land"
        if level is BatteryLevel.CRITICAL:
            if a is LowBatteryAction.LAND:
                return "land"
            if a is LowBatteryAction.RETURN_THEN_LAND:
                return "return"
        return None
