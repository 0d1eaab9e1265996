"""`uautopilot sitl` runs the two lockstep processes on one CPU (they take turns anyway)."""

from __future__ import annotations

import os
import time

from uautopilot.cli import sitl


def test_lockstep_cpu_is_one_this_process_may_use():
    assert sitl.lockstep_cpu() in os.sched_getaffinity(0)


def test_a_process_started_on_a_cpu_runs_there_only():
    cpu = sitl.lockstep_cpu()
    stmt = "import time; time.sleep(0.6)"  # timeit.main(argv) runs it once
    proc = sitl._python_main("timeit", ["-n", "1", "-r", "1", stmt], cpu)
    try:
        deadline = time.monotonic() + 5.0
        seen = set()
        while proc.poll() is None and time.monotonic() < deadline:
            seen = os.sched_getaffinity(proc.pid)
            if seen == {cpu}:
                break
            time.sleep(0.02)
        assert seen == {cpu}
        proc.communicate(timeout=10)  # its output comes through pipes
        assert proc.returncode == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    free = sitl._python_main("timeit", ["-n", "1", "-r", "1", "pass"])
    free.communicate(timeout=10)
    assert free.returncode == 0  # without a cpu: the OS's choice, as before
