"""Helpers for the tests that run the simulator and the autopilot as real processes.

Each process is started as users start it (``python -m uautopilot sim`` / ``run``) on free
127.0.0.1 ports, with its output in a file of the test's tmp_path; ``Processes`` ends every
process it started (SIGTERM, then SIGKILL after a bounded wait). ``InProcessAutopilot`` runs
the simulator as a process and ``AutopilotRuntime.run`` in a thread of the test process, so
a test can look at the runtime's pieces (armed, mode, mission, parameters) while it flies.
"""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from tests.support.common import HOME, HOME_ARG, REPO
from uautopilot.cli.sitl import free_port


def free_udp_port() -> int:
    return free_port(socket.SOCK_DGRAM)


class Processes:
    """Subprocesses of one test; ``stop_all`` ends those still running (use as a context)."""

    def __init__(self, tmp: Path):
        self.tmp = Path(tmp)
        self.procs: dict[str, subprocess.Popen] = {}
        self._files: list = []

    def start(
        self, name: str, argv: list[str], *, stdin=subprocess.DEVNULL, env=None
    ) -> subprocess.Popen:
        out = open(self.tmp / f"{name}.out", "w")  # closed in stop_all
        err = open(self.tmp / f"{name}.err", "w")
        self._files += [out, err]
        proc = subprocess.Popen(argv, stdout=out, stderr=err, stdin=stdin, cwd=REPO, env=env)
        self.procs[name] = proc
        return proc

    def start_sim(
        self, port: int, *, speed_factor: float | None = 1.0, timeout_s: float | None = None
    ) -> subprocess.Popen:
        argv = [sys.executable, "-m", "uautopilot", "sim", "--port", str(port)]
        argv += [f"--home={HOME_ARG}", "--accept-timeout", "30"]
        if speed_factor is not None:
            argv += ["--speed-factor", str(speed_factor)]
        if timeout_s is not None:
            argv += ["--timeout", str(timeout_s)]
        return self.start("sim", argv)

    def start_autopilot(
        self,
        sim_port: int,
        gcs_port: int,
        *,
        timeout_s: float | None = None,
        gcs_url: str | None = None,
        extra: tuple[str, ...] = (),
    ) -> subprocess.Popen:
        """``gcs_url``: instead of udpout to ``gcs_port``; ``extra``: more arguments."""
        argv = [sys.executable, "-m", "uautopilot", "run", "--sim", f"tcp:127.0.0.1:{sim_port}"]
        gcs = gcs_url or f"udpout:127.0.0.1:{gcs_port}"
        argv += [f"--gcs={gcs}", f"--home={HOME_ARG}", *extra]
        if timeout_s is not None:
            argv += ["--timeout", str(timeout_s)]
        return self.start("autopilot", argv)

    def output(self, name: str) -> str:
        """What the process wrote so far (stdout then stderr)."""
        for f in self._files:
            f.flush()
        return (self.tmp / f"{name}.out").read_text() + (self.tmp / f"{name}.err").read_text()

    def stderr(self, name: str) -> str:
        for f in self._files:
            f.flush()
        return (self.tmp / f"{name}.err").read_text()

    def check_running(self) -> None:
        for name, proc in self.procs.items():
            code = proc.poll()
            assert code is None, f"{name} exited with {code}: {self.output(name)[-2000:]}"

    def stop_all(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGCONT)  # a test may have stopped it
                proc.terminate()
        for proc in self.procs.values():
            try:
                proc.wait(10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5.0)
        for f in self._files:
            f.close()
        self._files = []

    def __enter__(self) -> Processes:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.stop_all()


def wait_exit(procs: Processes, name: str, limit_s: float) -> tuple[float | None, float | None]:
    """(seconds until process ``name`` wrote more to stderr, seconds until it exited), both
    from now, polled every 2 ms for at most ``limit_s``; None for what did not happen."""
    t0 = time.monotonic()
    said_at, exited_at = wait_exit_at(procs, name, limit_s)
    return (
        None if said_at is None else said_at - t0,
        None if exited_at is None else exited_at - t0,
    )


