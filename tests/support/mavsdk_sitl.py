"""MAVSDK-Python 4 (its native C++ core) as the ground station of our SITL, for tests/peers.

``sitl_processes`` runs the simulator and the autopilot as two processes on free ports of
127.0.0.1, paced at a speed factor so that MAVSDK's wall-clock machinery (its 0.5 s command
retries, 2.5 s mission-protocol timeouts, 20 Hz offboard stream, 3 s link timeout) meets a
vehicle that answers on its own wall clock; the autopilot streams to the UDP port MAVSDK
listens on (``udpin://127.0.0.1:P``) and answers it there, as PX4 SITL does on 14540.
``connected`` yields the MAVSDK plugins once the vehicle is armable.
"""

from __future__ import annotations

import asyncio
import math
import socket
import time
from collections.abc import Awaitable, Callable, Iterator, Sequence
from contextlib import asynccontextmanager, contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from mavsdk import LogLevel, log_subscribe
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission import MissionAsync
from mavsdk.asyncio.plugins.offboard import OffboardAsync
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import LandedState, TelemetryAsync

from tests.support.common import home_arg
from uautopilot.cli.sitl import _Processes, free_port
from uautopilot.mission.model import HomePosition

CONNECT_S = 30.0  # wall: processes up, MAVSDK has found the autopilot and its health is OK


def _mavsdk_log(level: LogLevel, message: str, file: str | None, line: int) -> bool:
    # MAVSDK prints its debug chatter to stdout; keep warnings and errors (pytest shows them
    # with a failure) and drop the rest.
    if level >= LogLevel.WARN:
        print(f"mavsdk {level.name}: {message}", flush=True)
    return True


log_subscribe(_mavsdk_log)


@dataclass
class Sitl:
    """Simulator + autopilot processes; the UDP port MAVSDK must listen on."""

    procs: _Processes
    gcs_port: int
    log_path: Path

    @property
    def url(self) -> str:
        return f"udpin://127.0.0.1:{self.gcs_port}"

    def log_tail(self, n: int = 30) -> str:
        lines = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(lines[-n:])


@contextmanager
def sitl_processes(
    tmp_path: Path, home: HomePosition, speed: float, *, vehicle: str | None = None
) -> Iterator[Sitl]:
    """Both processes (``--vehicle`` if given) at ``speed`` x real time, their output in
    ``tmp_path/processes.log``; both ended on exit."""
    sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
    sim_args = [f"--port={sim_port}", f"--home={home_arg(home)}", f"--speed-factor={speed}"]
    sim_args += ["--accept-timeout", str(CONNECT_S)]
    ap_args = ["--sim", f"tcp:127.0.0.1:{sim_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}"]
    ap_args += [f"--home={home_arg(home)}"]  # =: a negative latitude is not an option
    if vehicle is not None:
        sim_args += ["--vehicle", vehicle]
        ap_args += ["--vehicle", vehicle]
    log_path = tmp_path / "processes.log"
    with open(log_path, "w") as log:
        procs = _Processes(sim_args, ap_args, log)
        try:
            yield Sitl(procs, gcs_port, log_path)
        finally:
            procs.stop()


