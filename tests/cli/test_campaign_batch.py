"""uautopilot campaign's batched tasks: a chunk flown as one batch gives the rows of the runs
flown one by one (so run k is still `uautopilot fly` of its dispersion); without numba the
campaign flies run by run and says why."""

from __future__ import annotations

import pytest

from sim import compiled
from tests.cli.test_campaign import SHORT_WPL, _same
from uautopilot.campaign.dispersions import DEFAULT_DISPERSIONS, CampaignSpec, parse_distribution
from uautopilot.cli import campaign
from uautopilot.mission.formats import parse_wpl


def test_a_batched_chunk_is_the_runs_flown_one_by_one():
    # every dispersion of the default campaign at once: wind, gusts, mass, inertia, motor
    # constant and lag, sensor noise
    spec = CampaignSpec({n: parse_distribution(t, n) for n, t in DEFAULT_DISPERSIONS.items()}, 4)
    mission = parse_wpl(SHORT_WPL)
    options = campaign.FlyOptions()
    runs = [0, 1]
    batched = campaign.fly_chunk(mission, spec, runs, options, batched=True)
    for k, row in zip(runs, batched, strict=True):
        single = campaign.fly_run(mission, spec, k, options)
        assert row.keys() == single.keys()
        for name, value in single.items():
            if name in campaign.SUMMARY_COLUMNS or name == "wall_s":
                continue
            assert row[name] == value, name  # the run's dispersion, drawn the same
        _same(row, single)
        assert row["completed"] and row["wall_s"] > 0.0
    assert len({r["mass_scale"] for r in batched}) == 2
    assert len({r["tracking_rms_m"] for r in batched}) == 2


def test_without_numba_the_campaign_flies_run_by_run_and_says_why(monkeypatch):
    monkeypatch.setattr(compiled, "AVAILABLE", False)
    reason = campaign._warm_up(batched=True)  # what each worker reports at start-up
    assert reason is not None and "numba is not installed" in reason
    assert campaign._warm_up(batched=False) is None
    outcome = campaign.CampaignOutcome(4, 4, 1.0, 0.5, 2, False, chunk=1, fallback=reason)
    assert "run by run" in campaign._flown_how(outcome)
    assert "not batched: numba is not installed" in campaign._flown_how(outcome)
    with pytest.raises(ImportError, match="pip install numba"):
        compiled.require()
