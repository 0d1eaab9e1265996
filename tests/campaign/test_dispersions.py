"""The dispersion model: parsing, the reproducible per-(seed, run, parameter) draw, TOML."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uautopilot.campaign.dispersions import (
    NOISE_STD_1,
    CampaignSpec,
    Distribution,
    RunDispersion,
    draw_run,
    parse_campaign_toml,
    parse_distribution,
)
from uautopilot.errors import InvalidInputError


def test_parse_the_three_forms_and_back():
    assert parse_distribution("1.2") == Distribution("fixed", 1.2)
    assert parse_distribution("0.9:1.1") == Distribution("uniform", 0.9, 1.1)
    assert parse_distribution("normal:1,0.05") == Distribution("normal", 1.0, 0.05)
    for text in ("1.2", "0.9:1.1", "normal:1,0.05"):
        d = parse_distribution(text)
        assert parse_distribution(d.text()) == d
    assert parse_distribution("normal:1,0.05").bounds() == pytest.approx((0.85, 1.15))


@pytest.mark.parametrize("bad", ["abc", "1:", "1.1:0.9", "normal:1", "normal:1,-1", "nan"])
def test_bad_text_is_refused_with_the_option_named(bad):
    with pytest.raises(InvalidInputError, match="--mass"):
        parse_distribution(bad, "--mass")


def test_a_scale_must_be_positive():
    with pytest.raises(InvalidInputError, match="mass"):
        CampaignSpec({"mass": parse_distribution("0:1")})
    with pytest.raises(InvalidInputError, match="unknown dispersion"):
        CampaignSpec({"weight": parse_distribution("1")})


def test_run_k_depends_only_on_seed_run_and_its_own_parameter():
    a = CampaignSpec({"mass": parse_distribution("0.8:1.2")}, seed=7)
    b = CampaignSpec(
        {"mass": parse_distribution("0.8:1.2"), "inertia": parse_distribution("normal:1,0.1")},
        seed=7,
    )
    assert draw_run(a, 5) == draw_run(a, 5)  # reproducible
    # another parameter's law does not move mass's draw
    assert draw_run(a, 5).mass_scale == draw_run(b, 5).mass_scale
    assert draw_run(a, 5).inertia_scale == 1.0 and draw_run(b, 5).inertia_scale != 1.0
    masses = [draw_run(a, k).mass_scale for k in range(200)]
    assert len(set(masses)) == 200 and 0.8 <= min(masses) and max(masses) <= 1.2
    assert draw_run(CampaignSpec(a.dispersions, seed=8), 5).mass_scale != masses[5]
    # uniform over the range: the mean of 200 draws within 4 standard errors of 1.0
    assert abs(np.mean(masses) - 1.0) < 4 * 0.4 / math.sqrt(12 * 200)


def test_the_wind_is_horizontal_with_the_drawn_speed_and_noise_scales_the_table():
    spec = CampaignSpec(
        {"wind": parse_distribution("2:5"), "noise": parse_distribution("2")}, seed=1
    )
    for k in range(20):
        d = draw_run(spec, k)
        speed = math.hypot(d.wind_n_m_s, d.wind_e_m_s)
        assert 2.0 <= speed <= 5.0 and d.wind_ned_m_s[2] == 0.0
        assert d.noise_std() == tuple(2 * s for s in NOISE_STD_1 for _ in range(3))
    assert draw_run(CampaignSpec(), 0).noise_std() is None
    assert not draw_run(CampaignSpec(), 0).has_wind


def test_a_run_dispersion_round_trips_through_its_row():
    d = draw_run(CampaignSpec({"gust_std": parse_distribution("0:2")}, seed=3), 4)
    assert RunDispersion.from_dict(d.as_dict()) == d


def test_campaign_toml():
    cf = parse_campaign_toml(
        'runs = 12\nmission = "m.plan"\n[dispersions]\nseed = 9\nmass = "0.9:1.1"\nnoise = 1\n'
    )
    assert cf.runs == 12 and cf.mission == "m.plan" and cf.spec.seed == 9
    assert cf.spec.dispersions["mass"] == Distribution("uniform", 0.9, 1.1)
    assert cf.spec.dispersions["noise"] == Distribution("fixed", 1.0)
    assert cf.spec.varying == ("mass",)
    assert CampaignSpec.from_dict(cf.spec.as_dict()) == cf.spec
    with pytest.raises(InvalidInputError, match="unknown key"):
        parse_campaign_toml("[dispersions]\nwieght = 1\n")
    with pytest.raises(InvalidInputError, match="runs"):
        parse_campaign_toml("runs = 0\n")
