"""The progress bar: on a terminal it shows sim time, items reached and the real-time factor;
with --json, or when the output is not a terminal, nothing but the result is printed
(issue 12, deliverable 4). The terminal is a pseudo-terminal (stdout and stderr both on it)."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import re
import select
import struct
import subprocess
import sys
import termios
import time

import pytest

from tests.support.common import MISSIONS, REPO

BOX = str(MISSIONS / "box_20m.plan")
HOVER = str(MISSIONS / "takeoff_hover_land.waypoints")
SURVEY = str(MISSIONS / "survey_multi_alt.waypoints")
UAUTOPILOT = [sys.executable, "-m", "uautopilot"]


def _on_a_terminal(argv: list[str], limit_s: float) -> tuple[int, str]:
    """Run ``argv`` with stdout and stderr on a pseudo-terminal; (exit status, all it wrote)."""
    master, slave = pty.openpty()
    # a terminal of 30 x 120 characters (a new pty has 0 columns: nothing fits)
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 120, 0, 0))
    proc = subprocess.Popen(
        argv, stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, cwd=REPO, close_fds=True
    )
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + limit_s
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: the child closed its side
                    break
                if not data:
                    break
                chunks.append(data)
            elif proc.poll() is not None:
                break
        code = proc.wait(max(1.0, deadline - time.monotonic()))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        os.close(master)
    return code, b"".join(chunks).decode(errors="replace")


def test_fly_on_a_terminal_shows_sim_time_items_and_real_time_factor():
    # a flight of ~138 simulated s (the box's 60 s can end within the bar's 2 s delay on a
    # quiet machine: no bar, rightly)
    code, out = _on_a_terminal([*UAUTOPILOT, "fly", SURVEY], 120.0)
    assert code == 0, out
    assert "fly: " in out and "/11 items" in out  # the bar's label and item count
    assert "sim time" in out and "x real time" in out
    # then the bar is wiped and the summary starts on a clean line (the bar drawn inside
    # tqdm's own delay was never wiped: "...3.1x real timemission completed")
    assert re.search(r"\r {20,}\rmission completed", out), out[-600:]


def test_fly_json_on_a_terminal_prints_only_the_json():
    code, out = _on_a_terminal([*UAUTOPILOT, "fly", BOX, "--json"], 120.0)
    assert code == 0, out
    assert "sim time" not in out and "items" not in out.replace('"items_', "")
    assert json.loads(out.strip())["completed"] is True


def test_fly_not_on_a_terminal_prints_no_bar_and_the_same_figures():
    out = subprocess.run(
        [*UAUTOPILOT, "fly", BOX, "--json"], capture_output=True, text=True, timeout=120, cwd=REPO
    )
    assert out.returncode == 0 and out.stderr == ""
    # the flight is the same as before the progress observer was added (the figure of the
    # cascade with the disturbance estimate and the tilt at the current yaw, issue 13)
    assert json.loads(out.stdout)["cross_track_rms_m"] == 0.0009610371071353855


@pytest.mark.slow
def test_sitl_on_a_terminal_shows_the_progress():
    code, out = _on_a_terminal([*UAUTOPILOT, "sitl", HOVER], 120.0)
    assert code == 0, out
    assert "sitl: " in out and "/3 items" in out and "sim time" in out
    assert "mission completed" in out


def _long_tlog(path, seconds: int = 3000) -> str:
    """A quadrotor's HEARTBEAT (1 Hz) and ATTITUDE (50 Hz) for ``seconds``: a replay of several
    seconds."""
    from mavlink_bridge.framing import mavlink
    from mavlink_bridge.tlog import TlogWriter

    mav = mavlink.MAVLink(None, 1, 1)
    t0 = 1_700_000_000_000_000
    with TlogWriter(path) as log:
        for k in range(seconds * 50):
            t_ms = k * 20
            if k % 50 == 0:
                hb = mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 4, 3
                )
                log.write(hb.pack(mav), t0 + t_ms * 1000)
            att = mavlink.MAVLink_attitude_message(t_ms, 0.1, 0.0, 0.0, 0.0, 0.0, 0.0)
            log.write(att.pack(mav), t0 + t_ms * 1000)
    return str(path)


@pytest.mark.slow
def test_dashboard_replay_on_a_terminal_shows_the_log_time(tmp_path):
    tlog = _long_tlog(tmp_path / "long.tlog")
    code, out = _on_a_terminal(
        [*UAUTOPILOT, "dashboard", "--tlog", tlog, "--save", str(tmp_path / "x.rrd")], 300.0
    )
    assert code == 0, out
    assert "replay, log time" in out and "x real time" in out
    assert "2999.98 s of vehicle time" in out  # the whole log was replayed


@pytest.mark.slow
def test_fly_f16_on_a_terminal_shows_the_progress():
    mission = str(MISSIONS / "f16_edwards_box.plan")
    code, out = _on_a_terminal([*UAUTOPILOT, "fly", "--vehicle", "f16", mission], 300.0)
    assert code == 0, out
    assert "fly: " in out and "/5 items" in out and "sim time" in out
    assert "mission completed" in out


def test_no_bar_for_what_ends_within_the_delay_and_the_interrupt_line(monkeypatch):
    import io

    from uautopilot.cli import progress

    quick = io.StringIO()
    p = progress.Progress("fly", 8, show=True, stream=quick)
    p.update(1.0, 1)
    p.update(2.0, 2)
    p.close()
    assert quick.getvalue() == ""  # ended before DELAY_S (2 s): nothing drawn
    assert p.interrupted() == "interrupted at sim time 2.0 s, 2 of 8 items reached"

    monkeypatch.setattr(progress, "DELAY_S", 0.0)
    drawn = io.StringIO()
    p = progress.Progress("replay", None, show=True, clock="log", stream=drawn)
    p.update(12.34)
    p.close()
    assert "replay, log time 12.3 s" in drawn.getvalue()
    assert p.interrupted() == "interrupted at log time 12.3 s"
