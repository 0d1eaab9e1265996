"""JSBSim's f16 as the project's plant (sim.f16): trim, linearisation, state, FCS, console.

Reference figures are docs/f16.md's (measured on JSBSim 1.3.3's shipped f16).
"""

import math

import numpy as np
import pytest

from sim.f16 import (
    DEFAULT_FUEL_KG,
    FT,
    JSBSIM_FUEL_KG,
    LB,
    F16InitialCondition,
    F16Sim,
    TrimError,
    trim,
)
from tests.support.common import EDWARDS
from uautopilot.errors import InvalidInputError
from uautopilot.methods.discretise import zoh
from uautopilot.mission.model import HomePosition, geodetic_to_ned
from uautopilot.vehicles.f16 import state as S

SEA = HomePosition(0.0, 0.0, 0.0)
V502 = 502.0 * FT  # the trim speed of docs/f16.md §3, m/s
DT = 0.01


def sea_level() -> F16InitialCondition:
    # at sea level the terrain must be below the aircraft, or it starts on the ground
    # docs/f16.md §3 trims with f16.xml's own 3,000 lb of fuel (20,630 lb)
    return F16InitialCondition(
        SEA, height_m=0.0, airspeed_m_s=V502, terrain_amsl_m=-30.0, fuel_kg=JSBSIM_FUEL_KG
    )


@pytest.fixture(scope="module")
def sea_sim() -> F16Sim:
    return F16Sim(sea_level())


def test_trim_at_sea_level_502_fps_matches_the_docs(sea_sim):
    t = sea_sim.trim_result
    assert math.degrees(t.alpha_rad) == pytest.approx(1.98, abs=0.02)
    assert math.degrees(t.theta_rad) == pytest.approx(1.98, abs=0.02)  # level: theta = alpha
    assert t.throttle == pytest.approx(0.212, abs=0.002)
    # the pitch trim is moved into the elevator command: no hidden offset is left
    assert sea_sim.property("fcs/pitch-trim-cmd-norm") == 0.0
    assert t.elevator == pytest.approx(sea_sim.property("fcs/elevator-cmd-norm"), abs=1e-12)
    assert sea_sim.property("fcs/elevator-pos-deg") == pytest.approx(-1.19, abs=0.02)
    assert t.mass_kg == pytest.approx(20630.0 * LB, rel=1e-6)  # 20,630 lb with 3,000 lb fuel
    assert t.fuel_kg == pytest.approx(3000.0 * LB, rel=1e-9)


def test_trim_at_10000_ft_matches_the_docs():
    t = trim(
        F16InitialCondition(SEA, height_m=10000.0 * FT, airspeed_m_s=V502, fuel_kg=JSBSIM_FUEL_KG)
    )
    assert math.degrees(t.alpha_rad) == pytest.approx(3.25, abs=0.02)
    assert t.elevator * 25.0 == pytest.approx(-1.28, abs=0.02)  # -1..1 is -25..25 deg here
    assert t.throttle == pytest.approx(0.229, abs=0.002)


