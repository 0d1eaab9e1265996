"""The campaign report's statistics against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uautopilot.campaign.report import format_report, summarise, wilson_interval


def test_wilson_interval_closed_form():
    # k = 0 of n: [0, z^2 / (n + z^2)]
    z = 1.959963984540054
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(z * z / (10 + z * z), rel=1e-12)
    # k = n is its mirror
    lo, hi = wilson_interval(10, 10)
    assert hi == 1.0 and lo == pytest.approx(10 / (10 + z * z), rel=1e-12)
    # the textbook example: 81 of 263 -> [0.2553, 0.3662] (Newcombe 1998, method 3)
    lo, hi = wilson_interval(81, 263)
    assert lo == pytest.approx(0.2553, abs=1e-4) and hi == pytest.approx(0.3662, abs=1e-4)


def test_summarise_percentiles_worst_and_reasons():
    n = 101
    run = np.arange(n)
    completed = np.ones(n, dtype=bool)
    completed[[7, 42]] = False
    xt = run / 100.0  # 0 .. 1 m
    xt[42] = np.nan  # a diverged run has no cross-track figure
    cols = {
        "run": run,
        "completed": completed,
        "reason": np.array(["mission complete"] * n, dtype=object),
        "cross_track_max_m": xt,
        "cross_track_rms_m": xt / 2,
        "max_tilt_deg": np.full(n, 10.0),
        "saturation_share": np.zeros(n),
        "flight_time_s": np.full(n, 60.0),
        "mass_scale": np.linspace(0.5, 1.5, n),
    }
    cols["reason"][7] = "timeout"
    cols["reason"][42] = "state became NaN or Inf"
    rep = summarise(cols, worst=3)
    assert rep.runs == 101 and rep.completed == 99
    assert rep.completion_ci95 == wilson_interval(99, 101)
    xmax = rep.metrics[1]
    assert xmax.column == "cross_track_max_m" and xmax.count == 100
    finite = np.delete(xt, 42)
    assert xmax.percentiles[50.0] == pytest.approx(np.percentile(finite, 50))
    assert xmax.percentiles[100.0] == 1.0
    # failures first (the NaN one counts as worst), then the largest cross-track error
    assert [w["run"] for w in rep.worst] == [42, 7, 100]
    assert rep.reasons == {"timeout": 1, "state became NaN or Inf": 1}
    text = format_report(rep)
    assert "99 / 101" in text and "run    42 FAILED" in text
    d = rep.as_dict()
    assert d["worst"][0]["cross_track_max_m"] is None  # NaN -> null in JSON
    assert math.isclose(d["metrics"]["max_tilt_deg"]["percentiles"]["p90"], 10.0)
