"""The ICAO / ISO 2533 standard atmosphere (ISA), dry air, from -5 km to 84.852 km.

Constants (ISO 2533:1975, the same as the US Standard Atmosphere 1976 below 86 km):

==========================  ===================  =============================================
sea-level pressure p0       101325 Pa
sea-level temperature T0    288.15 K             (15 degC)
sea-level density rho0      1.225 kg/m^3         (the table's value; see "density" below)
standard gravity g0         9.80665 m/s^2
specific gas constant R     287.05287 J/(kg K)   R* / M0 = 8314.32 / 28.9644
ratio of specific heats     1.4
troposphere lapse rate      0.0065 K/m           to the tropopause at 11 km
==========================  ===================  =============================================

Layers (base geopotential altitude, lapse rate): 0 km -6.5 K/km, 11 km 0 (the lower
stratosphere, 216.65 K), 20 km +1.0, 32 km +2.8, 47 km 0, 51 km -2.8, 71 km -2.0 K/km, to
84.852 km. Inside a layer T = T_b + L (h - h_b) and p = p_b (T / T_b)^(-g0 / (R L)) (L != 0)
or p = p_b exp(-g0 (h - h_b) / (R T_b)) (L = 0); below sea level the troposphere goes on (ISO
2533 tabulates it to -5 km). Above 84.852 km the functions raise InvalidInputError.

Altitude: the argument is taken as the geopotential altitude, which is how the ISA tables are
tabulated and how the former copies of this model used the altitude AMSL they were given; the
geometric altitude is higher by h^2 / r0 (1.4 m at 3 km, 19 m at 11 km), left out as before.

Density: rho = rho0 (p / p0) (T0 / T), the gas law scaled so that the sea-level density is
the table's 1.225 kg/m^3 exactly. With R = 287.05287 the gas law p / (R T) gives 1.2250000181
at sea level (ISO 2533 rounds it to 1.225), so the two differ by 1.5e-8 everywhere, far below
the tables' five figures. The scaling keeps what the code relied on: the F-16 navigation's
density at sea level is 1.225 and its equivalent airspeed equals the true airspeed there (the
HIL codec's density was p / (R T): its dynamic pressure and indicated airspeed move by 1.5e-8
and 7e-9 relative, below the float32 and cm/s resolution of the wire). Pressure, temperature
and the speed of sound are the HIL codec's, bit for bit; the F-16 navigation had R = 287.053
(its speed of sound moves by 2e-7 relative) and held the 11 km density above 11 km (a
troposphere clamped at the tropopause), where the density now falls through the stratosphere
(at 13 km: 0.2655 instead of 0.3639 kg/m^3; the HIL codec went on cooling past 11 km).

JSBSim (the F-16's plant, ``sim.f16``) has its own standard atmosphere (FGStandardAtmosphere,
English units): sea level 2116.228 psf (101325.5 Pa) and 1.22501 kg/m^3, R = 1716.557
ft lbf / (slug R) (287.052 J/(kg K)), and it converts geometric to geopotential altitude, so
at 3,048 m its temperature is 268.3475 K against 268.338 K here and its speed of sound 16 ppm
higher. Nothing needs the two to agree: the simulator's air data come from JSBSim, the
autopilot's Mach over the HIL link from this model (the tests allow 1 %), and these constants
are not fed into JSBSim.

Pure functions of floats (``math``: the HIL encoder calls them every simulator step).
"""

from __future__ import annotations

import math

from uautopilot.errors import InvalidInputError

__all__ = [
    "ISA_GAMMA",
    "ISA_LAPSE_K_M",
    "ISA_P0_PA",
    "ISA_RHO0_KG_M3",
    "ISA_R_AIR",
    "ISA_T0_K",
    "STANDARD_GRAVITY",
    "density_from",
    "equivalent_airspeed",
    "equivalent_airspeed_at",
    "isa_density",
    "isa_pressure_pa",
    "isa_temperature_k",
    "pressure_altitude_m",
    "speed_of_sound",
]

STANDARD_GRAVITY = 9.80665  # m/s^2, g0
ISA_P0_PA = 101325.0
ISA_T0_K = 288.15
ISA_RHO0_KG_M3 = 1.225
ISA_LAPSE_K_M = 0.0065  # troposphere
ISA_R_AIR = 287.05287  # J/(kg K)
ISA_GAMMA = 1.4
ISA_TOP_M = 84852.0  # geopotential altitude of the table's top

_EXP = STANDARD_GRAVITY / (ISA_R_AIR * ISA_LAPSE_K_M)  # 5.25588, the troposphere's exponent
_TROPOPAUSE_M = 11000.0
_RHO_SCALE = ISA_RHO0_KG_M3 * ISA_T0_K / ISA_P0_PA  # rho = _RHO_SCALE p / T


#: (base geopotential altitude m, lapse rate K/m) of the layers
_BASES = (
    (0.0, -ISA_LAPSE_K_M),
    (11000.0, 0.0),
    (20000.0, 0.001),
    (32000.0, 0.0028),
    (47000.0, 0.0),
    (51000.0, -0.0028),
    (71000.0, -0.002),
)


