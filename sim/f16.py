"""JSBSim's shipped ``f16`` as a plant: trimmed airborne start, SI / NED state out, commands in.

``F16Sim(initial).step(state, command, dt) -> state`` is the project's vehicle-model signature
(``sim.quadrotor`` is the model). JSBSim holds the true state inside its ``FGFDMExec`` and has
no cheap save/restore, so ``state`` must be the state the simulator returned last (it is
checked): the plant can go on from where it is, not be rewound. The state and command layouts
are those of :mod:`uautopilot.vehicles.f16.state` (the autopilot's side).

Start (``F16InitialCondition``): at home's latitude and longitude, ``height_m`` above home,
``airspeed_m_s`` true airspeed, ``heading_rad`` true heading, level (gamma 0). The gear is
commanded up (``gear/gear-cmd-norm`` 0: with the gear down the trim thrust nearly doubles), the
two internal tanks hold ``fuel_kg`` between them (default 4,000 lb = 1,814 kg; f16.xml's own
is 3,000 lb. Measured: 1.8-3.2 lb/s at MIL in steady flight at 180 m/s, 6,000-600 m, so
4,000 lb is 15 minutes at MIL near sea level with 29 % left; 0.55-0.97 lb/s in level flight
at 500-700 ft/s and 2,000-20,000 ft, over an hour), the engine is started
(``propulsion/set-running``
-1, without which the trim succeeds with zero thrust) and JSBSim's full trim
(``simulation/do_simple_trim`` 1) sets the throttle, elevator, aileron and rudder. The terrain is
flat at home's altitude (``uautopilot.mission.model``'s convention) unless ``terrain_amsl_m`` is
given;
a start at the terrain's height is on the ground and does not trim. Two physics steps are run
with the trim commands before time 0: on the very first step the engine's core speed (N2)
jumps to whatever throttle is commanded, so a change of throttle must not come first.

The flight control system (JSBSim's f16.xml, ``fcs/fbw-override`` = 1, set before the trim):

- Pitch: with the override the elevator is direct: ``elevator-pos-norm = clip(cmd + pitch-trim,
  -1, 0.44)`` (-25 to +11 deg; + = trailing edge down), rate limited to 6.67 /s. Without it
  (0) the built-in fly-by-wire adds alpha, pitch-rate and g feedback with an integrator whose
  state JSBSim's linearisation does not see: the autopilot's model would be wrong. The trim's
  ``fcs/pitch-trim-cmd-norm`` is moved into the elevator command after the trim, so the
  command is the whole elevator (no hidden offset).
- Roll: with the override the aileron is direct as well (measured: ``fcs/left-aileron-pos-norm``
  equals the command; 0.2 gives 0.5 rad/s roll rate at 600 ft/s, 10,000 ft); without it a
  roll-rate PID sits in between.
- Flaperons: f16.xml sums the left and right flaperons into one symmetric deflection, so the
  aileron also changes lift and drag (+0.1 aileron: about -4,000 lb lift, -920 lb drag). This is
  part of the plant and of its linearisation (B[alpha, aileron], B[q, aileron],
  B[airspeed, aileron]); the autopilot models it: the longitudinal inversion takes the aileron
  it has just commanded as a known input (``uautopilot.vehicles.f16.autopilot``).
- Yaw damper: always on (not affected by the override). Its PID (``fcs/yaw-load-pid``,
  0.1055 x (rudder command + 100 r + 0.25 ny) above 150 ft/s) writes
  ``fcs/rudder-pos-norm``, the output of the rudder actuator (a rate-limited kinematic, 5 /s)
  as well, so each step the actuator moves at most 5 x dt from the PID's value towards the
  command plus the PID: for small signals the rudder is command + PID (what JSBSim's
  linearisation sees: a strong A[r, r]), but in a steady turn the command cannot cancel the
  damper (measured at 60 deg bank, 200 m/s: rudder command -0.61, position +0.32; about 2 deg
  of sideslip). Rudder +/-0.524 rad.
- Throttle: ``throttle-pos-norm = 2 * throttle-cmd-norm``; 0 to 0.5 idle to MIL with the
  engine's spool-up (about 2 s), above 0.5 afterburner. The state's THROTTLE_POS is
  ``throttle-pos-norm / 2``, in the command's units.
- Automatic flaps: the trailing-edge flaps come down 20 deg below 250 kt calibrated and the
  leading-edge flaps 15 deg above 5 deg alpha; fly faster than 250 kt CAS to keep them up.

Console: JSBSim prints a banner when the first model loads and trim messages (e.g. "Sorry,
wdot doesn't appear to be trimmable") even at debug level 0. The jsbsim package sends C++'s
``std::cout`` to Python's ``sys.stdout``, so loading, trimming and linearising run with
``sys.stdout`` and ``sys.stderr`` replaced and, for anything written below Python, file
descriptors 1 and 2 redirected to a temporary file (``_quiet``); what JSBSim said is kept
(``F16Sim.jsbsim_output``) and quoted in a trim failure's message. Stepping prints nothing.

Rates: physics at ``physics_hz`` (100 Hz: a whole number of microseconds per step, as the
lockstep server needs; JSBSim's own default is 120 Hz); ``step`` accepts any dt that is a
whole number of physics steps (the control period).
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import math
import os
import sys
import tempfile
from dataclasses import dataclass

import jsbsim
import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.frames import wrap_angle
from uautopilot.geodesy import geodetic_to_ned, north_east
from uautopilot.mission.model import HomePosition
from uautopilot.validate import finite_array
from uautopilot.vehicles.f16 import state as S
from uautopilot.vehicles.f16.model import LINEAR_INPUTS, LINEAR_STATES, F16LinearModel

FT = 0.3048  # m per ft
LB = 0.45359237  # kg per lb (mass; JSBSim's weight in lbf has the same number)
LBF = 4.4482216152605  # N per lbf
KT = 1852.0 / 3600.0  # m/s per knot
DEFAULT_FUEL_KG = S.DEFAULT_FUEL_KG  # 4,000 lb: 15 min at MIL near sea level, 29 % left
JSBSIM_FUEL_KG = 3000.0 * LB  # f16.xml's own (1500 lb in each tank): docs/f16.md §3's trims
INTERNAL_TANK_CAPACITY_KG = 2 * 3486.0 * LB  # tanks 0 and 1 of f16.xml
DEFAULT_PHYSICS_HZ = 100.0
SETTLE_STEPS = 2  # physics steps with the trim commands before time 0 (see the docstring)

_CMD_PROPS = (
    "fcs/aileron-cmd-norm",
    "fcs/elevator-cmd-norm",
    "fcs/rudder-cmd-norm",
    "fcs/throttle-cmd-norm",
)
# JSBSim's linearisation order -> ours: its inputs are (throttle, aileron, elevator, rudder).
_JSB_INPUTS = ("ThtlCmd", "DaCmd", "DeCmd", "DrCmd")
_JSB_INPUT_OF = {"aileron": "DaCmd", "elevator": "DeCmd", "rudder": "DrCmd", "throttle": "ThtlCmd"}
_JSB_STATE_OF = {
    "airspeed": ("Vt", FT),
    "alpha": ("Alpha", 1.0),
    "theta": ("Theta", 1.0),
    "q": ("Q", 1.0),
    "beta": ("Beta", 1.0),
    "phi": ("Phi", 1.0),
    "p": ("P", 1.0),
    "psi": ("Psi", 1.0),
    "r": ("R", 1.0),
    "altitude": ("Alt", FT),
}

_CMD_MIN = tuple(S.COMMAND_MIN.tolist())
_CMD_MAX = tuple(S.COMMAND_MAX.tolist())

_libc = ctypes.CDLL(None)


class TrimError(InvalidInputError):
    """JSBSim could not trim the F-16 at the requested condition (too slow, too high, or on the
    ground). The message quotes JSBSim."""


@dataclass(frozen=True)
class F16InitialCondition:
    """Where and how the F-16 starts: trimmed level flight over home.

    home: the mission's home (origin of NED, reference of relative altitudes).
    height_m: height above home, m (> 0). airspeed_m_s: true airspeed, m/s.
    heading_rad: true heading (0 north, clockwise). fuel_kg: fuel in the internal tanks.
    terrain_amsl_m: altitude of the (flat) terrain, m AMSL; None = home's altitude.
    """

    home: HomePosition
    height_m: float = 3048.0
    airspeed_m_s: float = 180.0
    heading_rad: float = 0.0
    fuel_kg: float = DEFAULT_FUEL_KG
    terrain_amsl_m: float | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.home, HomePosition):
            raise InvalidInputError(
                f"home: {type(self.home).__name__} given, a HomePosition expected"
            )
        for name in ("height_m", "airspeed_m_s", "heading_rad", "fuel_kg"):
            object.__setattr__(self, name, float(finite_array(getattr(self, name), name, ())))
        if self.terrain_amsl_m is not None:
            object.__setattr__(
                self, "terrain_amsl_m", float(finite_array(self.terrain_amsl_m, "terrain", ()))
            )
        if self.airspeed_m_s <= 0.0:
            raise InvalidInputError(f"airspeed_m_s = {self.airspeed_m_s}: must be > 0")
        if not 0.0 < self.fuel_kg <= INTERNAL_TANK_CAPACITY_KG:
            raise InvalidInputError(
                f"fuel_kg = {self.fuel_kg}: give 0 < fuel <= {INTERNAL_TANK_CAPACITY_KG:.0f} kg "
                "(the two internal tanks of f16.xml)"
            )
        if self.alt_amsl_m <= self.terrain_m:
            raise InvalidInputError(
                f"the start altitude {self.alt_amsl_m:.1f} m AMSL is not above the terrain "
                f"({self.terrain_m:.1f} m AMSL): the F-16 starts airborne; give height_m > 0 "
                "(or a lower terrain_amsl_m)"
            )

    @property
    def alt_amsl_m(self) -> float:
        return self.home.alt_amsl_m + self.height_m

    @property
    def terrain_m(self) -> float:
        return self.home.alt_amsl_m if self.terrain_amsl_m is None else self.terrain_amsl_m


@dataclass(frozen=True)
class F16Trim:
    """The trimmed condition JSBSim found: angles in rad, commands as the command vector."""

    alpha_rad: float
    theta_rad: float
    command: np.ndarray  # (4,) aileron, elevator (with the pitch trim), rudder, throttle
    mass_kg: float
    fuel_kg: float

    @property
    def elevator(self) -> float:
        return float(self.command[S.ELEVATOR])

    @property
    def throttle(self) -> float:
        return float(self.command[S.THROTTLE])


class _Captured:
    text = ""


@contextlib.contextmanager
def _quiet():
    """Keep whatever JSBSim writes out of our console, and keep it (``.text``).

    The jsbsim Python package sends C++ ``std::cout`` to Python's ``sys.stdout`` (so replacing
    ``sys.stdout``/``sys.stderr`` catches the banner and the trim messages); anything written
    below Python, straight to file descriptors 1 and 2, goes to a temporary file (C stdio
    buffers flushed before the descriptors are restored).
    """
    captured = _Captured()
    text = io.StringIO()
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(AttributeError, ValueError, OSError):
            stream.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as sink:
        try:
            os.dup2(sink.fileno(), 1)
            os.dup2(sink.fileno(), 2)
            with contextlib.redirect_stdout(text), contextlib.redirect_stderr(text):
                yield captured
        finally:
            _libc.fflush(None)
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])
            sink.seek(0)
            captured.text = text.getvalue() + sink.read().decode(errors="replace")


class F16Sim:
    """JSBSim's f16, trimmed at ``initial``; see the module docstring.

    physics_hz: JSBSim's integration rate (default 100 Hz); ``step`` takes whole multiples of
    its period. Raises TrimError if JSBSim cannot trim at ``initial``.
    """

    n_command = S.N_COMMAND

    def __init__(
        self, initial: F16InitialCondition, *, physics_hz: float = DEFAULT_PHYSICS_HZ
    ) -> None:
        if not isinstance(initial, F16InitialCondition):
            raise InvalidInputError(
                f"initial: {type(initial).__name__} given, an F16InitialCondition expected"
            )
        rate = float(finite_array(physics_hz, "physics_hz", ()))
        if not 50.0 <= rate <= 1000.0:
            raise InvalidInputError(f"physics_hz = {physics_hz}: give 50..1000 Hz")
        self.initial = initial
        self.home = initial.home
        self.physics_dt = 1.0 / rate
        self.jsbsim_output = ""
        self._fdm, self.trim_result = self._build(initial)
        self._steps = 0
        self._dt_cached, self._n_cached = math.nan, 0
        pm = self._fdm.get_property_manager()
        self._cmd_nodes = [pm.get_node(p) for p in _CMD_PROPS]
        self._command = self.trim_result.command.copy()
        self._state = self._read()
        self._x0 = self._state

    # --- set-up ---------------------------------------------------------------------------

    def _build(self, ic: F16InitialCondition):
        with _quiet() as out:
            fdm = jsbsim.FGFDMExec(None)
            fdm.set_debug_level(0)
            if not fdm.load_model("f16"):
                raise RuntimeError("JSBSim could not load its f16 model")
            fdm.set_dt(self.physics_dt)
            fdm["ic/lat-geod-deg"] = ic.home.lat_deg
            fdm["ic/long-gc-deg"] = ic.home.lon_deg
            fdm["ic/terrain-elevation-ft"] = ic.terrain_m / FT
            fdm["ic/h-sl-ft"] = ic.alt_amsl_m / FT
            fdm["ic/vt-fps"] = ic.airspeed_m_s / FT
            fdm["ic/gamma-deg"] = 0.0
            fdm["ic/psi-true-deg"] = math.degrees(ic.heading_rad) % 360.0
            half = ic.fuel_kg / LB / 2.0
            fdm["propulsion/tank[0]/contents-lbs"] = half
            fdm["propulsion/tank[1]/contents-lbs"] = half
            fdm["gear/gear-cmd-norm"] = 0.0
            fdm["fcs/fbw-override"] = 1.0
            fdm.run_ic()
            fdm["propulsion/set-running"] = -1
            trim_error = None
            try:
                fdm["simulation/do_simple_trim"] = 1
            except jsbsim.TrimFailureError as exc:
                trim_error = exc
        self.jsbsim_output = out.text
        if trim_error is not None:
            said = " ".join(out.text.split("JSBSim startup beginning ...")[-1].split())
            raise TrimError(
                f"JSBSim could not trim the f16 at {ic.airspeed_m_s:.1f} m/s true airspeed, "
                f"{ic.alt_amsl_m:.0f} m AMSL ({ic.height_m:.0f} m above home): {trim_error}"
                + (f" (JSBSim: {said})" if said else "")
                + "; fly faster or lower"
            ) from trim_error
        # The pitch trim becomes part of the elevator command (no hidden offset).
        pitch_trim = fdm["fcs/pitch-trim-cmd-norm"]
        fdm["fcs/pitch-trim-cmd-norm"] = 0.0
        fdm["fcs/elevator-cmd-norm"] = fdm["fcs/elevator-cmd-norm"] + pitch_trim
        command = np.array([fdm[p] for p in _CMD_PROPS])
        command.setflags(write=False)
        trim = F16Trim(
            alpha_rad=fdm["aero/alpha-rad"],
            theta_rad=fdm["attitude/theta-rad"],
            command=command,
            mass_kg=fdm["inertia/weight-lbs"] * LB,
            fuel_kg=fdm["propulsion/total-fuel-lbs"] * LB,
        )
        for _ in range(SETTLE_STEPS):
            fdm.run()
        return fdm, trim

    # --- the plant ------------------------------------------------------------------------

    def initial_state(self) -> np.ndarray:
        """The state at time 0 (after the trim)."""
        return self._x0.copy()

    @property
    def state(self) -> np.ndarray:
        """The current state (a copy)."""
        return self._state.copy()

    @property
    def time_s(self) -> float:
        """Simulated time since time 0, s."""
        return self._steps * self.physics_dt

    @property
    def landed(self) -> bool:
        """True if the aircraft has reached the ground (for the F-16: crashed)."""
        return bool(self._state[S.AGL] <= 0.0)

    @property
    def command(self) -> np.ndarray:
        """The command applied over the last step (clamped)."""
        return self._command.copy()

    def step(self, state, command, dt: float) -> np.ndarray:
        """Hold ``command`` for ``dt`` (a whole number of physics steps); return the new state.

        ``state`` must be the state this simulator returned last (JSBSim cannot be rewound).
        The command is clamped to the actuator ranges (aileron, elevator, rudder in [-1, 1],
        throttle in [0, 1]); NaN or Inf in it raises InvalidInputError naming the input.
        """
        if state is not self._state and not np.array_equal(state, self._state):
            raise InvalidInputError(
                "state: not the state this F16Sim returned last; JSBSim holds the true state "
                "and cannot be rewound, so step from the last state returned (or build a new "
                "F16Sim)"
            )
        u = np.asarray(command, dtype=float)
        if u.shape != (S.N_COMMAND,):
            raise InvalidInputError(
                f"command: shape {u.shape} given, (4,) expected: aileron, elevator, rudder, "
                "throttle"
            )
        values = u.tolist()
        for name, value in zip(S.COMMAND_NAMES, values, strict=True):
            if not math.isfinite(value):
                raise InvalidInputError(
                    f"command: {name} is {value}; give a finite normalised value (the plant "
                    "holds no default)"
                )
        n = self._n_cached if dt == self._dt_cached else self._substeps(dt)
        clamped = [
            min(max(v, lo), hi) for v, lo, hi in zip(values, _CMD_MIN, _CMD_MAX, strict=True)
        ]
        for node, value in zip(self._cmd_nodes, clamped, strict=True):
            node.set_double_value(value)
        run = self._fdm.run
        for _ in range(n):
            run()
        self._steps += n
        self._command = np.array(clamped)
        self._state = self._read()
        return self._state

    def _substeps(self, dt) -> int:
        try:
            value = float(dt)
        except (TypeError, ValueError) as exc:
            raise InvalidInputError(f"dt: {dt!r} is not a number of seconds") from exc
        n = round(value / self.physics_dt) if math.isfinite(value) else 0
        if n < 1 or abs(n * self.physics_dt - value) > 1e-9:
            raise InvalidInputError(
                f"dt = {dt!r} s: must be a whole multiple of the physics step "
                f"{self.physics_dt:g} s ({1.0 / self.physics_dt:g} Hz)"
            )
        self._dt_cached, self._n_cached = value, n
        return n

    def _read(self) -> np.ndarray:
        f = self._fdm
        x = np.empty(S.N_STATE)
        alt = f["position/h-sl-ft"] * FT
        lat, lon = f["position/lat-geod-deg"], f["position/long-gc-deg"]
        x[S.N], x[S.E], _ = geodetic_to_ned(lat, lon, alt, self.home)  # on home's surface
        x[S.D] = self.home.alt_amsl_m - alt  # down = -(alt - home alt), as geodetic_to_ned
        # JSBSim's velocities and heading are in the aircraft's own north-east frame; turn
        # them into home's (the meridians converge: 0.34 deg 8 km east of home at 78 N, any
        # angle near a pole, where unturned the aircraft circled and reached nothing)
        gamma = _meridian_convergence_rad(lat, lon, self.home)
        c, s = math.cos(gamma), math.sin(gamma)
        vn, ve = f["velocities/v-north-fps"] * FT, f["velocities/v-east-fps"] * FT
        x[S.VN] = c * vn - s * ve
        x[S.VE] = s * vn + c * ve
        x[S.VD] = f["velocities/v-down-fps"] * FT
        x[S.PHI] = f["attitude/phi-rad"]
        x[S.THETA] = f["attitude/theta-rad"]
        x[S.PSI] = wrap_angle(f["attitude/psi-rad"] + gamma)
        x[S.P] = f["velocities/p-rad_sec"]
        x[S.Q] = f["velocities/q-rad_sec"]
        x[S.R] = f["velocities/r-rad_sec"]
        x[S.AIRSPEED] = f["velocities/vt-fps"] * FT
        x[S.ALPHA] = f["aero/alpha-rad"]
        x[S.BETA] = f["aero/beta-rad"]
        x[S.ALT] = alt
        x[S.AGL] = f["position/h-agl-ft"] * FT
        x[S.FUEL] = f["propulsion/total-fuel-lbs"] * LB
        x[S.THROTTLE_POS] = 0.5 * f["fcs/throttle-pos-norm"]
        x[S.N2] = f["propulsion/engine/n2"]
        x[S.NZ] = f["accelerations/Nz"]
        x[S.MACH] = f["velocities/mach"]
        x[S.THRUST] = f["propulsion/engine/thrust-lbs"] * LBF
        return x

    def property(self, name: str) -> float:
        """Read any JSBSim property (for tests and diagnostics), in JSBSim's units."""
        return float(self._fdm[name])

    # --- linearisation --------------------------------------------------------------------

    def linearise(self) -> F16LinearModel:
        """JSBSim's FGLinearization about the current state, in SI (``F16LinearModel``).

        Meant for the trimmed state (right after construction). FGLinearization leaves the
        time step at 0; it is set back here. It also leaves traces in the instance (the
        perturbed runs change the FCS's and integrators' history: measured, a flight after
        it differs from one without by 0.07 m/s of airspeed in 3 s of aileron work), so
        linearise an instance you will not fly: the module's ``linearise(initial)`` does.
        """
        fdm = self._fdm
        with _quiet():
            lin = jsbsim.FGLinearization(fdm)
            fdm.set_dt(self.physics_dt)
            a_j, b_j, _, _ = lin.state_space
            x_names = list(lin.x_names)
            u_names = list(lin.u_names)
            x0 = np.asarray(lin.x0, dtype=float)
            u0 = np.asarray(lin.u0, dtype=float)
        si = [x_names.index(_JSB_STATE_OF[s][0]) for s in LINEAR_STATES]
        scale = np.array([_JSB_STATE_OF[s][1] for s in LINEAR_STATES])
        ui = [u_names.index(_JSB_INPUT_OF[u]) for u in LINEAR_INPUTS]
        a = np.asarray(a_j, dtype=float)[np.ix_(si, si)]
        b = np.asarray(b_j, dtype=float)[np.ix_(si, ui)]
        # x_SI = S x_JSB: A_SI = S A S^-1, B_SI = S B
        a_si = scale[:, None] * a / scale[None, :]
        b_si = scale[:, None] * b
        return F16LinearModel(
            A=a_si,
            B=b_si,
            x_trim=x0[si] * scale,
            u_trim=u0[ui],
            mass_kg=fdm["inertia/weight-lbs"] * LB,
        )


