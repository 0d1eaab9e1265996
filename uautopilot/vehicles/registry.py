"""The vehicles, as one table: a name -> what every command needs to know of that vehicle.

``uautopilot fly / sitl / sim / run --vehicle NAME``, the MAVLink runtime and the simulator
server all look the vehicle up here (``vehicle(name)``) instead of comparing strings. The
layers outside the core keep their own per-vehicle parts keyed by the same names: the HIL
codecs (``mavlink_bridge.hil.vehicles.CODECS``) and the simulated plants (``sim.server``);
a test checks that every vehicle here has both.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from uautopilot.errors import InvalidInputError
from uautopilot.vehicles.f16 import state as f16_state
from uautopilot.vehicles.quadrotor.battery import THESIS_BATTERY, BatteryParams
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR, QuadrotorParams

if TYPE_CHECKING:  # the stacks load the controllers' design tools: imported when one is made
    from uautopilot.mission.model import HomePosition
    from uautopilot.vehicles.f16.stack import F16Stack
    from uautopilot.vehicles.quadrotor.navigator import NavigatorParams
    from uautopilot.vehicles.quadrotor.stack import QuadrotorStack
    from uautopilot.vehicles.stack import FlightStack

# HEARTBEAT.type (MAVLink's MAV_TYPE): what a ground station shows and how it flies the vehicle
MAV_TYPE_FIXED_WING = 1
MAV_TYPE_QUADROTOR = 2


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle.

    name: the ``--vehicle`` value. description: one line for ``--help``.
    mav_type: HEARTBEAT.type. control_hz: the flight stack's rate; physics_hz: the
    simulator's default physics rate (a whole multiple of control_hz).
    command_names, command_min, command_max: the actuator commands the stack puts out and
    their range (the gate's limits, from the vehicle's parameters).
    make_stack: ``make_stack(home, dt, *, params=None, navigator=None, linearise=None,
    controller=None) -> FlightStack``: the runtime's one call for every vehicle; each uses the
    options that apply to it (params, navigator, controller: the quadrotor's vehicle
    parameters, navigator parameters and controller, None for the defaults; linearise: the
    design model).
    needs_design_model: the stack is designed on a model of the plant that the caller must
    give as ``linearise=`` (the F-16: JSBSim's linearisation, ``sim.f16.linearise_trim``).
    """

    name: str
    description: str
    mav_type: int
    control_hz: float
    physics_hz: float
    command_names: tuple[str, ...]
    command_min: tuple[float, ...]
    command_max: tuple[float, ...]
    make_stack: Callable[..., FlightStack]
    needs_design_model: bool = False
    #: the battery the runtime simulates with the autopilot (None: the vehicle reports its
    #: own energy, as the F-16 its fuel)
    battery: BatteryParams | None = None
    #: GF_MAX_HOR_DIST / GF_MAX_VER_DIST bound its flight (a multicopter's envelope; the F-16
    #: starts 3 km above home, its missions are checked by ``check_f16_mission``): the fence's
    #: shapes apply to every vehicle
    fence_distance_limits: bool = True


def _quadrotor_stack(
    home: HomePosition,
    dt: float,
    *,
    params: QuadrotorParams | None = None,
    navigator: NavigatorParams | None = None,
    linearise=None,
    controller=None,
) -> QuadrotorStack:
    from uautopilot.vehicles.quadrotor.stack import QuadrotorStack

    return QuadrotorStack(
        home,
        dt,
        params=params if params is not None else THESIS_QUADROTOR,
        navigator=navigator,
        controller=controller,
    )


def _f16_stack(
    home: HomePosition,
    dt: float,
    *,
    params=None,
    navigator=None,
    linearise=None,
    controller=None,
) -> F16Stack:
    if linearise is None:
        raise InvalidInputError(
            "the F-16's autopilot is designed on JSBSim's linearisation at its first state: "
            "give linearise= (sim.f16.linearise_trim; `uautopilot run --vehicle f16` does)"
        )
    from uautopilot.vehicles.f16.stack import F16Stack

    return F16Stack(home, dt, linearise=linearise)


QUADROTOR = VehicleSpec(
    name="quadrotor",
    description="the thesis quadrotor (ch. 5): four motors, squared voltages",
    mav_type=MAV_TYPE_QUADROTOR,
    control_hz=250.0,
    physics_hz=1000.0,
    command_names=("m1", "m2", "m3", "m4"),
    command_min=(THESIS_QUADROTOR.u_min_v2,) * 4,
    command_max=(THESIS_QUADROTOR.u_max_v2,) * 4,
    make_stack=_quadrotor_stack,
    battery=THESIS_BATTERY,
)

F16 = VehicleSpec(
    name="f16",
    description="JSBSim's F-16, airborne and trimmed from the start",
    mav_type=MAV_TYPE_FIXED_WING,
    control_hz=100.0,
    physics_hz=100.0,
    command_names=f16_state.COMMAND_NAMES,
    command_min=tuple(float(v) for v in f16_state.COMMAND_MIN),
    command_max=tuple(float(v) for v in f16_state.COMMAND_MAX),
    make_stack=_f16_stack,
    needs_design_model=True,
    fence_distance_limits=False,
)

VEHICLES: dict[str, VehicleSpec] = {v.name: v for v in (QUADROTOR, F16)}
NAMES = tuple(VEHICLES)
DEFAULT = QUADROTOR.name


def vehicle(name: str) -> VehicleSpec:
    """The vehicle called ``name``; InvalidInputError naming the known ones otherwise."""
    try:
        return VEHICLES[name]
    except (KeyError, TypeError):
        raise InvalidInputError(f"vehicle {name!r}: give one of {', '.join(NAMES)}") from None


def describe() -> str:
    """One line naming every vehicle with its description, for ``--vehicle``'s help."""
    return "; ".join(f"{v.name}: {v.description}" for v in VEHICLES.values())


def rates(kind: str = "control_hz") -> str:
    """Every vehicle's default rate (``control_hz`` or ``physics_hz``), for a ``--help``."""
    return ", ".join(f"{v.name} {getattr(v, kind):g} Hz" for v in VEHICLES.values())
