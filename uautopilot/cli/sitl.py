"""``uautopilot sitl``: the simulator and the autopilot as two processes over MAVLink.

With a mission file this is a ground station too: it uploads the mission with the mission
protocol, arms, starts AUTO/MISSION, watches the progress until the vehicle has landed and
disarmed, stops both processes and prints the same summary as ``uautopilot fly``, computed from
what the simulator simulated and what the autopilot recorded. Without one it runs both until
interrupted, for an external ground station (QGroundControl, MAVProxy, MAVSDK) on the PX4
SITL ports. Either process dying is reported by name, and the command exits non-zero.

``vehicle="f16"``: the simulator serves JSBSim's F-16 trimmed in level flight over home
(``height_m`` above it, the cruise airspeed, heading towards the first waypoint, as ``uautopilot
fly --vehicle f16`` starts it), the autopilot flies it with the F-16 stack at 100 Hz; the ground
station uploads (the autopilot checks the mission for the aircraft and may refuse it with the
reason), arms (engages the autopilot) and starts the mission, and the flight ends
``orbit_after_s`` of wall time after the last item was reached (the aircraft orbits). The summary
is ``sim.f16_flight``'s ``F16FlightSummary``, computed from the simulator's true states.

A .plan's ``hoverSpeed`` is the quadrotor's horizontal speed for the mission in ``uautopilot
fly`` (``Navigator``); the mission protocol has no field for it, so after the upload this ground
station sends it as MAV_CMD_DO_CHANGE_SPEED (ground speed), and the SITL flight is the in-process
one. QGroundControl itself keeps ``hoverSpeed`` as an offline-planning figure for its time
estimates (``offlineEditingHoverSpeed``) and sends a speed only as a DO_CHANGE_SPEED item of the
mission (its "Flight speed" setting). The F-16's ``cruiseSpeed`` is not sent: its autopilot
takes speed changes only as mission items.

Photos: the autopilot sends each photo its mission's camera takes as CAMERA_TRIGGER and
CAMERA_IMAGE_CAPTURED (in the tlog, drawn by ``--rrd``); the summary's photos, camera actions
and jumps are those of the autopilot's record file, as ``uautopilot fly`` reports them.
"""

from __future__ import annotations

import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections import deque
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_bridge.gcs_client import GroundStation, VehicleError
from uautopilot.errors import InvalidInputError
from uautopilot.mission.metrics import FlightSummary, summarise
from uautopilot.mission.model import MavCmd, Mission, to_local
from uautopilot.vehicles import registry


class Stopped(VehicleError):
    """SIGTERM arrived: the command stops, ending both processes first."""


@contextmanager
def stop_on_sigterm():
    """Inside: the first SIGTERM raises ``Stopped`` and the first Ctrl-C (SIGINT)
    ``KeyboardInterrupt`` (so the ``finally`` that ends the two processes runs; Python's
    default for SIGTERM would end this process and leave them running); any later signal of
    either kind is ignored while that happens, so a second Ctrl-C cannot cut the cleanup
    short. Only in the main thread, where signals are handled."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def handler(signum, frame) -> None:
        nonlocal raised
        if not raised:
            raised = True
            if signum == signal.SIGINT:
                raise KeyboardInterrupt
            raise Stopped("stopped by SIGTERM")

    previous = {sig: signal.signal(sig, handler) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, old in previous.items():
            signal.signal(sig, old)


@dataclass(frozen=True)
class SitlResult:
    summary: FlightSummary  # F16FlightSummary for the F-16
    sim_record: dict
    autopilot_record: dict
    statustext: tuple[str, ...]


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port free on 127.0.0.1 right now (TCP or UDP)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _python_main(module: str, args: list[str], cpu: int | None = None) -> subprocess.Popen:
    # SIGINT ignored: a Ctrl-C in the terminal reaches the whole process group, and this
    # process ends both children itself (SIGTERM) after a Ctrl-C; interrupted on their own
    # they printed tracebacks. Pinned after the imports: the two start-ups (~1.5 s of CPU
    # each) still run side by side.
    # The child also asks the kernel for a SIGTERM when this process dies (Linux's
    # PR_SET_PDEATHSIG), and checks it was not already orphaned: a `sitl` killed with
    # SIGKILL (a test's timeout, the OOM killer) left both children flying for good.
    pin = f"os.sched_setaffinity(0, {{{cpu}}}); " if cpu is not None else ""
    death = (
        "import ctypes; ctypes.CDLL(None).prctl(1, signal.SIGTERM); "  # 1: PR_SET_PDEATHSIG
        f"os.getppid() == {os.getpid()} or sys.exit('parent gone'); "
        if sys.platform.startswith("linux")
        else ""
    )
    code = (
        "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
        f"{death}from {module} import main; {pin}sys.exit(main(sys.argv[1:]))"
    )
    return subprocess.Popen(
        [sys.executable, "-c", code, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        stdin=subprocess.DEVNULL,
        text=True,
        errors="replace",
    )


def lockstep_cpu() -> int | None:
    """The CPU to run both lockstep processes on (the highest this process may use), or None
    where the OS has no CPU affinity.

    In lockstep the simulator and the autopilot take turns (each waits for the other's
    message), so one CPU costs them no parallelism, and it spares every step two cross-CPU
    wake-ups: on the 2-vCPU development VM a box flight ran at 13.5x real time with both on one
    CPU against 5-10x when the scheduler spread them (bench/bench_sitl.py, bench/README.md),
    and also with two busy processes competing for the CPUs (the scheduler moves those)."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    cpus = os.sched_getaffinity(0)
    return max(cpus) if cpus else None


