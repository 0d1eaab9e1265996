"""Soak benchmark: the memory of the simulator and the autopilot over one simulated hour.

``uautopilot sim --duration 3600`` (as fast as lockstep goes) and ``uautopilot run`` as
processes, a ground station (``mavlink_bridge.gcs_client.GroundStation``) listening to the
stream and sending its heartbeat, the vehicle on the ground at home (idle: the run measures
what the loop itself keeps). Samples both processes' RSS every 20 s of wall time with the
vehicle's clock (time_boot_ms); prints the samples, and the growth of each from the first
sample after 60 simulated seconds to the last one (target <= 10 MB each over the hour).

Before: the simulator kept every state it sent (~120 kB per simulated second: ~420 MB an
hour); it now keeps only the last one unless ``--record`` is given.

Run: .venv/bin/python bench/bench_soak.py [--sim-seconds 3600]
"""

from __future__ import annotations

import argparse
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from mavlink_bridge.gcs_client import GroundStation, VehicleError  # noqa: E402
from uautopilot.cli.sitl import free_port  # noqa: E402

TARGET_MB = 10.0


def rss_kb(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return 0


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--sim-seconds", type=float, default=3600.0)
    args = p.parse_args(argv)
    logs = Path(tempfile.mkdtemp(prefix="soak_"))
    sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
    py = [sys.executable, "-m", "uautopilot"]
    with open(logs / "sim.err", "w") as sim_err, open(logs / "ap.err", "w") as ap_err:
        sim = subprocess.Popen(
            [*py, "sim", f"--port={sim_port}", f"--duration={args.sim_seconds}"],
            cwd=REPO,
            stdout=sim_err,
            stderr=subprocess.STDOUT,
        )
        ap = subprocess.Popen(
            [*py, "run", f"--sim=tcp:127.0.0.1:{sim_port}", f"--gcs=udpout:127.0.0.1:{gcs_port}"],
            cwd=REPO,
            stdout=ap_err,
            stderr=subprocess.STDOUT,
        )
        gs = GroundStation(f"udpin:127.0.0.1:{gcs_port}", timeout_s=5.0)
        samples: list[tuple[float, float, int, int]] = []
        t0 = time.monotonic()
        try:
            while sim.poll() is None and ap.poll() is None:
                try:
                    gs.wait_heartbeat(2.0)  # sends ours, reads the stream
                except VehicleError:
                    continue
                now = time.monotonic()
                if not samples or now - samples[-1][0] >= 20.0:
                    sim_s = gs.progress.time_boot_ms / 1000.0
                    samples.append((now, sim_s, rss_kb(sim.pid), rss_kb(ap.pid)))
                    print(
                        f"wall {now - t0:6.0f} s  sim {sim_s:7.0f} s  "
                        f"simulator {samples[-1][2] / 1024:6.1f} MB  "
                        f"autopilot {samples[-1][3] / 1024:6.1f} MB",
                        flush=True,
                    )
        finally:
            gs.close()
            for proc in (ap, sim):
                if proc.poll() is None:
                    proc.terminate()
                try:
                    proc.wait(10)
                except subprocess.TimeoutExpired:
                    proc.kill()
    warm = next((s for s in samples if s[1] >= 60.0), samples[0] if samples else None)
    if warm is None or len(samples) < 2:
        print(f"too few samples; see {logs}")
        return 1
    last = samples[-1]
    sim_growth = (last[2] - warm[2]) / 1024
    ap_growth = (last[3] - warm[3]) / 1024
    span = last[1] - warm[1]
    print(f"simulator output: {(logs / 'sim.err').read_text().strip().splitlines()[-1:]}")
    print(
        f"over {span:.0f} simulated s ({last[0] - warm[0]:.0f} s wall): simulator RSS "
        f"{sim_growth:+.1f} MB, autopilot RSS {ap_growth:+.1f} MB (target <= {TARGET_MB} MB each)"
    )
    ok = span >= 0.9 * (args.sim_seconds - 60.0) and max(sim_growth, ap_growth) <= TARGET_MB
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