def trim(initial: F16InitialCondition, *, physics_hz: float = DEFAULT_PHYSICS_HZ) -> F16Trim:
    """Trim the f16 at ``initial`` (a fresh JSBSim instance); raises TrimError if it cannot."""
    return F16Sim(initial, physics_hz=physics_hz).trim_result


def linearise(
    initial: F16InitialCondition, *, physics_hz: float = DEFAULT_PHYSICS_HZ
) -> F16LinearModel:
    """JSBSim's linearisation of the f16 trimmed at ``initial`` (a fresh JSBSim instance)."""
    return F16Sim(initial, physics_hz=physics_hz).linearise()


_CONVERGENCE_STEP_DEG = 1e-5  # ~1 m of latitude


def _meridian_convergence_rad(lat_deg: float, lon_deg: float, home) -> float:
    """The direction of the local north at (lat, lon) in home's north-east frame, clockwise
    from home's north (rad): the direction of a short step north there, by
    ``geodesy.north_east`` (a step south, reversed, within a step of the North Pole). 0 at
    home's meridian; roughly (lon - home lon) * sin(lat) near home."""
    step = (
        _CONVERGENCE_STEP_DEG if lat_deg + _CONVERGENCE_STEP_DEG <= 90.0 else -_CONVERGENCE_STEP_DEG
    )
    n0, e0 = north_east(lat_deg, lon_deg, home)
    n1, e1 = north_east(lat_deg + step, lon_deg, home)
    if step < 0:
        n1, e1 = 2 * n0 - n1, 2 * e0 - e1
    return math.atan2(e1 - e0, n1 - n0)


def linearise_trim(
    *,
    home: HomePosition,
    height_m: float,
    airspeed_m_s: float,
    heading_rad: float,
    fuel_kg: float,
    terrain_amsl_m: float | None,
    physics_hz: float,
) -> F16LinearModel:
    """``linearise`` of level flight at this height, airspeed and heading over ``home``: the
    design model the F-16's flight stack is given (``uautopilot.vehicles.f16.stack``)."""
    initial = F16InitialCondition(
        home,
        height_m=height_m,
        airspeed_m_s=airspeed_m_s,
        heading_rad=heading_rad,
        fuel_kg=fuel_kg,
        terrain_amsl_m=terrain_amsl_m,
    )
    return linearise(initial, physics_hz=physics_hz)