def test_start_state_is_trimmed_level_flight_over_home_gear_up_engine_running():
    ic = F16InitialCondition(EDWARDS, height_m=3048.0, airspeed_m_s=180.0, heading_rad=math.pi / 2)
    sim = F16Sim(ic)
    x = sim.initial_state()
    # two settle steps of 0.01 s have run: 3.6 m east of home, at 3048 m above it
    assert x[S.E] == pytest.approx(2 * DT * 180.0, abs=0.05)
    assert abs(x[S.N]) < 0.05
    assert -x[S.D] == pytest.approx(3048.0, abs=0.05)
    assert x[S.ALT] == pytest.approx(702.0 + 3048.0, abs=0.05)
    assert x[S.AGL] == pytest.approx(3048.0, abs=0.05)
    assert x[S.VE] == pytest.approx(180.0, abs=0.01) and abs(x[S.VN]) < 0.05
    assert x[S.AIRSPEED] == pytest.approx(180.0, abs=0.01)
    assert x[S.PSI] == pytest.approx(math.pi / 2, abs=1e-6)
    assert abs(x[S.PHI]) < 0.005 and abs(x[S.P]) < 1e-3  # the trim: 0.09 deg of bank
    assert x[S.NZ] == pytest.approx(1.0, abs=0.01)
    assert x[S.FUEL] == pytest.approx(DEFAULT_FUEL_KG, abs=0.1)  # 4,000 lb
    assert sim.trim_result.mass_kg == pytest.approx((20630.0 + 1000.0) * LB, rel=1e-6)
    assert sim.property("gear/gear-pos-norm") == 0.0
    assert x[S.THRUST] > 5000.0  # newtons: the engine runs
    assert sim.property("fcs/fbw-override") == 1.0
    # trimmed: 10 s with the trim command stays level within a few metres
    for _ in range(1000):
        x = sim.step(x, sim.trim_result.command, DT)
    assert -x[S.D] == pytest.approx(3048.0, abs=3.0)
    assert x[S.AIRSPEED] == pytest.approx(180.0, abs=0.3)
    assert sim.time_s == pytest.approx(10.0)


def test_position_is_the_missions_geodesy():
    sim = F16Sim(F16InitialCondition(EDWARDS, height_m=2000.0, heading_rad=math.radians(40.0)))
    x = sim.initial_state()
    for _ in range(3000):  # 30 s: 5.4 km
        x = sim.step(x, sim.trim_result.command, DT)
    n, e, d = geodetic_to_ned(
        sim.property("position/lat-geod-deg"),
        sim.property("position/long-gc-deg"),
        sim.property("position/h-sl-ft") * FT,
        EDWARDS,
    )
    assert math.hypot(n, e) > 5000.0
    assert x[S.N] == pytest.approx(n, abs=1e-6)
    assert x[S.E] == pytest.approx(e, abs=1e-6)
    assert x[S.D] == pytest.approx(d, abs=1e-9)


def _ft_model(model):
    """The longitudinal block [Vt ft/s, alpha, theta, q] back in JSBSim's units."""
    a, _ = model.block(("airspeed", "alpha", "theta", "q"), ("elevator",))
    scale = np.array([FT, 1.0, 1.0, 1.0])
    return a * scale[None, :] / scale[:, None]


def test_longitudinal_linearisation_matches_the_docs(sea_sim):
    a = _ft_model(sea_sim.linearise())
    notes = np.array(
        [
            [-0.0359, 1.1221, -32.1786, -0.5865],
            [-0.0003, -1.0156, 0.0, 0.9059],
            [0.0, 0.0, 0.0, 1.0],
            [0.0001, -0.4719, 0.0, -1.1656],
        ]
    )
    # the alpha, theta and q rows, and the gravity and pitch-rate terms of the Vt row
    assert np.abs(a[1:] - notes[1:]).max() < 0.005
    assert a[0, 2] == pytest.approx(notes[0, 2], abs=0.1)  # -g
    assert a[0, 3] == pytest.approx(notes[0, 3], abs=0.02)
    # dVt'/dVt and dVt'/dalpha depend on the engine's state at the linearisation (-0.032
    # right after the trim, -0.025 after the two settle steps; docs/f16.md §7: -0.036)
    assert -0.04 < a[0, 0] < -0.02
    assert a[0, 1] == pytest.approx(notes[0, 1], rel=0.1)
    eig = np.linalg.eigvals(a)
    short = eig[np.argmax(np.abs(eig.real))]
    assert abs(short.real) == pytest.approx(1.09, abs=0.02)  # short period -1.09 +/- 0.65j
    assert abs(short.imag) == pytest.approx(0.65, abs=0.02)
    phugoid = eig[np.argmin(np.abs(eig.real))]
    assert abs(phugoid.imag) == pytest.approx(0.062, abs=0.003)  # phugoid -0.016 +/- 0.062j
    assert -0.02 < phugoid.real < 0.0