def _in_layer(h: float, layer) -> tuple[float, float]:
    """(T, p) at altitude ``h`` inside ``layer`` = (base altitude, base T, lapse, base p)."""
    h_b, t_b, lapse, p_b = layer
    if lapse == 0.0:
        return t_b, p_b * math.exp(-STANDARD_GRAVITY * (h - h_b) / (ISA_R_AIR * t_b))
    t = t_b + lapse * (h - h_b)
    return t, p_b * (t / t_b) ** (-STANDARD_GRAVITY / (ISA_R_AIR * lapse))


def _layers() -> tuple[tuple[float, float, float, float], ...]:
    """(base altitude m, base temperature K, lapse K/m, base pressure Pa) of each layer."""
    out = [(0.0, ISA_T0_K, _BASES[0][1], ISA_P0_PA)]
    for h_b, lapse in _BASES[1:]:
        t, p = _in_layer(h_b, out[-1])
        out.append((h_b, t, lapse, p))
    return tuple(out)


_LAYERS = _layers()


def _above_tropopause(alt_m: float) -> tuple[float, float]:
    """(T, p) above 11 km; NaN for NaN; InvalidInputError above the table."""
    if not alt_m <= ISA_TOP_M:
        if alt_m != alt_m:
            return math.nan, math.nan
        raise InvalidInputError(
            f"altitude {alt_m} m is above the standard atmosphere's top ({ISA_TOP_M:g} m)"
        )
    layer = _LAYERS[1]
    for candidate in _LAYERS[2:]:
        if alt_m < candidate[0]:
            break
        layer = candidate
    return _in_layer(alt_m, layer)


def isa_temperature_k(alt_amsl_m: float) -> float:
    """ISA temperature, K (troposphere: T = T0 - L h)."""
    if alt_amsl_m <= _TROPOPAUSE_M:
        return ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m
    return _above_tropopause(alt_amsl_m)[0]


def isa_pressure_pa(alt_amsl_m: float) -> float:
    """ISA static pressure, Pa (troposphere: p = p0 (T / T0)^(g0 / (R L)))."""
    if alt_amsl_m <= _TROPOPAUSE_M:
        return ISA_P0_PA * ((ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m) / ISA_T0_K) ** _EXP
    return _above_tropopause(alt_amsl_m)[1]


def density_from(pressure_pa: float, temperature_k: float) -> float:
    """The density (kg/m^3) of ISA air at this pressure and temperature: rho0 (p / p0)
    (T0 / T) (the module docstring), for a caller that has p and T already."""
    return _RHO_SCALE * pressure_pa / temperature_k


def isa_density(alt_amsl_m: float) -> float:
    """ISA density, kg/m^3 (1.225 at sea level)."""
    if alt_amsl_m <= _TROPOPAUSE_M:
        t = ISA_T0_K - ISA_LAPSE_K_M * alt_amsl_m
        return density_from(ISA_P0_PA * (t / ISA_T0_K) ** _EXP, t)
    t, p = _above_tropopause(alt_amsl_m)
    return density_from(p, t)


def speed_of_sound(alt_amsl_m: float) -> float:
    """ISA speed of sound sqrt(gamma R T), m/s (340.294 at sea level)."""
    return math.sqrt(ISA_GAMMA * ISA_R_AIR * isa_temperature_k(alt_amsl_m))


def equivalent_airspeed(true_airspeed_m_s: float, alt_amsl_m: float) -> float:
    """EAS = TAS sqrt(rho / rho0), m/s, in the standard atmosphere at ``alt_amsl_m``
    (calibrated and indicated airspeed are within ~2 % of it below Mach 0.7)."""
    return equivalent_airspeed_at(true_airspeed_m_s, isa_density(alt_amsl_m))


def equivalent_airspeed_at(true_airspeed_m_s: float, density_kg_m3: float) -> float:
    """EAS = TAS sqrt(rho / rho0), m/s, at the air density ``density_kg_m3``."""
    return true_airspeed_m_s * math.sqrt(density_kg_m3 / ISA_RHO0_KG_M3)


def pressure_altitude_m(pressure_pa: float) -> float:
    """The ISA altitude of a static pressure, m: the inverse of ``isa_pressure_pa`` (the
    troposphere's formula; above 11 km, from 22,632 Pa down, the layers' inverses)."""
    if pressure_pa >= _LAYERS[1][3]:
        return ISA_T0_K / ISA_LAPSE_K_M * (1.0 - (pressure_pa / ISA_P0_PA) ** (1.0 / _EXP))
    if not pressure_pa > 0.0:
        if pressure_pa != pressure_pa:
            return math.nan
        raise InvalidInputError(f"pressure {pressure_pa} Pa: give a positive static pressure")
    layer = _LAYERS[1]
    for candidate in _LAYERS[2:]:
        if pressure_pa > candidate[3]:
            break
        layer = candidate
    h_b, t_b, lapse, p_b = layer
    if lapse == 0.0:
        return h_b - ISA_R_AIR * t_b / STANDARD_GRAVITY * math.log(pressure_pa / p_b)
    t = t_b * (pressure_pa / p_b) ** (-ISA_R_AIR * lapse / STANDARD_GRAVITY)
    return h_b + (t - t_b) / lapse
