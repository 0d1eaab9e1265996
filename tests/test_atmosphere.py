"""uautopilot.atmosphere: the ISA against its tables (ICAO / ISO 2533, geopotential altitude)."""

import math

import pytest

from uautopilot.atmosphere import (
    ISA_P0_PA,
    ISA_R_AIR,
    ISA_RHO0_KG_M3,
    ISA_T0_K,
    density_from,
    equivalent_airspeed,
    equivalent_airspeed_at,
    isa_density,
    isa_pressure_pa,
    isa_temperature_k,
    pressure_altitude_m,
    speed_of_sound,
)
from uautopilot.errors import InvalidInputError

# altitude m: temperature K, pressure Pa, density kg/m^3, speed of sound m/s (ISA tables)
TABLE = {
    -1000.0: (294.65, 113929.0, 1.3470, 344.11),
    0.0: (288.15, 101325.0, 1.2250, 340.29),
    1000.0: (281.65, 89874.6, 1.1116, 336.43),
    3000.0: (268.65, 70108.5, 0.90912, 328.58),
    5000.0: (255.65, 54019.9, 0.73612, 320.53),
    11000.0: (216.65, 22632.1, 0.36392, 295.07),
    15000.0: (216.65, 12044.6, 0.19367, 295.07),
    20000.0: (216.65, 5474.89, 0.088035, 295.07),
    32000.0: (228.65, 868.019, 0.013225, 303.13),
    47000.0: (270.65, 110.906, 0.0014275, 329.80),
    51000.0: (270.65, 66.9389, 0.00086160, 329.80),
    71000.0: (214.65, 3.95642, 0.000064211, 293.70),
}


@pytest.mark.parametrize("alt_m", sorted(TABLE))
def test_the_isa_table(alt_m):
    t, p, rho, a = TABLE[alt_m]
    assert isa_temperature_k(alt_m) == pytest.approx(t, abs=1e-9)
    assert isa_pressure_pa(alt_m) == pytest.approx(p, rel=1e-5)
    assert isa_density(alt_m) == pytest.approx(rho, rel=1e-4)
    assert speed_of_sound(alt_m) == pytest.approx(a, abs=0.01)


def test_sea_level():
    assert isa_density(0.0) == 1.225  # exactly the table's value (module docstring)
    assert isa_pressure_pa(0.0) == ISA_P0_PA and isa_temperature_k(0.0) == ISA_T0_K
    assert speed_of_sound(0.0) == pytest.approx(340.294, abs=1e-3)
    assert speed_of_sound(0.0) == pytest.approx(340.29, abs=0.005)
    # the gas law with R gives 1.2250000181: the scaling to 1.225 is 1.5e-8 of it
    assert ISA_P0_PA / (ISA_R_AIR * ISA_T0_K) == pytest.approx(ISA_RHO0_KG_M3, rel=2e-8)


def test_the_troposphere_is_the_closed_form_bit_for_bit():
    """The formulas the HIL encoder used before the one model (its numbers are unchanged)."""
    exp = 9.80665 / (287.05287 * 0.0065)
    for h in (-500.0, 0.0, 488.0, 1234.5, 3048.0, 10999.0, 11000.0):
        t = 288.15 - 0.0065 * h
        assert isa_temperature_k(h) == t
        assert isa_pressure_pa(h) == 101325.0 * (t / 288.15) ** exp
        assert speed_of_sound(h) == math.sqrt(1.4 * 287.05287 * t)


def test_the_layers_join_without_steps():
    for h in (11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0):
        for f in (isa_temperature_k, isa_pressure_pa, isa_density):
            assert f(math.nextafter(h, 0.0)) == pytest.approx(f(h), rel=1e-12)
            assert f(math.nextafter(h, 1e6)) == pytest.approx(f(h), rel=1e-12)


def test_density_is_the_gas_law_scaled_to_the_table():
    for h in (0.0, 2500.0, 11000.0, 25000.0, 60000.0):
        p, t = isa_pressure_pa(h), isa_temperature_k(h)
        assert isa_density(h) == pytest.approx(p / (ISA_R_AIR * t), rel=2e-8)
        assert density_from(p, t) == isa_density(h)


@pytest.mark.parametrize("alt_m", [-2000.0, 0.0, 488.0, 3048.0, 10999.0, 15000.0, 40000.0, 80000.0])
def test_pressure_altitude_inverts_the_pressure(alt_m):
    assert pressure_altitude_m(isa_pressure_pa(alt_m)) == pytest.approx(alt_m, abs=1e-6)


def test_equivalent_airspeed():
    assert equivalent_airspeed(180.0, 0.0) == 180.0
    assert equivalent_airspeed(180.0, 3048.0) == pytest.approx(180.0 * math.sqrt(0.73848), rel=1e-4)
    assert equivalent_airspeed_at(100.0, ISA_RHO0_KG_M3 / 4.0) == 50.0


def test_outside_the_table():
    with pytest.raises(InvalidInputError, match="above the standard atmosphere"):
        isa_pressure_pa(90000.0)
    with pytest.raises(InvalidInputError, match="pressure"):
        pressure_altitude_m(-1.0)
    assert math.isnan(isa_pressure_pa(math.nan))
    assert math.isnan(isa_density(math.nan))
    assert math.isnan(pressure_altitude_m(math.nan))
