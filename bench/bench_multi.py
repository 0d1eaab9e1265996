"""Many vehicles at once: ``uautopilot sitl --vehicles N`` for N = 1, 2, 4, 8, paced at 1x, 5x
and as fast as lockstep goes (``--speed-factor 1000``: no vehicle reaches it).

Each configuration runs, once every simulator has its autopilot, for ``--seconds`` of wall
time with the vehicles idle on the ground
(no ground station: the loop's own cost), then gets SIGTERM; every simulator prints its closing
line ("simulated S s (K steps) in W s wall"), from which the benchmark takes each vehicle's
real-time factor and the aggregate control steps/s. Prints a table and the largest N whose
slowest vehicle held real time (>= 0.98x) when paced at 1x.

Run: .venv/bin/python bench/bench_multi.py [--seconds 15] [--counts 1,2,4,8]
"""

from __future__ import annotations

import argparse
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_LINE = re.compile(r"simulated ([0-9.]+) s \((\d+) steps\) in ([0-9.]+) s wall")
UAUTOPILOT = (sys.executable, "-m", "uautopilot")
PACES = (("1x", 1.0), ("5x", 5.0), ("max", 1000.0))


def run(n: int, speed: float, seconds: float) -> list[tuple[float, int, float]]:
    """(sim s, steps, wall s) of each of the ``n`` simulators."""
    with tempfile.NamedTemporaryFile("w+") as out:
        proc = subprocess.Popen(
            [*UAUTOPILOT, "sitl", f"--vehicles={n}", f"--speed-factor={speed}", "--verbose"],
            cwd=REPO,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
        deadline = time.monotonic() + 180.0  # 2N processes importing on a small machine
        while time.monotonic() < deadline and proc.poll() is None:
            out.flush()
            with open(out.name) as f:
                if f.read().count("autopilot connected") >= n:
                    break
            time.sleep(0.5)
        time.sleep(seconds)  # every vehicle flying its lockstep loop
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        out.seek(0)
        text = out.read()
    found = [(float(s), int(k), float(w)) for s, k, w in _LINE.findall(text)]
    if len(found) != n:
        raise SystemExit(f"N={n} at {speed}x: {len(found)} closing lines of {n}:\n{text[-2000:]}")
    return found


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--seconds", type=float, default=15.0)
    p.add_argument("--counts", default="1,2,4,8")
    args = p.parse_args()
    counts = [int(c) for c in args.counts.split(",")]
    print(f"{'N':>3} {'pace':>5} {'aggregate steps/s':>18} {'per-vehicle x real time':>30}")
    held = 0
    for n in counts:
        for name, speed in PACES:
            rows = run(n, speed, args.seconds)
            total = sum(k / w for _, k, w in rows)
            factors = sorted(s / w for s, _, w in rows)
            spread = f"{factors[0]:.2f} .. {factors[-1]:.2f}"
            print(f"{n:>3} {name:>5} {total:>18,.0f} {spread:>30}", flush=True)
            if name == "1x" and factors[0] >= 0.98:
                held = max(held, n)
    print(f"largest N held at real time (slowest vehicle >= 0.98x): {held}")


if __name__ == "__main__":
    main()
