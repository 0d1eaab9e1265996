"""The stop-signal rule of `uautopilot sim` / `run` (mavlink_bridge/stopping.py): the first
stop signal stops, later ones change nothing, up to the very end of the process, and nothing
of it leaks into the processes started afterwards.

A second SIGTERM arriving during the interpreter's teardown, after the process had printed its
stop line, used to kill it with -15 (fresh-clone CI runs): teardown resets Python handlers to
SIG_DFL. The children below send themselves that late signal from a finaliser that runs during
the teardown, deterministically.
"""

from __future__ import annotations

import signal
import subprocess
import sys

LATE = """
import os, signal, sys

class Late:  # collected during the interpreter's teardown
    def __del__(self):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        os.write(1, b"alive after the late signals\\n")
"""

CHILD = (
    LATE
    + """
import subprocess, time
from mavlink_bridge.stopping import Stopped, ignore_from_now, stop_on_first_signal

stop_on_first_signal()
try:
    os.kill(os.getpid(), signal.SIGTERM)
    time.sleep(20)
    print("SIGTERM did not stop: is it ignored where the tests run?", flush=True)
except Stopped:
    print("stopped by the first signal", flush=True)
os.kill(os.getpid(), signal.SIGINT)  # a second one while cleaning up: ignored
print("cleanup done", flush=True)
ignore_from_now()
os.kill(os.getpid(), signal.SIGTERM)  # after main's end, before the exit: ignored
grandchild = "import signal; print(signal.getsignal(signal.SIGTERM).name)"
print("a child started now:", subprocess.run([sys.executable, "-c", grandchild],
      capture_output=True, text=True, timeout=30).stdout.strip(), flush=True)
late = Late()
sys.exit(7)
"""
)

# the same late signals, with a plain Python handler and nothing else
PLAIN = (
    LATE
    + """
signal.signal(signal.SIGTERM, lambda signum, frame: None)
late = Late()
sys.exit(7)
"""
)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


def test_a_late_signal_changes_nothing_and_children_start_with_the_default_action():
    r = _run(CHILD)
    assert r.returncode == 7, (r.returncode, r.stdout, r.stderr)
    assert r.stdout.splitlines() == [
        "stopped by the first signal",
        "cleanup done",
        "a child started now: SIG_DFL",  # not SIG_IGN: it would be deaf to SIGTERM
        "alive after the late signals",
    ]
    assert r.stderr == ""


def test_a_plain_python_handler_does_not_outlive_the_teardown():
    # why the exit hook exists: the teardown gives a late SIGTERM the default action
    r = _run(PLAIN)
    assert r.returncode == -signal.SIGTERM, (r.returncode, r.stdout, r.stderr)
    assert "alive after the late signals" not in r.stdout