@dataclass
class Vehicle:
    """The MAVSDK plugins on the discovered autopilot, and what it said (STATUSTEXT)."""

    sitl: Sitl
    system: object
    telemetry: TelemetryAsync
    action: ActionAsync
    mission: MissionAsync
    offboard: OffboardAsync
    param: ParamAsync
    texts: list[str] = field(default_factory=list)

    def context(self) -> str:
        return f"vehicle said: {self.texts[-6:]}\nprocesses' output (tail):\n{self.sitl.log_tail()}"

    async def wait_for(
        self, what: str, check: Callable[[], Awaitable[bool]], timeout_s: float
    ) -> float:
        """Poll ``check`` every 50 ms until true; return the wall seconds it took."""
        t0 = time.monotonic()
        while not await check():
            self.sitl.procs.check()
            if time.monotonic() - t0 > timeout_s:
                raise AssertionError(
                    f"timed out after {timeout_s} s waiting for {what}\n{self.context()}"
                )
            await asyncio.sleep(0.05)
        return time.monotonic() - t0

    async def sim_sleep(self, seconds: float, timeout_s: float = 60.0) -> None:
        """Until ``seconds`` of the vehicle's clock (sim time) have passed: a wall-clock sleep
        of seconds / speed factor is less sim time when the lockstep falls behind its pace (a
        loaded machine)."""
        t0 = await sim_time(self.telemetry)

        async def passed() -> bool:
            return await sim_time(self.telemetry) >= t0 + seconds

        await self.wait_for(f"{seconds} s of sim time", passed, timeout_s)

    async def ned(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        pv = await self.telemetry.position_velocity_ned()
        p, v = pv.position, pv.velocity
        return (p.north_m, p.east_m, p.down_m), (v.north_m_s, v.east_m_s, v.down_m_s)

    async def landed_and_disarmed(self) -> bool:
        return (
            not await self.telemetry.armed()
            and await self.telemetry.landed_state() == LandedState.ON_GROUND
            and not await self.telemetry.in_air()
        )


@asynccontextmanager
async def connected(sitl: Sitl):
    """MAVSDK as a ground station on ``sitl.url``; yields the Vehicle once it is armable."""
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        t0 = time.monotonic()
        await mavsdk.add_any_connection(sitl.url)
        system = await mavsdk.first_autopilot(timeout_s=CONNECT_S)
        if system is None:
            sitl.procs.check()
            raise AssertionError(f"MAVSDK found no autopilot in {CONNECT_S} s:\n{sitl.log_tail()}")
        v = Vehicle(
            sitl,
            system,
            TelemetryAsync(system),
            ActionAsync(system),
            MissionAsync(system),
            OffboardAsync(system),
            ParamAsync(system),
        )

        async def collect_texts():
            async for text in v.telemetry.subscribe_status_text():
                v.texts.append(text.text)

        texts = asyncio.ensure_future(collect_texts())

        async def armable() -> bool:
            return (await v.telemetry.health()).is_armable

        try:
            await v.wait_for(
                "the health checks to pass", armable, CONNECT_S - (time.monotonic() - t0)
            )
            yield v
        finally:
            texts.cancel()


async def is_(value: Awaitable, want) -> bool:
    """``await value == want``: a ``Vehicle.wait_for`` check on one telemetry value."""
    return await value == want


async def sim_time(tel: TelemetryAsync) -> float:
    """The vehicle's clock, s: ATTITUDE.time_boot_ms (simulation time) as MAVSDK stamps the
    attitude."""
    return (await tel.attitude_euler()).timestamp_us * 1e-6


def closest_approach(
    track: Sequence[Sequence[float]], north_m: float, east_m: float
) -> tuple[float, tuple[float, float, float], float]:
    """The sampled track (north, east, down) as a polyline: (the horizontal distance from
    (north_m, east_m) to it, the point of the track where it is closest, the length of the
    track segment that point lies on).

    The distance to the nearest *sample* overstates a fast vehicle's closest approach by up
    to half the distance it flies between samples; the segment's length says how far apart
    the samples around the closest point were (a polyline is only as good as its sampling).
    """
    if not track:
        raise ValueError("an empty track")
    best = (math.inf, tuple(track[0]), 0.0)
    for i in range(max(1, len(track) - 1)):
        a, b = track[i], track[min(i + 1, len(track) - 1)]
        dn, de = b[0] - a[0], b[1] - a[1]
        length2 = dn * dn + de * de
        s = 0.0 if length2 == 0.0 else ((north_m - a[0]) * dn + (east_m - a[1]) * de) / length2
        s = min(1.0, max(0.0, s))
        p = tuple(a[k] + s * (b[k] - a[k]) for k in range(3))
        d = math.hypot(p[0] - north_m, p[1] - east_m)
        if d < best[0]:
            best = (d, p, math.dist(a, b))
    return best
