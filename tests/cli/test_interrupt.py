"""Ctrl-C stops every command cleanly: exit status 130, one line saying where it stopped, no
traceback from any process (issue 12, deliverable 4).

A terminal's Ctrl-C sends SIGINT to the whole foreground process group; here each command
runs in a process group of its own (a new session) and the test sends SIGINT to that group,
as the terminal would. SIGINT's default handler is restored in the child (a test runner may
have it ignored, which children inherit). Every process is ended at the end of each test.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest

from tests.support.common import REPO
from tests.support.sitl_processes import free_udp_port
from uautopilot.cli.sitl import free_port

UAUTOPILOT = [sys.executable, "-m", "uautopilot"]
NO_TRACE = ("Traceback", "KeyboardInterrupt", "Stopped", "race condition")


def _long_hover(tmp_path) -> str:
    """Takeoff, hold 600 s, land: still flying whenever the test interrupts it."""
    path = tmp_path / "hover.waypoints"
    path.write_text(
        "QGC WPL 110\n"
        "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1\n"
        "1\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t5.0\t1\n"
        "2\t0\t3\t19\t600.0\t0\t0\t0\t47.397742\t8.545594\t5.0\t1\n"
        "3\t0\t3\t21\t0\t0\t0\tnan\t47.397742\t8.545594\t0.0\t1\n"
    )
    return str(path)


def _default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _start(argv, out, err, **kwargs) -> subprocess.Popen:
    return subprocess.Popen(
        argv,
        stdout=out,
        stderr=err,
        stdin=subprocess.DEVNULL,
        cwd=REPO,
        preexec_fn=_default_sigint,
        **kwargs,
    )


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    return True


def _end_group(pgid: int) -> None:
    if _group_alive(pgid):
        os.killpg(pgid, signal.SIGKILL)


def _wait_for(path, text: str, limit_s: float) -> None:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if text in path.read_text():
            return
        time.sleep(0.05)
    raise AssertionError(f"{text!r} not seen within {limit_s} s: {path.read_text()[-2000:]}")


def _start_sitl(tmp_path, *options) -> tuple[subprocess.Popen, object, object]:
    """``uautopilot sitl`` flying the long hover in a session of its own (its children in
    its process group), with (proc, stdout path, stderr path)."""
    out_path, err_path = tmp_path / "out", tmp_path / "err"
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = _start(
            [*UAUTOPILOT, "sitl", _long_hover(tmp_path), *options],
            out,
            err,
            start_new_session=True,
        )
    return proc, out_path, err_path


def _left_in_group(pgid: int, limit_s: float) -> list[str]:
    """The processes still in group ``pgid`` after waiting up to ``limit_s`` for it to clear
    (ps lines; empty: gone)."""
    deadline = time.monotonic() + limit_s
    while _group_alive(pgid) and time.monotonic() < deadline:
        time.sleep(0.1)
    if not _group_alive(pgid):
        return []
    ps = subprocess.run(
        ["ps", "-eo", "pgid=,pid=,stat=,etime=,args="], capture_output=True, text=True
    ).stdout.splitlines()
    return [line for line in ps if line.split()[0] == str(pgid)] or [f"group {pgid} alive"]


@pytest.mark.slow
def test_sitl_ctrl_c_stops_both_processes_with_one_line_and_130(tmp_path):
    proc, out_path, err_path = _start_sitl(tmp_path)
    try:
        # the flight is under way once both children have started and flown a few seconds
        time.sleep(8.0)
        assert proc.poll() is None, err_path.read_text()
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        code = proc.wait(30)
        took = time.monotonic() - t0
        time.sleep(0.5)
        assert not _group_alive(proc.pid)  # neither child is left running
    finally:
        _end_group(proc.pid)
    err = err_path.read_text()
    assert code == 130, err
    assert took < 15.0
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert re.match(r"uautopilot sitl: interrupted at sim time \d+\.\d s, \d+ of 3 items", lines[0])
    assert out_path.read_text() == ""  # no summary of a flight that did not end


@pytest.mark.slow
def test_sitl_ctrl_c_verbose_children_say_nothing_of_tracebacks(tmp_path):
    proc, _, err_path = _start_sitl(tmp_path, "--verbose")
    try:
        _wait_for(err_path, "autopilot connected", 60.0)
        time.sleep(2.0)
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(30)
    finally:
        _end_group(proc.pid)
    err = err_path.read_text()
    assert code == 130, err
    assert not any(t in err for t in NO_TRACE), err
    assert err.strip().splitlines()[-1].startswith("uautopilot sitl: interrupted at sim time")
    for wall, factor in re.findall(r"in ([\d.]+) s wall: ([\d.]+)x real time", err):
        assert float(wall) > 0.1 and float(factor) < 1000.0, err


def test_fly_ctrl_c_prints_where_it_stopped_and_exits_130(tmp_path):
    out_path, err_path = tmp_path / "out", tmp_path / "err"
    with open(out_path, "w") as out, open(err_path, "w") as err:
        proc = _start([*UAUTOPILOT, "fly", _long_hover(tmp_path)], out, err, start_new_session=True)
    try:
        time.sleep(6.0)  # imports (~1 s, more under load), then flying (~60 s)
        assert proc.poll() is None, err_path.read_text()
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(20)
    finally:
        _end_group(proc.pid)
    err = err_path.read_text()
    assert code == 130, err
    assert re.fullmatch(
        r"uautopilot fly: interrupted at sim time (\d+\.\d) s, \d+ of 3 items reached\n", err
    ), err
    assert float(re.search(r"sim time (\S+) s", err)[1]) > 1.0  # it was flying
    assert out_path.read_text() == ""


@pytest.mark.slow
def test_sim_and_run_by_hand_ctrl_c_then_sigterm_no_traceback(tmp_path):
    # as `uautopilot sitl` used to end them: the terminal's SIGINT to the whole group, then a
    # SIGTERM from the parent straight after; the simulator printed "_Stopped" and
    # "KeyboardInterrupt" tracebacks and "in 0.000 s wall: 4604000000.0x real time"
    sim_port, gcs_port = free_port(), free_udp_port()
    files = {n: open(tmp_path / n, "w") for n in ("sim.out", "sim.err", "ap.out", "ap.err")}
    try:
        sim = _start(
            [*UAUTOPILOT, "sim", f"--port={sim_port}", "--accept-timeout=30"],
            files["sim.out"],
            files["sim.err"],
            start_new_session=True,
        )
        ap = _start(
            [
                *UAUTOPILOT,
                "run",
                f"--sim=tcp:127.0.0.1:{sim_port}",
                f"--gcs=udpout:127.0.0.1:{gcs_port}",
            ],
            files["ap.out"],
            files["ap.err"],
            start_new_session=True,
        )
        _wait_for(tmp_path / "sim.out", "autopilot connected", 60.0)
        time.sleep(1.0)
        for p in (sim, ap):  # the terminal's SIGINT reaches both
            p.send_signal(signal.SIGINT)
        for p in (ap, sim):  # and sitl's SIGTERM follows
            p.terminate()
        codes = [p.wait(20) for p in (sim, ap)]
    finally:
        for p in (sim, ap):
            _end_group(p.pid)
        for f in files.values():
            f.close()
    text = {n: (tmp_path / n).read_text() for n in files}
    for name, t in text.items():
        assert not any(x in t for x in NO_TRACE), f"{name}: {t}"
    # the first signal a process takes decides its status and later ones are ignored; the two
    # arrive within microseconds, and under a loaded CI the simulator has been seen to take the
    # SIGTERM first (exit 0, "asked to stop"), so either is right, each with its own words
    # (a second signal during the interpreter's teardown once met the default action, -15:
    # tests/cli/test_stopping.py holds that fixed)
    sim_code, ap_code = codes
    assert sim_code in (130, 0) and ap_code in (130, 0), (codes, text)
    for code, err, name in ((sim_code, text["sim.err"], "sim"), (ap_code, text["ap.err"], "run")):
        if code == 130:
            assert f"uautopilot {name}: interrupted" in err, (name, err)
        else:
            assert f"uautopilot {name}: interrupted" not in err, (name, err)
    for wall, factor in re.findall(r"in ([\d.]+) s wall: ([\d.]+)x real time", text["sim.out"]):
        assert float(wall) > 0.1 and float(factor) < 1000.0, text["sim.out"]


@pytest.mark.slow
def test_sitl_without_a_mission_ctrl_c_ends_both_with_one_line_and_130(tmp_path):
    sim_port, gcs_port = free_port(), free_udp_port()
    code = (
        "import sys; from uautopilot.cli.sitl import serve; "
        f"sys.exit(serve(sim_port={sim_port}, gcs_urls=('udpout:127.0.0.1:{gcs_port}',)))"
    )
    err_path = tmp_path / "err"
    with open(tmp_path / "out", "w") as out, open(err_path, "w") as err:
        proc = _start([sys.executable, "-c", code], out, err, start_new_session=True)
    try:
        _wait_for(err_path, "autopilot connected", 60.0)  # the children's output, on stderr
        time.sleep(1.0)
        os.killpg(proc.pid, signal.SIGINT)
        status = proc.wait(30)
        time.sleep(0.5)
        assert not _group_alive(proc.pid)
    finally:
        _end_group(proc.pid)
    text = err_path.read_text()
    assert status == 130, text
    assert not any(t in text for t in NO_TRACE), text
    assert re.search(r"uautopilot sitl: interrupted \(Ctrl-C\) after \d+ s", text.splitlines()[-1])


@pytest.mark.slow
def test_sitl_fleet_ctrl_c_stops_every_vehicle_with_one_line_and_130(tmp_path):
    proc, out_path, err_path = _start_sitl(tmp_path, "--vehicles", "2")
    try:
        time.sleep(8.0)  # both vehicles' processes started and flying
        assert proc.poll() is None, err_path.read_text()
        os.killpg(proc.pid, signal.SIGINT)
        t0 = time.monotonic()
        code = proc.wait(30)
        took = time.monotonic() - t0
        # no simulator or autopilot is left running (each vehicle's processes were ended
        # and reaped before `sitl` exits; the kernel may take a moment to clear the group)
        left = _left_in_group(proc.pid, 5.0)
        assert not left, left
    finally:
        _end_group(proc.pid)
    err = err_path.read_text()
    assert code == 130, err
    assert took < 15.0
    assert err.strip().splitlines() == [
        "uautopilot sitl: interrupted (Ctrl-C); every vehicle stopped"
    ], err
    assert out_path.read_text().strip().splitlines() == [
        "uautopilot sitl: 2 vehicles, system ids 1..2, flying at once"
    ]


@pytest.mark.slow
def test_sitl_killed_outright_takes_both_children_with_it(tmp_path):
    # SIGKILL cannot be handled: the children must learn of it from the kernel (a test's
    # subprocess timeout killed `sitl` this way and left the simulator and autopilot flying)
    proc, _, err_path = _start_sitl(tmp_path)
    try:
        time.sleep(8.0)  # both children started and flying
        assert proc.poll() is None, err_path.read_text()
        proc.kill()  # the parent only, not its group
        proc.wait(10)
        left = _left_in_group(proc.pid, 15.0)
        assert not left, f"a child of the killed sitl is still running: {left}"
    finally:
        _end_group(proc.pid)