def test_linearisation_restores_the_time_step():
    sim = F16Sim(F16InitialCondition(EDWARDS, height_m=3000.0))
    model = sim.linearise()  # FGLinearization leaves dt = 0; the wrapper sets it back
    assert sim.property("simulation/dt") == pytest.approx(DT)
    x = sim.initial_state()
    t0 = sim.property("simulation/sim-time-sec")
    for _ in range(50):
        x = sim.step(x, sim.trim_result.command, DT)
    assert sim.property("simulation/sim-time-sec") - t0 == pytest.approx(0.5)
    assert x[S.N] > 80.0  # it moved: 0.5 s at 180 m/s
    # the model is at the trim, in SI: airspeed m/s, altitude m AMSL
    assert model.airspeed_m_s == pytest.approx(180.0, abs=0.01)
    assert model.altitude_m == pytest.approx(3702.0, abs=0.1)
    np.testing.assert_allclose(model.u_trim, sim.trim_result.command, atol=1e-9)


def test_linear_model_predicts_the_nonlinear_elevator_doublet(sea_sim):
    """docs/f16.md §7: +/-0.5 deg elevator over 10 s, linear within 0.3 ft/s, 0.0008 rad alpha,
    0.002 rad/s q."""
    sim = F16Sim(sea_level())
    model = sim.linearise()
    names = ("airspeed", "alpha", "theta", "q")
    a, b = model.block(names, ("elevator",))
    G, H = zoh(a, b, DT)
    x = sim.initial_state()
    u0 = sim.trim_result.command
    lin = np.array([x[S.AIRSPEED], x[S.ALPHA], x[S.THETA], x[S.Q]])
    x0 = model.trim_of(names)
    worst = np.zeros(4)
    for k in range(1000):
        de = (0.5 / 25.0) * (1.0 if k < 100 else -1.0 if k < 200 else 0.0)  # 0.5 deg, norm
        u = u0.copy()
        u[S.ELEVATOR] += de
        x = sim.step(x, u, DT)
        lin = x0 + G @ (lin - x0) + H[:, 0] * de
        got = np.array([x[S.AIRSPEED], x[S.ALPHA], x[S.THETA], x[S.Q]])
        worst = np.maximum(worst, np.abs(got - lin))
    assert worst[0] < 0.3 * FT
    assert worst[1] < 0.0008
    assert worst[3] < 0.002


def test_the_fcs_is_direct_with_the_override_and_the_flaperons_couple_lift(sea_sim):
    sim = F16Sim(sea_level())
    x = sim.initial_state()
    u = sim.trim_result.command.copy()
    base_lift = -sim.property("forces/fbz-aero-lbs")
    u[S.AILERON] = 0.1
    u[S.ELEVATOR] = 0.2
    for _ in range(5):
        x = sim.step(x, u, DT)
    # direct surfaces: no roll-rate or pitch FBW between the command and the surface
    assert sim.property("fcs/left-aileron-pos-norm") == pytest.approx(0.1, abs=1e-9)
    assert sim.property("fcs/elevator-pos-norm") == pytest.approx(0.2, abs=1e-9)
    # the aileron also lowers the lift symmetrically (f16.xml's flaperon sum)...
    sim2 = F16Sim(sea_level())
    x2 = sim2.initial_state()
    u2 = sim2.trim_result.command.copy()
    u2[S.AILERON] = 0.1
    for _ in range(3):
        x2 = sim2.step(x2, u2, DT)
    lift_drop = base_lift - (-sim2.property("forces/fbz-aero-lbs"))
    # docs/f16.md §4: about 4,000 lb for +0.1; measured 5,500 lb at sea level, 502 ft/s
    assert 3000.0 < lift_drop < 7000.0
    # ... and JSBSim's linearisation carries it: less lift, alpha rises
    model = sea_sim.linearise()
    _, b = model.block(("alpha", "q"), ("aileron",))
    assert b[0, 0] > 0.1


