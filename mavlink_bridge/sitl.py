"""``uautopilot sitl``: the simulator and the autopilot as two processes over MAVLink.

With a mission file this is a ground station too: it uploads the mission with the mission
protocol, arms, starts AUTO/MISSION, watches the progress until the vehicle has landed and
disarmed, stops both processes and prints the same summary as ``uautopilot fly``, computed from
what the simulator simulated and what the autopilot recorded. Without one it runs both until
interrupted, for an external ground station (QGroundControl, MAVProxy, MAVSDK) on the PX4
SITL ports. Either process dying is reported by name, and the command exits non-zero.
"""

from __future__ import annotations

import math
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mavlink_bridge.gcs_client import GroundStation, VehicleError
from uautopilot.flight_metrics import FlightSummary, summarise
from uautopilot.mission import Mission


class Stopped(VehicleError):
    """SIGTERM arrived: the command stops, ending both processes first."""


@contextmanager
def _stop_on_sigterm():
    """Inside: the first SIGTERM raises ``Stopped`` (so the ``finally`` that ends the two
    processes runs; Python's default would end this process and leave them running), later
    ones are ignored while that happens. Only in the main thread, where signals are handled."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    raised = False

    def handler(signum, frame) -> None:
        nonlocal raised
        if not raised:
            raised = True
            raise Stopped("stopped by SIGTERM")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


@dataclass(frozen=True)
class SitlResult:
    summary: FlightSummary
    sim_record: dict
    autopilot_record: dict
    statustext: tuple[str, ...]


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    """A port free on 127.0.0.1 right now (TCP or UDP)."""
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _python_main(module: str, args: list[str], log) -> subprocess.Popen:
    code = f"import sys; from {module} import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.Popen(
        [sys.executable, "-c", code, *args], stdout=log, stderr=log, stdin=subprocess.DEVNULL
    )


class _Processes:
    """The two processes; ``check`` names one that has died."""

    def __init__(self, sim_args: list[str], ap_args: list[str], log):
        self.sim = _python_main("sim.server", sim_args, log)
        self.autopilot = _python_main("mavlink_bridge.runtime", ap_args, log)

    def check(self) -> None:
        for name, proc in (("simulator", self.sim), ("autopilot", self.autopilot)):
            code = proc.poll()
            if code is not None:
                raise VehicleError(f"the {name} process exited with status {code}")

    def stop(self) -> None:
        for proc in (self.autopilot, self.sim):
            if proc.poll() is None:
                proc.terminate()
        for proc in (self.autopilot, self.sim):
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


def fly_sitl(
    mission: Mission,
    *,
    workdir: str | None = None,
    speed_factor: float | None = None,
    timeout_s: float | None = None,
    tlog_path: str | None = None,
    log=None,
) -> SitlResult:
    """Fly ``mission`` over MAVLink lockstep with the simulator and autopilot as processes."""
    h = mission.home
    home = f"{h.lat_deg!r},{h.lon_deg!r},{h.alt_amsl_m!r}"
    with tempfile.TemporaryDirectory(dir=workdir) as tmp:
        sim_rec, ap_rec = Path(tmp, "sim.npz"), Path(tmp, "autopilot.npz")
        sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
        sim_args = [
            "--port",
            str(sim_port),
            "--home",
            home,
            "--record",
            str(sim_rec),
            "--accept-timeout",
            "30",
        ]
        if speed_factor is not None:
            sim_args += ["--speed-factor", str(speed_factor)]
        ap_args = [
            "--sim",
            f"tcp:127.0.0.1:{sim_port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs_port}",
            "--home",
            home,
            "--record",
            str(ap_rec),
        ]
        if tlog_path:
            ap_args += ["--tlog", tlog_path]
        gs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", vehicle_name="autopilot")
        with _stop_on_sigterm():
            procs = _Processes(sim_args, ap_args, log if log is not None else subprocess.DEVNULL)
            try:
                gs.wait_heartbeat(30.0)
                gs.upload(mission)
                gs.arm()
                gs.start_mission()
                limit = timeout_s if timeout_s is not None else 600.0
                completed = _watch(gs, procs, len(mission.items), limit)
            finally:
                procs.stop()
                gs.close()
        sim = dict(np.load(sim_rec)) if sim_rec.exists() else None
        ap = dict(np.load(ap_rec)) if ap_rec.exists() else None
    if sim is None or ap is None:
        raise VehicleError("a process ended without writing its record; see its output")
    return SitlResult(
        summary=_summary(sim, ap, len(mission.items), completed),
        sim_record=sim,
        autopilot_record=ap,
        statustext=tuple(gs.progress.statustext),
    )


def _watch(gs: GroundStation, procs: _Processes, n_items: int, limit_s: float) -> bool:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        procs.check()
        if gs.watch_mission(n_items, 0.5):
            return True
    return False


def _summary(sim: dict, ap: dict, n_items: int, completed: bool) -> FlightSummary:
    t_sim = sim["time_usec"]
    dt_us = int(t_sim[1] - t_sim[0]) if len(t_sim) > 1 else 4000
    rows = ((ap["time_usec"] - t_sim[0]) // dt_us).astype(int)
    rows = rows[rows + 1 < len(sim["states"])]
    n = len(rows)
    flying = ap["armed"][:n] & ap["u"][:n].any(axis=1)
    start = int(np.argmax(flying)) if flying.any() else 0
    dt = dt_us * 1e-6
    return summarise(
        states=sim["states"][rows + 1],
        commands=sim["commands"][rows],
        setpoints=ap["setpoint"][:n],
        saturated=ap["saturated"][:n],
        cruising=ap["cruising"][:n],
        item_index=ap["mission_seq"][:n],
        dt=dt,
        reached=[int(s) for s in ap["reached"]],
        items_total=n_items,
        completed=completed,
        reason="mission complete" if completed else "timeout",
        takeoff_time_s=start * dt if flying.any() else math.nan,
    )


def serve(
    sim_port: int = 4560,
    gcs_urls: tuple[str, ...] = (),
    home: str | None = None,
    speed_factor: float | None = 1.0,
    log=None,
) -> int:
    """Run both processes for an external ground station until one of them ends (returns 1)
    or Ctrl-C / SIGTERM (returns 0); both are ended before it returns."""
    sim_args = ["--port", str(sim_port)]
    ap_args = ["--sim", f"tcp:127.0.0.1:{sim_port}"]
    if home:
        sim_args += ["--home", home]
        ap_args += ["--home", home]
    if speed_factor is not None:
        sim_args += ["--speed-factor", str(speed_factor)]
    for url in gcs_urls:
        ap_args += ["--gcs", url]
    with _stop_on_sigterm():
        procs = _Processes(sim_args, ap_args, log)
        try:
            while True:
                procs.check()
                time.sleep(0.2)
        except (KeyboardInterrupt, Stopped):
            return 0
        except VehicleError as exc:
            print(f"uautopilot sitl: {exc}", file=sys.stderr)
            return 1
        finally:
            procs.stop()
