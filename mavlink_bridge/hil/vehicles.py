"""Each vehicle's side of the simulator link: its state from a simulator step, its command as
HIL_ACTUATOR_CONTROLS. Keyed by the names of ``uautopilot.vehicles.registry``.

The runtime runs one loop for every vehicle (``mavlink_bridge.runtime``):

    x = codec.state_of(sim.receive_state())      # the flight stack's state
    u, out = stack.step(x, dt, offboard)
    sim.send(codec.encode_actuators(u, step.time_usec, out.armed))
"""

from __future__ import annotations

import numpy as np

from mavlink_bridge.hil.f16 import (
    F16_FUEL_NAME,
    F16_N2_NAME,
    F16_THROTTLE_NAME,
    encode_f16_actuators,
    f16_state_from,
)
from mavlink_bridge.hil.quadrotor import encode_actuators
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams


class QuadrotorHil:
    """The quadrotor: the 12-state as the link decoded it; motor i = controls[i] x u_max_v2
    (``hil.quadrotor``), u_max_v2 the vehicle's (``params``; the thesis quadrotor's 100 V^2)."""

    def __init__(self, home: HomePosition, *, params: QuadrotorParams | None = None) -> None:
        self.home = home
        self.params = params if params is not None else THESIS_QUADROTOR

    def state_of(self, step) -> np.ndarray:
        return step.state

    def encode_actuators(self, u: np.ndarray, time_usec: int, armed: bool):
        return encode_actuators(u, time_usec, armed, u_max_v2=self.params.u_max_v2)


class F16Hil:
    """JSBSim's F-16: the (23,) state from the 12-state and the step's NAMED_VALUE_FLOAT fuel,
    throttle position and N2 (``hil.f16.f16_state_from``); aileron, elevator, rudder,
    throttle as controls[0..3] (``hil.f16.encode_f16_actuators``).

    fuel_kg: the fuel on board when the simulator sends none (the mission checks need one).
    terrain_amsl_m: flat terrain altitude (None: home's), for the height above ground.
    """

    def __init__(
        self,
        home: HomePosition,
        *,
        params=None,  # the quadrotor's; nothing of it applies to the F-16
        fuel_kg: float = S.DEFAULT_FUEL_KG,
        terrain_amsl_m: float | None = None,
    ) -> None:
        self.home = home
        self.fuel_kg = float(fuel_kg)
        self.terrain_amsl_m = terrain_amsl_m

    def state_of(self, step) -> np.ndarray:
        zacc = step.sensor.zacc if step.sensor is not None else None
        named = step.named_values
        return f16_state_from(
            step.state,
            self.home,
            fuel_kg=named.get(F16_FUEL_NAME, self.fuel_kg),
            throttle_pos=named.get(F16_THROTTLE_NAME, 0.0),
            n2_pct=named.get(F16_N2_NAME, 0.0),
            zacc_m_s2=zacc,
            terrain_amsl_m=self.terrain_amsl_m,
        )

    def encode_actuators(self, u: np.ndarray, time_usec: int, armed: bool):
        return encode_f16_actuators(u, time_usec, armed)


#: vehicle name (``uautopilot.vehicles.registry``) -> its codec class, ``cls(home, params=)``
CODECS = {"quadrotor": QuadrotorHil, "f16": F16Hil}
