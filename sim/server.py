"""The lockstep simulator server: a vehicle plant served over MAVLink, PX4 simulator-API style.

The simulator listens on TCP (127.0.0.1:4560 by default, the PX4 convention) and accepts one
autopilot. Then, each control step k (sim time t_k = k dt, time_usec = k * dt_usec):

    send HIL_SENSOR (+ HIL_GPS at 10 Hz), HIL_STATE_QUATERNION, ODOMETRY for the state x_k
    wait for the HIL_ACTUATOR_CONTROLS answering it (LOCKSTEP flag, time_usec >= t_k)
    x_{k+1} = plant.step(x_k, u_k, dt)      (the plant's own substeps)

The first state goes out right after the autopilot connects, without waiting for anything (no
start-up deadlock). ``speed_factor=None`` runs the lockstep as fast as both sides can;
``speed_factor=s`` paces it so sim time runs s times wall time (still lockstep: it only adds
sleeps). The ground truth stays here: the autopilot sees only the messages
(``mavlink_bridge.hil.messages`` documents every field, ``hil.quadrotor`` and ``hil.f16`` the
actuator mappings).

An autopilot that sends no usable HIL_ACTUATOR_CONTROLS for ``timeout_s`` (wall time), or that
closes the connection, ends the run with an ``AutopilotLinkError`` naming it. Actuator messages
without the LOCKSTEP flag, or answering an earlier step (time_usec < t_k), are ignored and
counted (the timeout message says so).

Ids: the simulator's frames carry system id 1 (the vehicle it simulates, as PX4's simulators
do) and component id 200 (MAV_COMP_ID_IMU: the simulator plays the vehicle's sensors). The
autopilot uses 1/1 (MAV_COMP_ID_AUTOPILOT1) on this link.

A vehicle is served through the small ``SimVehicle`` interface (plant step, landed, the
messages of a state, the command of an actuator message), so the F-16 can be served the same way
with its own codec; ``QuadrotorVehicle`` serves ``sim.quadrotor.QuadrotorSim`` and
``F16Vehicle`` serves JSBSim's F-16 (``sim.f16.F16Sim``, airborne and trimmed at time 0; its
engine and fuel go out as NAMED_VALUE_FLOAT, its surfaces and throttle come back in
HIL_ACTUATOR_CONTROLS: ``mavlink_bridge.hil.f16``).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol

import numpy as np

from mavlink_bridge.framing import mavlink
from mavlink_bridge.hil.f16 import decode_f16_actuators, encode_f16_state_messages
from mavlink_bridge.hil.messages import GPS_RATE_HZ, encode_state_messages, is_armed, is_lockstep
from mavlink_bridge.hil.quadrotor import decode_actuators
from mavlink_bridge.link import Link, LinkClosed, LinkError
from mavlink_bridge.stopping import Stopped, ignore_from_now, stop_handling
from sim.quadrotor import QuadrotorSim
from uautopilot.errors import InvalidInputError
from uautopilot.mission.model import DEFAULT_HOME, HomePosition, parse_home
from uautopilot.validate import argparse_type
from uautopilot.vehicles import registry
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR
from uautopilot.vehicles.registry import DEFAULT, NAMES, vehicle

if TYPE_CHECKING:  # JSBSim is imported only to serve the F-16
    from sim.f16 import F16InitialCondition, F16Sim

SIMULATOR_SYSTEM_ID = 1
SIMULATOR_COMPONENT_ID = mavlink.MAV_COMP_ID_IMU  # 200
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4560
DEFAULT_DT_S = 0.004  # 250 Hz control
DEFAULT_SUBSTEPS = 4  # 1 kHz physics
#: wall time without actuator controls before the autopilot counts as gone (a stall is named on
#: stderr after STALL_NOTICE_S and waited out until then: a 3 s pause is survived)
DEFAULT_TIMEOUT_S = 10.0
STALL_NOTICE_S = 2.0
#: once the autopilot is gone, the vehicle is simulated with every command channel at 0 (motors
#: off: a quadrotor falls; the F-16 at idle with centred surfaces) until it rests on the ground
#: or for this much sim time at most
FALL_LIMIT_S = 120.0

_GPS_PERIOD_USEC = round(1e6 / GPS_RATE_HZ)


class AutopilotLinkError(ConnectionError):
    """The autopilot stopped answering, closed the link, or sent an unusable command.

    ``reason``: "timeout", "closed", "bad_command", "no_autopilot". ``sim_time_s``: where the
    run stopped.
    """

    def __init__(self, message: str, reason: str, sim_time_s: float):
        super().__init__(message)
        self.reason = reason
        self.sim_time_s = sim_time_s


class SimVehicle(Protocol):
    """What the server needs of a vehicle: its plant and its wire codec."""

    n_command: int

    def initial_state(self) -> np.ndarray:
        """The state at time 0."""
        ...

    def step(self, state: np.ndarray, command: np.ndarray, dt: float) -> np.ndarray:
        """Advance the plant by one control period (the project's vehicle-model signature)."""
        ...

    @property
    def landed(self) -> bool:
        """Resting on the ground after the last step."""
        ...

    def state_messages(
        self, time_usec: int, state: np.ndarray, previous: np.ndarray | None, dt: float, gps: bool
    ) -> list:
        """The messages of one step, in send order (the last closes the step). ``previous``:
        the state one step earlier (None at time 0), for accelerations; ``gps``: a GPS fix is
        due this step."""
        ...

    def command_from(self, msg) -> np.ndarray:
        """The plant command of a HIL_ACTUATOR_CONTROLS (InvalidInputError if unusable)."""
        ...


class QuadrotorVehicle:
    """``QuadrotorSim`` (one vehicle, ground at z = 0 by default) with the HIL codec.

    plant: a QuadrotorSim with n_vehicles = 1 (default: thesis parameters, 4 substeps, ground
        at 0); initial_state: (12,) or None (at rest on the ground at home); home: the origin
        of the NED frame for lat/lon/alt.
    The accelerometer reads the specific force of the average acceleration over the last step
    (finite difference of the velocity; zero at time 0), airspeeds use the plant's wind.
    """

    n_command = 4

    def __init__(
        self,
        plant: QuadrotorSim | None = None,
        *,
        initial_state=None,
        home: HomePosition = DEFAULT_HOME,
    ) -> None:
        if plant is None:
            plant = QuadrotorSim(THESIS_QUADROTOR, substeps=DEFAULT_SUBSTEPS, ground_z_m=0.0)
        if not isinstance(plant, QuadrotorSim) or plant.n_vehicles != 1:
            raise InvalidInputError("plant: give a QuadrotorSim with n_vehicles = 1")
        if not isinstance(home, HomePosition):
            raise InvalidInputError(f"home: {type(home).__name__} given, a HomePosition expected")
        x0 = np.zeros(12) if initial_state is None else np.array(initial_state, dtype=float)
        if x0.shape != (12,) or not np.all(np.isfinite(x0)):
            raise InvalidInputError(
                f"initial_state: shape {x0.shape} given; a finite (12,) state is expected"
            )
        self.plant = plant
        self.home = home
        self._x0 = x0
        self._g = plant.params.gravity_m_s2

    def initial_state(self) -> np.ndarray:
        return self._x0.copy()

    def step(self, state, command, dt: float) -> np.ndarray:
        return self.plant.step(state, command, dt)

    @property
    def landed(self) -> bool:
        return bool(self.plant.landed[0])

    def state_messages(self, time_usec, state, previous, dt, gps) -> list:
        if previous is None:
            accel = (0.0, 0.0, 0.0)
        else:  # float by float: the same IEEE operations as numpy's (v - v_prev) / dt
            vx, vy, vz = state[3:6].tolist()
            px, py, pz = previous[3:6].tolist()
            accel = ((vx - px) / dt, (vy - py) / dt, (vz - pz) / dt)
        airspeed = None  # still air: the ground speed
        if self.plant.wind is not None:
            airspeed = float(math.dist(state[3:6], self.plant.wind_ned_mps[0]))
        return encode_state_messages(
            time_usec, state, self.home, accel, gravity_m_s2=self._g, airspeed_mps=airspeed, gps=gps
        )

    def command_from(self, msg) -> np.ndarray:
        p = self.plant.params  # the motor range the autopilot's codec scales by
        return decode_actuators(msg, u_min_v2=p.u_min_v2, u_max_v2=p.u_max_v2)


class F16Vehicle:
    """JSBSim's F-16 (``sim.f16.F16Sim``) with the HIL codec's F-16 messages.

    plant: an F16Sim (its initial condition's home is the NED origin for lat/lon/alt). The
    accelerometer reads the specific force of the average acceleration over the last step
    (finite difference of the NED velocity; zero at time 0), the airspeeds are JSBSim's true
    airspeed. The plant's physics rate must divide the server's control period.
    """

    n_command = 4

    def __init__(self, plant: F16Sim) -> None:
        from sim.f16 import F16Sim

        if not isinstance(plant, F16Sim):
            raise InvalidInputError(f"plant: {type(plant).__name__} given, an F16Sim expected")
        self.plant = plant
        self.home = plant.initial.home

    @classmethod
    def trimmed(cls, initial: F16InitialCondition, physics_hz: float = 100.0) -> F16Vehicle:
        """An F-16 trimmed at ``initial`` (TrimError if it cannot be)."""
        from sim.f16 import F16Sim

        return cls(F16Sim(initial, physics_hz=physics_hz))

    def initial_state(self) -> np.ndarray:
        return self.plant.initial_state()

    def step(self, state, command, dt: float) -> np.ndarray:
        return self.plant.step(state, command, dt)

    @property
    def landed(self) -> bool:
        return self.plant.landed

    def state_messages(self, time_usec, state, previous, dt, gps) -> list:
        if previous is None:
            accel = (0.0, 0.0, 0.0)
        else:
            vx, vy, vz = state[3:6].tolist()
            px, py, pz = previous[3:6].tolist()
            accel = ((vx - px) / dt, (vy - py) / dt, (vz - pz) / dt)
        return encode_f16_state_messages(time_usec, state, self.home, accel, gps=gps)

    def command_from(self, msg) -> np.ndarray:
        return decode_f16_actuators(msg)


@dataclass(frozen=True)
class SimRecord:
    """What the server simulated: K steps.

    time_usec (K+1,): the stamp of each state sent; states (K+1, n): the state sent at each
    stamp (states[0] the initial one); commands (K, m): the command applied from stamp k to
    k+1; armed (K,): the SAFETY_ARMED bit of that command.
    """

    time_usec: np.ndarray
    states: np.ndarray
    commands: np.ndarray
    armed: np.ndarray

    @property
    def t(self) -> np.ndarray:
        """(K+1,) sim time of each state, s."""
        return self.time_usec * 1e-6

    @property
    def steps(self) -> int:
        return len(self.commands)


def _positive(value, name: str, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InvalidInputError(f"{name} = {value!r}: give a finite number > 0")
    if value <= 0:
        raise InvalidInputError(f"{name} = {value!r}: must be > 0")
    return float(value)


class SimulatorServer:
    """Serve one vehicle to one autopilot over TCP in lockstep (see the module docstring).

    vehicle: a SimVehicle (default: the thesis quadrotor on the ground at home).
    dt: control period (s), a whole number of microseconds (default 0.004: 250 Hz).
    speed_factor: None = as fast as possible; s > 0 = sim time runs s x wall time.
    timeout_s: wall time without a usable HIL_ACTUATOR_CONTROLS before giving up.
    duration_s: stop after this much sim time (None: run until the autopilot leaves).
    history: keep every state and command for ``record`` (memory grows ~120 kB per simulated
        second at 250 Hz); False keeps only the step count and the last state (``steps``,
        ``last_state``), so an hour-long run stays flat (``uautopilot sim`` without --record).
    port 0 picks a free port (``address`` tells which, after ``open``).
    """

    def __init__(
        self,
        vehicle: SimVehicle | None = None,
        *,
        host: str = DEFAULT_HOST,
        port: int = DEFAULT_PORT,
        dt: float = DEFAULT_DT_S,
        speed_factor: float | None = None,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        duration_s: float | None = None,
        tlog=None,
        history: bool = True,
    ) -> None:
        self.vehicle = vehicle if vehicle is not None else QuadrotorVehicle()
        self.history = bool(history)
        self.steps = 0  # of the last run
        self.last_state: np.ndarray | None = None
        self.host = host
        self.port = port
        self.dt = _positive(dt, "dt")
        self.dt_usec = round(self.dt * 1e6)
        if abs(self.dt * 1e6 - self.dt_usec) > 1e-6 or self.dt_usec < 1:
            raise InvalidInputError(
                f"dt = {dt} s: must be a whole number of microseconds (e.g. 0.004 for 250 Hz) "
                "so that time_usec = k * dt exactly"
            )
        self.speed_factor = _positive(speed_factor, "speed_factor", allow_none=True)
        self.timeout_s = _positive(timeout_s, "timeout_s")
        self.duration_s = _positive(duration_s, "duration_s", allow_none=True)
        self._tlog = tlog
        self._link: Link | None = None
        self._peer: tuple[str, int] | None = None
        self._times: list[int] = []
        self._states: list[np.ndarray] = []
        self._commands: list[np.ndarray] = []
        self._armed: list[bool] = []
        self.ignored_not_lockstep = 0
        self.ignored_stale = 0
        self.wall_time_s = 0.0  # of the last run's stepping loop

    # --- connection -----------------------------------------------------------------------

    def open(self) -> tuple[str, int]:
        """Listen (idempotent); return the (host, port) listened on."""
        if self._link is None:
            self._link = Link.open(
                f"tcpin:{self.host}:{self.port}",
                system_id=SIMULATOR_SYSTEM_ID,
                component_id=SIMULATOR_COMPONENT_ID,
                tlog=self._tlog,
                name="autopilot",
                send_timeout_s=self.timeout_s,
            )
        return self.address

    @property
    def address(self) -> tuple[str, int]:
        if self._link is None:
            raise LinkError("the simulator server is not open; call open() first")
        return self._link.local_address

    def accept(self, timeout_s: float | None = None) -> tuple[str, int]:
        """Wait for the autopilot (forever if timeout_s is None); return its address."""
        self.open()
        link = self._link
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            wait = 0.5 if deadline is None else max(0.0, min(0.5, deadline - time.monotonic()))
            if link.accept(wait):
                self._peer = link.peers[0]
                return self._peer
            if deadline is not None and time.monotonic() >= deadline:
                host, port = self.address
                raise AutopilotLinkError(
                    f"no autopilot connected to the simulator at {host}:{port} within "
                    f"{timeout_s} s; start `uautopilot run`",
                    "no_autopilot",
                    0.0,
                )

    def close(self) -> None:
        if self._link is not None:
            self._link.close()
            self._link = None

    def __enter__(self) -> SimulatorServer:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close()

    # --- the loop -------------------------------------------------------------------------

    @property
    def peer_name(self) -> str:
        if self._peer is None:
            return "autopilot"
        return f"autopilot at {self._peer[0]}:{self._peer[1]}"

    def run(self, accept_timeout_s: float | None = None) -> SimRecord:
        """Accept the autopilot and run the lockstep loop until ``duration_s`` of sim time
        (returns the record) or an AutopilotLinkError (the record so far stays in ``record``).
        """
        if self._peer is None:
            self.accept(accept_timeout_s)
        vehicle = self.vehicle
        link = self._link
        dt, dt_usec = self.dt, self.dt_usec
        n_steps = None if self.duration_s is None else round(self.duration_s / dt)
        x = vehicle.initial_state()
        previous = None
        next_gps = 0
        speed = self.speed_factor
        self._times, self._states, self._commands, self._armed = [], [], [], []
        history = self.history
        self.steps = 0
        wall0 = time.perf_counter()
        k = 0
        try:
            while True:
                t_usec = k * dt_usec
                if speed is not None:
                    lag = wall0 + k * dt / speed - time.perf_counter()
                    if lag > 0.0:
                        time.sleep(lag)
                gps = t_usec >= next_gps
                if gps:
                    next_gps += _GPS_PERIOD_USEC
                if history or not self._times:
                    self._times.append(t_usec)
                    self._states.append(x)
                else:  # only the last state: flat memory over any run length
                    self._times[0] = t_usec
                    self._states[0] = x
                self.last_state = x
                last = n_steps is not None and k >= n_steps
                try:  # the step's messages in one write: the autopilot wakes up once
                    self._send(link, vehicle.state_messages(t_usec, x, previous, dt, gps), t_usec)
                except AutopilotLinkError as exc:
                    if not (last and exc.reason == "closed"):
                        raise
                    # the run is complete; an autopilot gone before the final state is fine
                if last:
                    break
                try:
                    u, armed = self._wait_actuators(link, t_usec)
                except AutopilotLinkError as exc:
                    if exc.reason not in ("closed", "timeout"):
                        raise
                    raise self._fall(exc, x, k) from exc
                previous = x
                x = vehicle.step(x, u, dt)
                if history:
                    self._commands.append(u)
                    self._armed.append(armed)
                k += 1
                self.steps = k
        finally:
            self.wall_time_s = time.perf_counter() - wall0
        return self.record

    def _fall(self, lost: AutopilotLinkError, x: np.ndarray, k: int) -> AutopilotLinkError:
        """The autopilot is gone: the motors stop as a real vehicle's would (every command
        channel 0) and the vehicle is simulated, paced as before, until it rests on the ground
        (or for FALL_LIMIT_S); the error says how it ended."""
        vehicle, dt, speed = self.vehicle, self.dt, self.speed_factor
        if k == 0 or vehicle.landed:  # never flew, or resting on the ground: nothing falls
            return AutopilotLinkError(
                f"{lost}; motors cut (the vehicle was on the ground)", lost.reason, lost.sim_time_s
            )
        u = np.zeros(vehicle.n_command)
        start_k, z0 = k, float(x[2])
        wall0 = time.perf_counter()
        max_down = 0.0
        while not vehicle.landed and (k - start_k) * dt < FALL_LIMIT_S:
            if speed is not None:
                lag = wall0 + (k - start_k) * dt / speed - time.perf_counter()
                if lag > 0.0:
                    time.sleep(lag)
            x = vehicle.step(x, u, dt)
            k += 1
            max_down = max(max_down, float(x[5]))
            if self.history:
                self._times.append(k * self.dt_usec)
                self._states.append(x)
                self._commands.append(u)
                self._armed.append(False)
        self.steps = k
        self.last_state = x
        t = (k - start_k) * dt
        if vehicle.landed:
            how = (
                f"motors cut: the vehicle fell {float(x[2]) - z0:.1f} m in {t:.1f} s and hit "
                f"the ground at {max_down:.1f} m/s"
            )
        else:
            how = f"motors cut: still airborne after {t:.0f} s, {-float(x[2]):.0f} m above home"
        return AutopilotLinkError(f"{lost}; {how}", lost.reason, lost.sim_time_s)

    def _send(self, link: Link, msgs: list, t_usec: int) -> None:
        try:
            link.send_many(msgs)
        except LinkClosed as exc:
            raise AutopilotLinkError(
                f"{self.peer_name} closed the connection (at sim time {t_usec * 1e-6:.3f} s)",
                "closed",
                t_usec * 1e-6,
            ) from exc
        except LinkError as exc:
            raise AutopilotLinkError(
                f"{self.peer_name} stopped reading the simulator's messages for "
                f"{self.timeout_s} s (at sim time {t_usec * 1e-6:.3f} s); is `uautopilot run` "
                "running?",
                "timeout",
                t_usec * 1e-6,
            ) from exc

    def _wait_actuators(self, link: Link, t_usec: int) -> tuple[np.ndarray, bool]:
        start = time.monotonic()
        deadline = start + self.timeout_s
        notice_at = start + STALL_NOTICE_S if self.timeout_s > STALL_NOTICE_S else math.inf
        vehicle = self.vehicle
        while True:
            now = time.monotonic()
            remaining = deadline - now
            if remaining <= 0.0:
                raise AutopilotLinkError(self._timeout_message(t_usec), "timeout", t_usec * 1e-6)
            if now >= notice_at:
                notice_at = math.inf
                print(
                    f"uautopilot sim: {self.peer_name} silent for {now - start:.1f} s (at sim "
                    f"time {t_usec * 1e-6:.3f} s); waiting up to {self.timeout_s:g} s",
                    file=sys.stderr,
                    flush=True,
                )
            try:
                received = link.recv(min(remaining, max(notice_at - now, 0.0)))
            except LinkClosed as exc:
                raise AutopilotLinkError(
                    f"{self.peer_name} closed the connection (at sim time "
                    f"{t_usec * 1e-6:.3f} s, waiting for HIL_ACTUATOR_CONTROLS)",
                    "closed",
                    t_usec * 1e-6,
                ) from exc
            for r in received:
                msg = r.msg
                if msg.get_type() != "HIL_ACTUATOR_CONTROLS":
                    continue
                if not is_lockstep(msg):
                    self.ignored_not_lockstep += 1
                    continue
                if msg.time_usec < t_usec:
                    self.ignored_stale += 1
                    continue
                try:
                    u = vehicle.command_from(msg)
                except InvalidInputError as exc:
                    raise AutopilotLinkError(
                        f"{self.peer_name} sent an unusable command at sim time "
                        f"{t_usec * 1e-6:.3f} s: {exc}",
                        "bad_command",
                        t_usec * 1e-6,
                    ) from exc
                return u, is_armed(msg)

    def _timeout_message(self, t_usec: int) -> str:
        text = (
            f"{self.peer_name} sent no HIL_ACTUATOR_CONTROLS for {self.timeout_s} s "
            f"(at sim time {t_usec * 1e-6:.3f} s); is `uautopilot run` running?"
        )
        notes = []
        if self.ignored_not_lockstep:
            notes.append(f"{self.ignored_not_lockstep} without the LOCKSTEP flag")
        if self.ignored_stale:
            notes.append(f"{self.ignored_stale} for earlier steps")
        if notes:
            text += " (ignored: " + ", ".join(notes) + ")"
        return text

    @property
    def record(self) -> SimRecord:
        """The trajectory so far (also after an error); with ``history`` False only the last
        state (and no commands)."""
        # before the first state (no autopilot came) the widths come from the vehicle
        n_state = len(self._states[0]) if self._states else len(self.vehicle.initial_state())
        n_cmd = self.vehicle.n_command
        return SimRecord(
            time_usec=np.array(self._times, dtype=np.int64),
            states=np.array(self._states).reshape(-1, n_state),
            commands=np.array(self._commands).reshape(-1, n_cmd),
            armed=np.array(self._armed, dtype=bool),
        )


# --- command line (``uautopilot sim``) ---------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="uautopilot sim",
        description="Lockstep simulator (quadrotor or F-16): listens on TCP for the autopilot "
        "(`uautopilot run`), sends HIL_SENSOR / HIL_GPS / HIL_STATE_QUATERNION / ODOMETRY each "
        "step and waits for HIL_ACTUATOR_CONTROLS.",
    )
    p.add_argument("--host", default=DEFAULT_HOST, help="address to listen on (127.0.0.1)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, help="TCP port (4560, PX4's)")
    p.add_argument(
        "--speed-factor",
        type=float,
        default=None,
        help="pace sim time at this multiple of wall time (default: lockstep, as fast as possible)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=DEFAULT_TIMEOUT_S,
        help="seconds without actuator controls before the autopilot counts as gone and the "
        "motors are cut (10; named on stderr after 2)",
    )
    p.add_argument(
        "--duration", type=float, default=None, help="sim-time limit in s (default: none)"
    )
    p.add_argument(
        "--accept-timeout",
        type=float,
        default=None,
        help="seconds to wait for the autopilot to connect (default: forever)",
    )
    p.add_argument(
        "--vehicle",
        choices=NAMES,
        default=DEFAULT,
        help="the vehicle to simulate (the quadrotor starts on the ground at home, the F-16 "
        "trimmed in level flight over home): " + registry.describe(),
    )
    p.add_argument(
        "--rate-hz",
        type=float,
        default=None,
        help=f"control rate (the vehicle's: {registry.rates('control_hz')})",
    )
    p.add_argument(
        "--physics-hz",
        type=float,
        default=None,
        help=f"physics rate (the vehicle's: {registry.rates('physics_hz')})",
    )
    p.add_argument(
        "--height", type=float, default=3048.0, help="F-16: start height above home, m (3048)"
    )
    p.add_argument(
        "--airspeed", type=float, default=180.0, help="F-16: start true airspeed, m/s (180)"
    )
    p.add_argument(
        "--heading-deg", type=float, default=0.0, help="F-16: start true heading, deg (0)"
    )
    p.add_argument(
        "--home",
        type=argparse_type(parse_home),
        default=DEFAULT_HOME,
        help="home LAT,LON,ALT_AMSL_M (PX4 SITL's Zurich home by default)",
    )
    p.add_argument(
        "--record",
        default=None,
        metavar="FILE.npz",
        help="write what was simulated (time_usec, states, commands, armed, wall_time_s) at "
        "the end",
    )
    return p


def _serve_quadrotor(args: argparse.Namespace, physics_hz: float, substeps: int) -> SimVehicle:
    """The thesis quadrotor on the ground at home."""
    plant = QuadrotorSim(THESIS_QUADROTOR, substeps=substeps, ground_z_m=0.0)
    return QuadrotorVehicle(plant, home=args.home)


def _serve_f16(args: argparse.Namespace, physics_hz: float, substeps: int) -> SimVehicle:
    """JSBSim's F-16 trimmed in level flight over home."""
    from sim.f16 import F16InitialCondition, F16Sim  # JSBSim: only for the F-16

    initial = F16InitialCondition(
        args.home,
        height_m=args.height,
        airspeed_m_s=args.airspeed,
        heading_rad=math.radians(args.heading_deg),
    )
    return F16Vehicle(F16Sim(initial, physics_hz=physics_hz))


#: vehicle name (``uautopilot.vehicles.registry``) -> the plant ``uautopilot sim`` serves
PLANTS = {"quadrotor": _serve_quadrotor, "f16": _serve_f16}


def _say(text: str) -> None:
    """Print to stderr; the first stop signal arriving while it prints (the autopilot gone and
    `uautopilot sitl` ending everything at once) is taken and the text printed whole, instead
    of a traceback (found by bench/bench_multi.py with 8 vehicles)."""
    try:
        print(text, file=sys.stderr, flush=True)
    except (Stopped, KeyboardInterrupt):  # later signals are ignored by now
        print(text, file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """``uautopilot sim``: serve the quadrotor until --duration or until the autopilot leaves.

    Returns 0 when the sim-time limit was reached or on SIGTERM, 1 when the autopilot stopped
    answering or closed the link (the message names it), 2 on bad options, 130 on Ctrl-C.
    """
    args = build_parser().parse_args(argv)
    with stop_handling():
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    if args.record and not Path(args.record).absolute().parent.is_dir():  # before serving
        folder = Path(args.record).absolute().parent
        print(
            f"uautopilot sim: --record {args.record}: the folder {folder} does not exist; "
            "create it or give another path",
            file=sys.stderr,
        )
        return 2
    spec = vehicle(args.vehicle)
    rate_hz = args.rate_hz if args.rate_hz is not None else spec.control_hz
    physics_hz = args.physics_hz if args.physics_hz is not None else spec.physics_hz
    try:
        ratio = physics_hz / rate_hz
        if not (math.isfinite(ratio) and ratio >= 1 and abs(ratio - round(ratio)) < 1e-9):
            raise InvalidInputError(
                f"--physics-hz {physics_hz} must be a whole multiple of --rate-hz {rate_hz}"
            )
        served = PLANTS[spec.name](args, physics_hz, round(ratio))
        server = SimulatorServer(
            served,
            host=args.host,
            port=args.port,
            dt=1.0 / rate_hz,
            speed_factor=args.speed_factor,
            timeout_s=args.timeout,
            duration_s=args.duration,
            history=bool(args.record),
        )
        host, port = server.open()
    except (InvalidInputError, LinkError) as exc:
        print(f"uautopilot sim: {exc}", file=sys.stderr)
        return 2
    except Stopped:  # while the plant was built (the F-16 trims for a second or two)
        return 0
    except KeyboardInterrupt:
        print("uautopilot sim: interrupted (Ctrl-C)", file=sys.stderr)
        return 130
    with server:
        print(f"simulator listening on tcp {host}:{port}; waiting for the autopilot", flush=True)
        try:
            peer = server.accept(args.accept_timeout)
            print(f"autopilot connected from {peer[0]}:{peer[1]}", flush=True)
            server.run()
            status = 0
        except AutopilotLinkError as exc:
            _say(f"uautopilot sim: {exc}")
            status = 1
        except Stopped:
            status = 0
        except KeyboardInterrupt:
            _say("uautopilot sim: interrupted (Ctrl-C)")
            status = 130
        ignore_from_now()  # the run is over: a stop changes nothing now (record, last line)
        if args.record:
            rec = server.record
            np.savez(
                args.record,
                time_usec=rec.time_usec,
                states=rec.states,
                commands=rec.commands,
                armed=rec.armed,
                wall_time_s=server.wall_time_s,
            )
        steps = server.steps
        if steps and server.wall_time_s > 0.0:  # 0: the loop's end was never timed
            wall = server.wall_time_s
            sim_t = steps * server.dt
            x = server.last_state
            print(
                f"simulated {sim_t:.3f} s ({steps} steps) in {wall:.3f} s wall: "
                f"{sim_t / wall:.1f}x real time, {steps / wall:.0f} steps/s; final "
                f"position NED ({x[0]:.3f}, {x[1]:.3f}, {x[2]:.3f}) m"
            )
    return status


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
