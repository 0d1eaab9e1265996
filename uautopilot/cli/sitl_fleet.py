"""Several vehicles' missions flown at once over lockstep SITL (``uautopilot sitl --vehicles N``).

Each vehicle is its own simulator and autopilot process pair, exactly as one ``uautopilot
sitl MISSION`` flight (:func:`uautopilot.cli.sitl.fly_sitl`), with PX4's multi-vehicle system
ids 1..N; this process is every vehicle's ground station (one thread each, on free loopback
ports: the PX4 ports 4560+i / 14540+i are for ground stations of your own, ``sitl --vehicles
N`` without a mission). Lockstep pairs run as fast as they can, pair i on CPU i mod (the CPUs
this process may use), its two processes together (see ``lockstep_cpu``).

The missions: one per vehicle, or one for all, flown by vehicle i from a home 3 i m north of
the mission's (:mod:`uautopilot.mission.offset`, PX4's spawn spacing).

A vehicle that fails (a process exiting, a ground-station timeout) is reported with its own
message; the others fly on. Ctrl-C or SIGTERM stops every flight and ends every process.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass

from mavlink_bridge.gcs_client import VehicleError
from mavlink_bridge.link import LinkError
from uautopilot.cli.sitl import SitlResult, Stopped, fly_sitl, stop_on_sigterm
from uautopilot.mission.model import Mission

_JOIN_POLL_S = 0.2


@dataclass(frozen=True)
class FleetFlight:
    """One vehicle's flight: its system id, the mission it flew, and the SITL result, or the
    error that ended it (its own message)."""

    system_id: int
    mission: Mission
    result: SitlResult | None
    error: str | None

    @property
    def completed(self) -> bool:
        return self.result is not None and self.result.summary.completed


def _cpus() -> list[int | None]:
    if not hasattr(os, "sched_getaffinity"):
        return [None]
    return sorted(os.sched_getaffinity(0)) or [None]


def fly_fleet(
    missions: list[Mission],
    *,
    speed_factor: float | None = None,
    timeout_s: float | None = None,
    vehicle: str = "quadrotor",
    log=None,
) -> list[FleetFlight]:
    """Fly ``missions[i]`` with vehicle i (system id i + 1), all at once; see the module
    docstring. Returns one FleetFlight per vehicle, in order."""
    stop = threading.Event()
    cpus = _cpus()
    flights: list[FleetFlight | None] = [None] * len(missions)

    def cancel_when_stopped(_sim_time_s: float, _reached: int) -> None:
        if stop.is_set():  # called by fly_sitl's watch loop: its finally ends the processes
            raise Stopped("the fleet is stopping")

    def fly(i: int) -> None:
        result, error = None, None
        try:
            result = fly_sitl(
                missions[i],
                speed_factor=speed_factor,
                timeout_s=timeout_s,
                vehicle=vehicle,
                log=log,
                cpu=cpus[i % len(cpus)],
                system_id=i + 1,
                progress=cancel_when_stopped,
            )
        except Stopped:
            error = "stopped"
        except (VehicleError, LinkError, OSError) as exc:
            error = str(exc)
        flights[i] = FleetFlight(i + 1, missions[i], result, error)

    threads = [
        threading.Thread(target=fly, args=(i,), name=f"vehicle {i + 1}", daemon=True)
        for i in range(len(missions))
    ]
    with stop_on_sigterm():
        try:
            for t in threads:
                t.start()
            for t in threads:
                while t.is_alive():
                    t.join(_JOIN_POLL_S)
        finally:  # Ctrl-C / SIGTERM: every flight ends its processes before we go on
            stop.set()
            for t in threads:
                if t.ident is not None:  # started
                    t.join()
    return [f for f in flights if f is not None]