def wait_exit_at(procs: Processes, name: str, limit_s: float) -> tuple[float | None, float | None]:
    """As ``wait_exit``, as ``time.monotonic()`` instants: each is observed up to 2 ms after
    it happened, never before."""
    proc = procs.procs[name]
    err = procs.tmp / f"{name}.err"
    before = err.stat().st_size
    t0 = time.monotonic()
    said = None
    while time.monotonic() - t0 < limit_s:
        if said is None and err.stat().st_size > before:
            said = time.monotonic()
        if proc.poll() is not None:
            now = time.monotonic()
            return (said if said is not None else now), now
        time.sleep(0.002)
    return said, None


class InProcessAutopilot:
    """The simulator as a process (paced at ``speed_factor``), the autopilot runtime in a
    thread of this process, streaming to the ground station at udp 127.0.0.1:``gcs_port``.

    ``stop`` ends the simulator, which ends the runtime's loop (the simulator link closes),
    joins the thread and closes the runtime.
    """

    def __init__(
        self,
        tmp: Path,
        gcs_port: int,
        *,
        loss: float = 0.0,
        loss_seed: int = 0,
        speed_factor: float | None = 1.0,
        gcs_url: str | None = None,
        authority=None,
    ):
        """``gcs_url``: the ground-station link instead of udpout to ``gcs_port``;
        ``authority``: an ``AuthorityConfig`` instead of the default."""
        from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig

        self.procs = Processes(tmp)
        sim_port = free_port()
        self.procs.start_sim(sim_port, speed_factor=speed_factor)
        extra = {} if authority is None else {"authority": authority}
        config = RuntimeConfig(
            sim_url=f"tcp:127.0.0.1:{sim_port}",
            gcs_urls=(gcs_url or f"udpout:127.0.0.1:{gcs_port}",),
            home=HOME,
            gcs_loss=loss,
            gcs_loss_seed=loss_seed,
            **extra,
        )
        try:
            self.runtime = AutopilotRuntime(config)
        except BaseException:
            self.procs.stop_all()
            raise
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, name="autopilot", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            self.runtime.run()
        except BaseException as exc:  # reported by the test through ``error``
            self.error = exc

    @property
    def gcs_link(self):
        return self.runtime.endpoint.links[0]

    def wait_steps(self, n: int, limit_s: float = 30.0) -> None:
        """Until the runtime has flown ``n`` control steps (it is connected and looping)."""
        deadline = time.monotonic() + limit_s
        while self.runtime.steps < n:
            assert self.thread.is_alive(), f"the runtime stopped: {self.error!r}"
            assert time.monotonic() < deadline, f"the runtime did not reach step {n}"
            time.sleep(0.01)

    def stop(self) -> BaseException | None:
        """End the simulator and the runtime; return what ended the runtime's loop."""
        self.procs.stop_all()
        self.thread.join(10.0)
        alive = self.thread.is_alive()
        self.runtime.close()
        assert not alive, "the runtime thread did not end after the simulator stopped"
        return self.error

    def __enter__(self) -> InProcessAutopilot:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.stop()


@contextmanager
def autopilot_and_station(tmp: Path) -> Iterator[tuple]:
    """An ``InProcessAutopilot`` running as fast as lockstep goes and a pymavlink
    ``GroundStation`` on its link that has heard a heartbeat: ``(runtime, station)``."""
    from mavlink_bridge.gcs_client import GroundStation

    port = free_udp_port()
    with InProcessAutopilot(tmp, port, speed_factor=None) as ap:
        ap.wait_steps(10)
        gs = GroundStation(f"udpin:127.0.0.1:{port}", timeout_s=5.0)
        try:
            gs.wait_heartbeat(10.0)
            yield ap.runtime, gs
        finally:
            gs.close()
