"""The SITL summary from the two processes' records ends where the flight ended (the autopilot
disarmed after landing), not where the ground station got round to stopping the processes: a
loaded machine let the lockstep run 15 steps on after the landing, and the SITL flight time
came out 60 ms longer than the in-process one."""

from __future__ import annotations

import numpy as np
import pytest

from uautopilot.cli.sitl import _summary

DT_US = 4000


def _records(extra_rows: int):
    """A flight of rows 0..60: armed from 5, motors from 10, disarmed (landed) at row 60;
    then ``extra_rows`` idle rows on the ground before the processes were stopped."""
    n = 61 + extra_rows
    armed = np.zeros(n, dtype=bool)
    armed[5:60] = True
    u = np.zeros((n, 4))
    u[10:60] = 50.0
    states = np.zeros((n + 1, 12))
    states[11:61, 2] = -1.0  # in the air (z up is negative)
    sim = {
        "time_usec": np.arange(n + 1, dtype=np.int64) * DT_US,
        "states": states,
        "commands": np.vstack([u, np.zeros((1, 4))]),
    }
    ap = {
        "time_usec": np.arange(n, dtype=np.int64) * DT_US,
        "armed": armed,
        "u": u,
        "setpoint": np.zeros((n, 3)),
        "saturated": np.zeros(n, dtype=bool),
        "cruising": np.zeros(n, dtype=bool),
        "mission_seq": np.zeros(n, dtype=int),
        "reached": np.array([0, 1]),
    }
    return sim, ap


def test_the_flight_ends_at_the_disarm_whatever_came_after():
    on_time = _summary(*_records(0), 2, True)
    late = _summary(*_records(15), 2, True)
    assert on_time.flight_time_s == pytest.approx((61 - 10) * DT_US * 1e-6, abs=1e-12)
    assert late.flight_time_s == on_time.flight_time_s
    assert late.sim_time_s == on_time.sim_time_s


def test_an_unfinished_flight_keeps_every_row():
    unfinished = _summary(*_records(15), 2, False)
    assert unfinished.sim_time_s == pytest.approx((61 + 15) * DT_US * 1e-6, abs=1e-12)