def test_commands_are_clamped_to_the_actuator_ranges():
    sim = F16Sim(F16InitialCondition(EDWARDS, height_m=3000.0))
    x = sim.initial_state()
    x = sim.step(x, np.array([3.0, -2.0, 5.0, 2.0]), DT)
    np.testing.assert_array_equal(sim.command, [1.0, -1.0, 1.0, 1.0])
    x = sim.step(x, np.array([0.0, 0.0, 0.0, -1.0]), DT)
    assert sim.command[S.THROTTLE] == 0.0


def test_bad_inputs_are_refused_with_a_reason():
    sim = F16Sim(F16InitialCondition(EDWARDS, height_m=3000.0))
    x = sim.initial_state()
    with pytest.raises(InvalidInputError, match="elevator is nan"):
        sim.step(x, np.array([0.0, math.nan, 0.0, 0.3]), DT)
    with pytest.raises(InvalidInputError, match="throttle is inf"):
        sim.step(x, np.array([0.0, 0.0, 0.0, math.inf]), DT)
    with pytest.raises(InvalidInputError, match=r"shape \(3,\)"):
        sim.step(x, np.zeros(3), DT)
    with pytest.raises(InvalidInputError, match="whole multiple"):
        sim.step(x, sim.trim_result.command, 0.015)
    x1 = sim.step(x, sim.trim_result.command, DT)
    with pytest.raises(InvalidInputError, match="cannot be rewound"):
        sim.step(x, sim.trim_result.command, DT)  # x is not the last state any more
    sim.step(x1, sim.trim_result.command, 2 * DT)  # the last state, two physics steps: fine
    with pytest.raises(InvalidInputError, match="internal tanks"):
        F16InitialCondition(EDWARDS, fuel_kg=5000.0)
    with pytest.raises(InvalidInputError, match="not above the terrain"):
        F16InitialCondition(EDWARDS, height_m=0.0)
    with pytest.raises(InvalidInputError, match="airspeed_m_s"):
        F16InitialCondition(EDWARDS, airspeed_m_s=math.nan)


def test_an_untrimmable_start_says_why_and_prints_nothing(capfd):
    with pytest.raises(TrimError, match=r"trimmable.*fly faster or lower"):
        F16Sim(F16InitialCondition(SEA, height_m=12000.0, airspeed_m_s=70.0))
    out, err = capfd.readouterr()
    assert out == "" and err == ""


_CONSOLE = """
import jsbsim, sys
from sim.f16 import F16Sim, F16InitialCondition, TrimError, linearise
from uautopilot.mission.model import HomePosition
if sys.argv[1] == "bare":
    jsbsim.FGFDMExec(None).set_debug_level(0)  # what the wrapper keeps quiet
else:
    home = HomePosition(34.9054, -117.8839, 702.0)
    sim = F16Sim(F16InitialCondition(home, height_m=3000.0))
    sim.linearise()
    x = sim.initial_state()
    for _ in range(200):
        x = sim.step(x, sim.trim_result.command, 0.01)
    linearise(F16InitialCondition(home, height_m=4000.0))
    try:
        F16Sim(F16InitialCondition(home, height_m=12000.0, airspeed_m_s=70.0))
    except TrimError:
        pass
"""


def test_jsbsim_prints_nothing_to_our_console():
    # a fresh interpreter: JSBSim prints its banner only for the first model of a process
    import subprocess
    import sys

    def run(mode: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-c", _CONSOLE, mode],
            capture_output=True,
            text=True,
            timeout=120,
            check=True,
        )

    bare = run("bare")
    assert "JSBSim Flight Dynamics Model" in bare.stdout  # JSBSim does talk...
    wrapped = run("wrapped")
    assert wrapped.stdout == "" and wrapped.stderr == ""  # ... but not through sim.f16