_TAIL_LINES = 20  # of a child's stderr, kept to say why it failed


class _Child:
    """One child process; threads pass its output on to ``log`` (None: dropped) and keep the
    last lines of its stderr, which say why it failed."""

    def __init__(self, name: str, command: str, proc: subprocess.Popen, log):
        self.name, self.command, self.proc = name, command, proc
        self.stderr_tail: deque[str] = deque(maxlen=_TAIL_LINES)
        self._lock = threading.Lock()
        self._log = log
        self._threads = [
            threading.Thread(target=self._pump, args=(proc.stdout, False), daemon=True),
            threading.Thread(target=self._pump, args=(proc.stderr, True), daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _pump(self, stream, keep: bool) -> None:
        for line in stream:
            if keep:
                with self._lock:
                    self.stderr_tail.append(line.rstrip("\n"))
            if self._log is not None:
                with self._lock:
                    self._log.write(line)
                    self._log.flush()
        stream.close()

    def join_output(self, timeout_s: float) -> None:
        """Until its output is all read (it has exited), at most ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        for t in self._threads:
            t.join(max(0.0, deadline - time.monotonic()))

    def failure(self) -> str:
        """Why it ended, as "the autopilot process (uautopilot run) exited with status 2:
        <its own last words on stderr>"."""
        with self._lock:
            lines = [line for line in self.stderr_tail if line.strip()]
        own = [line for line in lines if line.startswith(self.command + ":")]
        said = own[-2:] if own else lines[-2:]  # its own message, else a traceback's end
        text = f"the {self.name} process ({self.command}) exited with status {self.proc.returncode}"
        return text + (": " + " | ".join(said) if said else " (it printed nothing)")


class _Processes:
    """The two processes; ``check`` names one that has died, with its own message and exit
    status. ``cpu``: run both on it."""

    def __init__(self, sim_args: list[str], ap_args: list[str], log, cpu: int | None = None):
        self.sim = _Child(
            "simulator", "uautopilot sim", _python_main("sim.server", sim_args, cpu), log
        )
        self.autopilot = _Child(
            "autopilot", "uautopilot run", _python_main("uautopilot.cli.run", ap_args, cpu), log
        )
        self.children = (self.sim, self.autopilot)

    def check(self, grace_s: float = 0.0) -> None:
        """Raise VehicleError if a process has exited (waiting up to ``grace_s`` for one to).

        The one that exited first is named first: the other usually follows it because the
        link between them closed (given 0.5 s to do so, then both are named)."""
        deadline = time.monotonic() + grace_s
        while True:
            dead = [c for c in self.children if c.proc.poll() is not None]
            if dead or time.monotonic() >= deadline:
                break
            time.sleep(0.02)
        if not dead:
            return
        first = dead[0] if len(dead) == 1 else None
        others = [c for c in self.children if c is not dead[0]] if first else []
        for c in others:  # did the other one follow it?
            try:
                c.proc.wait(0.5)
            except subprocess.TimeoutExpired:
                pass
        for c in self.children:
            if c.proc.poll() is not None:
                c.join_output(2.0)
        ordered = [first] if first else list(dead)
        ordered += [c for c in self.children if c not in ordered and c.proc.poll() is not None]
        raise VehicleError("; then ".join(c.failure() for c in ordered))

    def stop(self) -> None:
        for c in (self.autopilot, self.sim):
            if c.proc.poll() is None:
                c.proc.terminate()
        for c in (self.autopilot, self.sim):
            try:
                c.proc.wait(10)
            except subprocess.TimeoutExpired:
                c.proc.kill()
                c.proc.wait(5)
            c.join_output(2.0)


def fly_sitl(
    mission: Mission,
    *,
    workdir: str | None = None,
    speed_factor: float | None = None,
    timeout_s: float | None = None,
    tlog_path: str | None = None,
    controller_rrd_path: str | None = None,
    log=None,
    vehicle: str = "quadrotor",
    height_m: float = 3048.0,
    orbit_after_s: float = 0.5,
    one_cpu: bool = True,
    cpu: int | None = None,
    system_id: int = 1,
    progress=None,
) -> SitlResult:
    """Fly ``mission`` over MAVLink lockstep with the simulator and autopilot as processes
    (``vehicle``: "quadrotor" or "f16", see the module docstring). ``one_cpu``: run the two
    processes on one CPU when they run as fast as they can (no ``speed_factor``), see
    ``lockstep_cpu``; ``cpu`` names that CPU instead (several flights at once spread over the
    CPUs). ``system_id``: the vehicle's MAVLink system id. ``log``: where the processes'
    output goes (None: kept only to name the reason when one fails).
    ``progress(sim_time_s, items_reached)``, if given, is called as the flight goes on (a few
    times a second).

    A process that exits early is reported at once as a VehicleError with its own message and
    exit status (not as a ground-station timeout)."""
    try:
        spec = registry.vehicle(vehicle)
    except InvalidInputError as exc:
        raise VehicleError(str(exc)) from None
    f16 = spec.name == "f16"  # flown to its orbit and summarised from the true states
    h = mission.home
    home = f"{h.lat_deg!r},{h.lon_deg!r},{h.alt_amsl_m!r}"
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        sim_rec, ap_rec = Path(tmp, "sim.npz"), Path(tmp, "autopilot.npz")
        sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
        # every value as --option=value: a negative latitude or heading, or a path beginning
        # with '-', is not taken for an option
        sim_args = [
            f"--port={sim_port}",
            f"--home={home}",
            f"--vehicle={spec.name}",
            f"--record={sim_rec}",
            "--accept-timeout=30",
        ]
        if f16:
            sim_args += [f"--height={float(height_m)!r}"]
            sim_args += [f"--heading-deg={_first_heading_deg(mission)!r}"]
        if speed_factor is not None:
            sim_args += [f"--speed-factor={float(speed_factor)!r}"]
        ap_args = [
            f"--sim=tcp:127.0.0.1:{sim_port}",
            f"--gcs=udpout:127.0.0.1:{gcs_port}",
            f"--home={home}",
            f"--vehicle={spec.name}",
            f"--record={ap_rec}",
            f"--system-id={int(system_id)}",
        ]
        if tlog_path:
            ap_args += [f"--tlog={tlog_path}"]
        if controller_rrd_path:
            ap_args += [f"--rrd={controller_rrd_path}"]
        gs = GroundStation(
            f"udpin:127.0.0.1:{gcs_port}", vehicle_name="autopilot", vehicle_id=int(system_id)
        )
        n_items = len(mission.items)
        report = _Reporter(gs, progress)
        with stop_on_sigterm():
            if not (one_cpu and speed_factor is None):
                cpu = None
            elif cpu is None:
                cpu = lockstep_cpu()
            procs = _Processes(sim_args, ap_args, log, cpu)
            try:
                try:
                    _wait_heartbeat(gs, procs, 30.0)
                    gs.upload(mission)
                    if not f16 and mission.hover_speed_m_s is not None:
                        gs.change_speed(mission.hover_speed_m_s)  # what `fly` flies it at
                    gs.arm()
                    gs.start_mission()
                    limit = timeout_s if timeout_s is not None else 600.0
                    if f16:
                        completed = _watch_f16(gs, procs, n_items, limit, orbit_after_s, report)
                    else:
                        completed = _watch(gs, procs, n_items, limit, report)
                except VehicleError:
                    procs.check(grace_s=0.3)  # a process that died is the cause: name it
                    raise
            finally:
                procs.stop()
                gs.close()
        sim = dict(np.load(sim_rec)) if sim_rec.exists() else None
        ap = dict(np.load(ap_rec)) if ap_rec.exists() else None
    if sim is None or ap is None:
        raise VehicleError("a process ended without writing its record; see its output")
    summary = (
        f16_summary(sim, ap, mission, completed)
        if f16
        else _summary(sim, ap, n_items, completed, mission)
    )
    return SitlResult(
        summary=summary,
        sim_record=sim,
        autopilot_record=ap,
        statustext=tuple(gs.progress.statustext),
    )


class _Reporter:
    """Calls ``progress(sim_time_s, items_reached)`` with what the ground station has seen."""

    def __init__(self, gs: GroundStation, progress) -> None:
        self._gs, self._progress = gs, progress

    def __call__(self) -> None:
        if self._progress is not None:
            p = self._gs.progress
            self._progress(p.time_boot_ms * 1e-3, len(p.reached))


def _wait_heartbeat(gs: GroundStation, procs: _Processes, limit_s: float) -> None:
    """The autopilot's first HEARTBEAT; a process that exits meanwhile is named at once."""
    deadline = time.monotonic() + limit_s
    while True:
        procs.check()
        try:
            gs.wait_heartbeat(min(0.25, max(0.01, deadline - time.monotonic())))
            return
        except VehicleError:
            if time.monotonic() >= deadline:
                raise VehicleError(
                    f"the autopilot sent no HEARTBEAT within {limit_s:.1f} s (both processes "
                    "are running; run with --verbose to see their output)"
                ) from None


def _watch(gs: GroundStation, procs: _Processes, n_items: int, limit_s: float, report) -> bool:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        procs.check()
        done = gs.watch_mission(n_items, 0.25)
        report()
        if done:
            return True
    return False


def _first_heading_deg(mission: Mission) -> float:
    """Heading from home towards the first waypoint (0 without one), deg."""
    for li in to_local(mission).items:
        if li.north_m is not None and li.east_m is not None:
            return math.degrees(math.atan2(li.east_m, li.north_m))
    return 0.0


def _watch_f16(
    gs: GroundStation,
    procs: _Processes,
    n_items: int,
    limit_s: float,
    orbit_after_s: float,
    report,
) -> bool:
    """Until the last item is reached (then ``orbit_after_s`` more of the orbit), or timeout."""
    deadline = time.monotonic() + limit_s
    p = gs.progress
    while time.monotonic() < deadline:
        procs.check()
        gs.watch_mission(n_items, 0.2)  # pumps the progress; the F-16 never disarms
        report()
        if (n_items - 1) in p.reached:
            end = time.monotonic() + orbit_after_s
            while time.monotonic() < end:
                gs.watch_mission(n_items, 0.05)
            report()
            return True
    return False


def f16_summary(sim: dict, ap: dict, mission: Mission, completed: bool):
    """``sim.f16_flight.F16FlightSummary`` of an F-16 SITL flight: the simulator's true states
    (the rows the autopilot answered), the autopilot's setpoints, reached items and jumps."""
    from mavlink_bridge.runtime import mission_record_from_arrays
    from sim.f16_flight import F16FlightSummary, _steady_cruise
    from uautopilot.vehicles.f16 import state as S
    from uautopilot.vehicles.f16.navigation import F16NavParams

    t_sim = sim["time_usec"]
    dt_us = int(t_sim[1] - t_sim[0]) if len(t_sim) > 1 else 10_000
    dt = dt_us * 1e-6
    rows = ((ap["time_usec"] - t_sim[0]) // dt_us).astype(int)
    rows = rows[rows + 1 < len(sim["states"])]
    n = len(rows)
    states = sim["states"][rows + 1]  # after each answered step, as fly_f16_mission records
    commands = sim["commands"][rows]
    setpoints = ap["setpoint"][:n]
    engaged = ap["armed"][:n]
    phase = np.where(ap["cruising"][:n], "leg", "orbit").astype(object)
    cruising = _steady_cruise(states, setpoints, phase, dt, 30.0) & engaged
    speed_err = np.abs(states[:, S.AIRSPEED] - setpoints[:, 0]) / setpoints[:, 0] * 100.0
    items = {it.seq: it for it in mission.items}
    local = {li.seq: li for li in to_local(mission).items}
    reached = [int(s) for s in ap["reached"]]
    by_usec = {int(t): k for k, t in enumerate(t_sim)}
    dist, alt_err, waypoints = [], [], set()
    for seq, t_usec in zip(reached, ap["reached_usec"], strict=True):
        item = items.get(seq)
        if item is None or item.command != MavCmd.NAV_WAYPOINT:
            continue
        waypoints.add(seq)  # a jump's repeats count once
        x = sim["states"][by_usec[int(t_usec)]]  # the state the autopilot saw at the reach
        li = local[seq]
        dist.append(math.hypot(x[S.N] - li.north_m, x[S.E] - li.east_m))
        alt_err.append(abs(li.down_m - x[S.D]))
    wp_total = sum(1 for it in mission.items if it.command == MavCmd.NAV_WAYPOINT)
    wall = float(sim.get("wall_time_s", math.nan))
    sim_time = n * dt
    fly = states[engaged] if engaged.any() else states
    _, _, jumps = mission_record_from_arrays(ap)  # the autopilot's record: DO_JUMPs taken
    return F16FlightSummary(
        completed=completed,
        reason="mission complete" if completed else "timeout",
        items_reached=len(set(reached)),
        items_total=len(mission.items),
        waypoints_reached=len(waypoints),
        waypoints_total=wp_total,
        sim_time_s=sim_time,
        wall_time_s=wall,
        real_time_factor=sim_time / wall if wall > 0 else math.nan,
        max_waypoint_distance_m=max(dist, default=math.nan),
        max_waypoint_altitude_error_m=max(alt_err, default=math.nan),
        max_cruise_airspeed_error_pct=float(speed_err[cruising].max())
        if cruising.any()
        else math.nan,
        cruise_samples=int(cruising.sum()),
        max_alpha_deg=math.degrees(float(fly[:, S.ALPHA].max())),
        max_bank_deg=math.degrees(float(np.abs(fly[:, S.PHI]).max())),
        max_nz_g=float(fly[:, S.NZ].max()),
        min_nz_g=float(fly[:, S.NZ].min()),
        min_height_agl_m=float(states[:, S.AGL].min()),
        max_throttle=float(commands[:, S.THROTTLE].max()),
        fuel_start_kg=float(sim["states"][0, S.FUEL]),
        fuel_end_kg=float(states[-1, S.FUEL]),
        fuel_planned_kg=_planned_fuel(mission, sim["states"][0], F16NavParams()),
        jumps=tuple(sorted(jumps.items())),
    )


def _planned_fuel(mission: Mission, x0, params) -> float:
    from uautopilot.vehicles.f16 import state as S
    from uautopilot.vehicles.f16.navigation import check_f16_mission

    plan = check_f16_mission(
        mission,
        params,
        start_ned=(float(x0[S.N]), float(x0[S.E]), float(x0[S.D])),
        fuel_kg=float(x0[S.FUEL]),
    )
    return plan.fuel_needed_kg


def _summary(
    sim: dict, ap: dict, n_items: int, completed: bool, mission: Mission | None = None
) -> FlightSummary:
    """The FlightSummary of a quadrotor SITL flight: the simulator's states, the autopilot's
    setpoints, reached items, and its mission's photos, actions and jumps (its record file);
    the fence and rally counts of ``mission`` (None: none)."""
    from mavlink_bridge.runtime import mission_record_from_arrays
    from uautopilot.vehicles.quadrotor.navigator import NavigatorRecord

    photos, actions, jumps = mission_record_from_arrays(ap)
    record = NavigatorRecord(photos=photos, actions=actions, jumps=jumps, endless=None)
    t_sim = sim["time_usec"]
    dt_us = int(t_sim[1] - t_sim[0]) if len(t_sim) > 1 else 4000
    rows = ((ap["time_usec"] - t_sim[0]) // dt_us).astype(int)
    rows = rows[rows + 1 < len(sim["states"])]
    n = len(rows)
    flying = ap["armed"][:n] & ap["u"][:n].any(axis=1)
    start = int(np.argmax(flying)) if flying.any() else 0
    if completed and flying.any():  # it ended at the disarm after landing, as fly_mission
        # does: the rows after it are the lockstep running on until the processes stopped
        disarmed = np.flatnonzero(~ap["armed"][start:n])
        if disarmed.size:
            n = start + int(disarmed[0]) + 1
            rows = rows[:n]
    dt = dt_us * 1e-6
    return summarise(
        states=sim["states"][rows + 1],
        commands=sim["commands"][rows],
        setpoints=ap["setpoint"][:n],
        saturated=ap["saturated"][:n],
        limits=ap["limits"][:n] if "limits" in ap else None,
        cruising=ap["cruising"][:n],
        item_index=ap["mission_seq"][:n],
        dt=dt,
        reached=[int(s) for s in ap["reached"]],
        items_total=n_items,
        completed=completed,
        reason="mission complete" if completed else "timeout",
        takeoff_time_s=start * dt if flying.any() else math.nan,
        record=record,
        mission=mission,
    )


#: PX4's multi-vehicle SITL ports: vehicle i (0-based) has simulator 4560 + i, system id
#: i + 1, its offboard-API (MAVSDK) stream on 14540 + i; every vehicle streams to the ground
#: station on 14550, which tells them apart by system id
GCS_PORT = 14550
OFFBOARD_PORT = 14540


def vehicle_ports(i: int, sim_port: int = 4560) -> tuple[int, int, tuple[str, ...]]:
    """(simulator port, system id, ground-station URLs) of vehicle ``i`` of a SITL."""
    urls = (f"udpout:127.0.0.1:{GCS_PORT}", f"udpout:127.0.0.1:{OFFBOARD_PORT + i}")
    return sim_port + i, i + 1, urls


def serve(
    sim_port: int = 4560,
    gcs_urls: tuple[str, ...] = (),
    home: str | None = None,
    speed_factor: float | None = 1.0,
    log=None,
    vehicle: str = registry.DEFAULT,
    vehicles: int = 1,
) -> int:
    """Run the processes for external ground stations until one of them ends (returns 1,
    naming it with its message), SIGTERM (returns 0) or Ctrl-C (returns 130, after one line
    saying so); all are ended before it returns. ``vehicles`` > 1: that many simulator and
    autopilot pairs on PX4's multi-vehicle ports (``vehicle_ports``; ``gcs_urls`` must then be
    empty). ``log``: where their output goes (default: this process's stderr)."""
    spec = registry.vehicle(vehicle)
    if isinstance(vehicles, bool) or not isinstance(vehicles, int) or not 1 <= vehicles <= 16:
        raise InvalidInputError(f"vehicles = {vehicles!r}: give 1..16")
    if vehicles > 1 and gcs_urls:
        raise InvalidInputError(
            "several vehicles take PX4's ports (14550 for all, 14540 + i each): give no "
            "ground-station URLs"
        )
    pairs = []
    for i in range(vehicles):
        port, system_id, urls = (
            vehicle_ports(i, sim_port) if vehicles > 1 else (sim_port, 1, gcs_urls)
        )
        sim_args = [f"--port={port}", f"--vehicle={spec.name}"]
        ap_args = [f"--sim=tcp:127.0.0.1:{port}", f"--vehicle={spec.name}"]
        ap_args += [f"--system-id={system_id}"]
        if home:
            sim_args += [f"--home={home}"]
            ap_args += [f"--home={home}"]
        if speed_factor is not None:
            sim_args += [f"--speed-factor={float(speed_factor)!r}"]
        ap_args += [f"--gcs={url}" for url in urls]
        pairs.append((sim_args, ap_args))
    t0 = time.monotonic()
    out = log if log is not None else sys.stderr
    with stop_on_sigterm():
        started = []
        try:
            for sim_args, ap_args in pairs:
                started.append(_Processes(sim_args, ap_args, out))
            while True:
                for procs in started:
                    procs.check()
                time.sleep(0.2)
        except Stopped:
            status, said = 0, None
        except KeyboardInterrupt:
            status = 130
            what = "simulator and autopilot" if vehicles == 1 else f"{vehicles} vehicles"
            said = f"interrupted (Ctrl-C) after {time.monotonic() - t0:.0f} s; {what} stopped"
        except VehicleError as exc:
            status, said = 1, str(exc)
        finally:
            for procs in started:
                procs.stop()
    if said:  # after the processes' last words
        print(f"uautopilot sitl: {said}", file=sys.stderr)
    return status
