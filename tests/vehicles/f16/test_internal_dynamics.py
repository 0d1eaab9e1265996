"""Thesis 4.4 on the F-16 autopilot over the flight envelope (JSBSim's own linearisations).

Each autopilot checks its rows on the model it was designed on when it is built; here the
design of the stack's trim (180 m/s, 3,048 m above Edwards) is also evaluated on the models
of the other trims of a 3 x 3 envelope, and the worst point is named.
"""

import pytest

from sim.f16 import F16InitialCondition, linearise
from uautopilot.methods.internal_dynamics import OperatingPoint, check_operating_points
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.f16.autopilot import F16Autopilot

EDWARDS = HomePosition(34.9054, -117.8839, 702.0)
AIRSPEEDS_M_S = (130.0, 180.0, 250.0)
HEIGHTS_M = (1000.0, 3048.0, 7000.0)
DT = 0.01


@pytest.fixture(scope="module")
def autopilots():
    out = {}
    for v in AIRSPEEDS_M_S:
        for h in HEIGHTS_M:
            model = linearise(F16InitialCondition(EDWARDS, height_m=h, airspeed_m_s=v))
            out[(v, h)] = F16Autopilot(model, dt=DT)
    return out


def test_every_trim_passes_its_own_check(autopilots):
    for autopilot in autopilots.values():
        for loop in (autopilot.lon, autopilot.lat):
            check = loop.internal_dynamics
            report = check.worst
            assert check.stability == "stable"
            # designed on this very model: the loop the inversion makes is A_d
            assert report.design_mismatch < 1e-12
            assert report.closed_loop_radius == pytest.approx(
                loop.design.spectral_radius, abs=1e-12
            )
            # the rows' zero dynamics are integrators at worst (marginal), never unstable
            assert report.zero_dynamics.stability in ("stable", "marginal")
    lon = autopilots[(180.0, 3048.0)].lon.internal_dynamics.worst
    assert lon.rows == ("airspeed", "q")
    assert "integral h" in lon.zero_dynamics.describe()


@pytest.mark.parametrize("loop", ["lon", "lat"])
def test_the_stack_design_holds_over_the_envelope(autopilots, loop):
    ref = getattr(autopilots[(180.0, 3048.0)], loop)
    points = [
        OperatingPoint(
            f"{v:.0f} m/s, {h:.0f} m", getattr(a, loop).design.G, getattr(a, loop).design.H
        )
        for (v, h), a in autopilots.items()
    ]
    names = ref.internal_dynamics.reports[0].state_names
    check = check_operating_points(points, ref.rows, ref.design.A_d, state_names=names)
    assert check.stability == "stable"
    radii = [r.closed_loop_radius for r in check.reports]
    assert check.worst.closed_loop_radius == max(radii) < 1.0
    # away from its own trim the un-inverted rows of A_d are not the plant's ...
    far = next(r for r in check.reports if r.label == "250 m/s, 1000 m")
    assert far.design_mismatch > 1e-3
    # ... yet the inverted rows' zero dynamics stay marginal (no unstable mode anywhere)
    assert all(r.zero_dynamics.stability != "unstable" for r in check.reports)


def test_row_inversion_refuses_a_gain_whose_loop_diverges():
    # case III's printed model with the gain's sign flipped: the alpha row is met exactly,
    # the loop A_d = G + H K is unstable, and RowInversion says so when built
    from uautopilot.errors import DesignError
    from uautopilot.methods.design import from_gain
    from uautopilot.thesis.cases import f16_case3 as c3
    from uautopilot.vehicles.f16.autopilot import RowInversion

    design = from_gain(c3.G, c3.H, -c3.K, dt=c3.DT)
    assert design.spectral_radius > 1.0
    with pytest.raises(DesignError) as info:
        RowInversion(c3.G, c3.H, design, (1,), state_names=c3.STATE_NAMES)
    assert info.value.reason == "unstable_internal_dynamics"
    assert "delta_alpha" in str(info.value)
    loop = RowInversion(
        c3.G, c3.H, design, (1,), state_names=c3.STATE_NAMES, allow_unstable_internal_dynamics=True
    )
    assert loop.internal_dynamics.worst.closed_loop_radius == pytest.approx(
        design.spectral_radius, abs=1e-12
    )
