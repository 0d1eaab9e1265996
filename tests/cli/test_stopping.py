"""The stop-signal rule of `uautopilot sim` / `run` (mavlink_bridge/stopping.py): the first
stop signal stops, later ones change nothing, up to the very end of the process.

A second SIGTERM arriving during the interpreter's teardown, after the process had printed its
stop line, used to kill it with -15 (fresh-clone CI runs): teardown resets Python handlers to
SIG_DFL. The child below sends itself that late signal from a finaliser that runs during the
teardown, deterministically.
"""

from __future__ import annotations

import signal
import subprocess
import sys

CHILD = """
import os, signal, sys
from mavlink_bridge.stopping import Stopped, ignore_from_now, stop_on_first_signal

class Late:  # collected during the interpreter's teardown
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        os.write(1, b"alive after the late signals\\n")

stop_on_first_signal()
try:
    os.kill(os.getpid(), signal.SIGTERM)
    signal.pause()
except Stopped:
    print("stopped by the first signal", flush=True)
os.kill(os.getpid(), signal.SIGINT)  # a second one while cleaning up: ignored
print("cleanup done", flush=True)
if sys.argv[1] == "ignore_from_now":
    ignore_from_now()
late = Late()
sys.exit(7)
"""


def _run(mode: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", CHILD, mode], capture_output=True, text=True, timeout=60
    )


def test_a_late_signal_after_ignore_from_now_changes_nothing():
    r = _run("ignore_from_now")
    assert r.returncode == 7, (r.returncode, r.stdout, r.stderr)
    assert r.stdout.splitlines() == [
        "stopped by the first signal",
        "cleanup done",
        "alive after the late signals",
    ]
    assert r.stderr == ""


def test_without_it_the_teardown_meets_the_default_action():
    # why ignore_from_now exists: the Python handler alone does not outlive the teardown
    r = _run("handler only")
    assert r.returncode == -signal.SIGTERM, (r.returncode, r.stdout, r.stderr)
    assert "alive after the late signals" not in r.stdout
