"""A linear model of the F-16 at a trimmed flight condition, in SI units (pure data).

``sim.f16.linearise`` measures it with JSBSim's own ``FGLinearization`` about a trim and
converts it here: feet to metres, JSBSim's input order (throttle, aileron, elevator, rudder) to
the command order of :mod:`uautopilot.vehicles.f16.state` (aileron, elevator, rudder, throttle).
Latitude
and longitude are dropped (nothing depends on them)::

    d/dt (x - x_trim) = A (x - x_trim) + B (u - u_trim)

    x = [airspeed alpha theta q | beta phi p psi r | altitude]     (m/s, rad, rad/s, m)

The model includes what JSBSim's flight control system adds with ``fcs/fbw-override = 1``: the
yaw damper that is always on (it shows in A[r, r]) and the flaperon wiring, through which the
aileron also changes lift and drag (B[airspeed, aileron], B[alpha, aileron], B[q, aileron]).
The engine's spool-up lag is not a state: B[:, throttle] is the steady thrust effect.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uautopilot.atmosphere import STANDARD_GRAVITY
from uautopilot.errors import InvalidInputError
from uautopilot.validate import finite_array
from uautopilot.vehicles.f16.state import COMMAND_NAMES

LINEAR_STATES = ("airspeed", "alpha", "theta", "q", "beta", "phi", "p", "psi", "r", "altitude")
LINEAR_INPUTS = COMMAND_NAMES
LONGITUDINAL_STATES = ("airspeed", "alpha", "theta", "q", "altitude")
LATERAL_STATES = ("beta", "phi", "p", "r")

#: Standard gravity, m/s^2 (uautopilot.atmosphere's; JSBSim's f16 flies in JSBSim's gravity
#: model, this is for the autopilot's turn and load-factor relations).
G0 = STANDARD_GRAVITY


def _frozen(value, name: str, shape) -> np.ndarray:
    arr = np.array(finite_array(value, name, shape), dtype=float, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class F16LinearModel:
    """Continuous linear model at a trim (see the module docstring).

    A (10, 10), B (10, 4): in the state order ``LINEAR_STATES`` and input order
    ``LINEAR_INPUTS``. x_trim (10,), u_trim (4,): the trim point. mass_kg: the aircraft's mass
    at the trim. The condition (airspeed, altitude) is x_trim's.
    """

    A: np.ndarray
    B: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray
    mass_kg: float

    def __post_init__(self) -> None:
        n, p = len(LINEAR_STATES), len(LINEAR_INPUTS)
        object.__setattr__(self, "A", _frozen(self.A, "A", (n, n)))
        object.__setattr__(self, "B", _frozen(self.B, "B", (n, p)))
        object.__setattr__(self, "x_trim", _frozen(self.x_trim, "x_trim", (n,)))
        object.__setattr__(self, "u_trim", _frozen(self.u_trim, "u_trim", (p,)))
        mass = float(finite_array(self.mass_kg, "mass_kg", ()))
        if mass <= 0.0:
            raise InvalidInputError(f"mass_kg = {mass}: must be > 0")
        object.__setattr__(self, "mass_kg", mass)

    @property
    def airspeed_m_s(self) -> float:
        return float(self.x_trim[0])

    @property
    def altitude_m(self) -> float:
        return float(self.x_trim[-1])

    def block(self, states, inputs) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) restricted to the named states and inputs, in the order given."""
        si = [_index(LINEAR_STATES, s, "state") for s in states]
        ui = [_index(LINEAR_INPUTS, u, "input") for u in inputs]
        return self.A[np.ix_(si, si)].copy(), self.B[np.ix_(si, ui)].copy()

    def trim_of(self, states) -> np.ndarray:
        return np.array([self.x_trim[_index(LINEAR_STATES, s, "state")] for s in states])


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise InvalidInputError(
            f"unknown {kind} {name!r}; the linear model has {', '.join(names)}"
        ) from None
