"""What the dashboard is told about the stream and how to draw it (``DashboardOptions``)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import Mission
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR


@dataclass(frozen=True)
class DashboardOptions:
    """How the dashboard reads the stream.

    system_id: the vehicle's MAVLink system id (None: the first autopilot seen).
    mission: a planned mission to draw (e.g. ``mission_files.load_mission``); items are
        numbered as a PX4-style upload puts them on the wire (file seq 1 -> wire seq 0), like
        MISSION_CURRENT. A mission seen on the link replaces it.
    link_timeout_s: no HEARTBEAT for this long (vehicle or wall time) is a link loss, s.
    u_max_v2, u_min_v2: the motors' limits, V^2 (by default the thesis vehicle's parameters,
        ``THESIS_QUADROTOR``: 0..100); the motor plots draw them and a motor at one of them
        is saturated.
    model_scale: size factor of the body model (1 = true size: the thesis vehicle's 0.25 m
        arms).
    flush_rows: rows buffered per entity before they are sent as columns.
    controller_tab: add the controller-internals tab to the layout (a ``ControllerLog``
        logs into the same recording).
    """

    system_id: int | None = None
    mission: Mission | None = None
    link_timeout_s: float = 3.0
    u_max_v2: float = THESIS_QUADROTOR.u_max_v2
    model_scale: float = 1.0
    flush_rows: int = 4096
    controller_tab: bool = False
    u_min_v2: float = THESIS_QUADROTOR.u_min_v2

    def __post_init__(self) -> None:
        if self.system_id is not None and not (
            isinstance(self.system_id, int) and 1 <= self.system_id <= 255
        ):
            raise InvalidInputError(
                f"DashboardOptions.system_id = {self.system_id!r}; give 1..255 or None"
            )
        if self.mission is not None and not isinstance(self.mission, Mission):
            raise InvalidInputError("DashboardOptions.mission: give a mission.model.Mission")
        for name in ("link_timeout_s", "u_max_v2", "model_scale"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise InvalidInputError(f"DashboardOptions.{name} = {value!r}; give a number > 0")
        u_min = self.u_min_v2
        if not (
            isinstance(u_min, int | float) and math.isfinite(u_min) and 0 <= u_min < self.u_max_v2
        ):
            raise InvalidInputError(
                f"DashboardOptions.u_min_v2 = {u_min!r}; give a number in 0..u_max_v2 "
                f"({self.u_max_v2:g})"
            )
        if not (isinstance(self.flush_rows, int) and self.flush_rows >= 1):
            raise InvalidInputError(
                f"DashboardOptions.flush_rows = {self.flush_rows!r}; give an integer >= 1"
            )
