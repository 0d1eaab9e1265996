"""The one interface every vehicle's flight stack has: guidance, controller and safety gate.

A flight stack turns the vehicle's state into the command for this control step and says what
its guidance did. The MAVLink runtime (``mavlink_bridge.runtime``) and the in-process flight
loops (``sim.flight``, ``sim.f16_flight``) drive a stack through this interface alone, so a
new vehicle is a new stack plus a row of ``uautopilot.vehicles.registry``:

- ``step(state, dt, offboard) -> (command, output)``: guidance -> controller -> gate. The
  command is what the actuators may be given: the gate has already refused NaN and clipped to
  the vehicle's limits (its parameters), whatever the controller said.
- ``guidance``: what the ground station's commands reach (arm, takeoff, land, RTL, hold,
  missions, offboard, speed): each ``request_*`` answers ``(ok, reason)``, the reason saying
  what is wrong and what to do.
- ``validate(mission)`` (or None): a vehicle-specific check of a complete mission upload,
  raising ``MissionError`` with the reason (the F-16's reach and fuel).
- ``apply_params(values)``: the stack's tunables by their parameter names (PX4's where PX4
  has one); returns warning texts (empty when all applied).
- ``flying``: the controller flew the last step (its internals are meaningful).
- ``telemetry_command(u)``, ``attitude_target()``, ``alpha_deg(x)``, ``record_row(out, x)``:
  what telemetry and the runtime's record show of a step (``record_row``: setpoint,
  cruising a leg, allocation saturated, and the (tilt, acceleration, velocity) limit flags:
  1.0 bound, 0.0 not, NaN not reported).

The output's fields (``StackOutput``) are the ones the runtime turns into MAVLink.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Protocol

import numpy as np

from uautopilot.mission.model import Mission
from uautopilot.vehicles.events import GuidanceMode, LandedState, MissionState


class StackOutput(Protocol):
    """One step of a stack's guidance, as the runtime reads it."""

    setpoint: object | None  # the controller's setpoint this step; None: not flying
    armed: bool
    mode: GuidanceMode
    landed_state: LandedState
    mission_seq: int | None  # the uploaded mission's current item (1..N), None without one
    mission_state: MissionState
    events: tuple  # NavEvent / GuidanceEvent of the step, in order


class VehicleGuidance(Protocol):
    """What the ground station's commands reach (``mavlink_bridge.gcs.commander.Vehicle``) and
    the mission the stack flies."""

    @property
    def mission(self) -> Mission | None: ...

    def is_landed(self) -> bool: ...

    def can_arm(self, force: bool) -> tuple[bool, str]: ...

    def set_armed(self, armed: bool) -> None: ...

    def request_takeoff(self, alt_m: float | None) -> tuple[bool, str]: ...

    def request_land(self) -> tuple[bool, str]: ...

    def request_rtl(self) -> tuple[bool, str]: ...

    def request_hold(self) -> tuple[bool, str]: ...

    def request_offboard(self) -> tuple[bool, str]: ...

    def start_mission(self) -> tuple[bool, str]: ...

    def set_speed(self, speed_m_s: float | None) -> tuple[bool, str]: ...

    def set_mission(self, mission: Mission | None) -> None: ...

    def set_mission_current(self, seq: int) -> tuple[bool, str]: ...

    def set_rally_points(self, points) -> None: ...


class FlightStack(Protocol):
    """A vehicle's guidance, controller and safety gate (module docstring)."""

    n_command: int
    telemetry_max: float  # the top of telemetry_command's range
    guidance: VehicleGuidance
    validate: Callable[[Mission], None] | None

    @property
    def controller(self): ...

    @property
    def flying(self) -> bool: ...

    def step(self, x: np.ndarray, dt: float, offboard=None) -> tuple[np.ndarray, StackOutput]: ...

    def apply_params(self, values: Mapping[str, float]) -> list[str]: ...

    def telemetry_command(self, u: np.ndarray) -> np.ndarray: ...

    def attitude_target(self) -> Callable[[], tuple[float, ...]] | None: ...

    def alpha_deg(self, x: np.ndarray) -> float | None: ...

    def record_row(self, out: StackOutput, x: np.ndarray) -> tuple: ...
