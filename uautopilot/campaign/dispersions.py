"""The dispersions of a campaign and the reproducible draw of each run (pure).

A campaign flies one mission N times; run k's physical values are drawn from
``numpy.random.default_rng([seed, k, i])`` where i is the parameter's fixed index in
``PARAMETERS``: each (seed, run, parameter) has its own stream, so run k is the same whatever
the number of runs, the chunking, the worker that flies it, or the distributions of the other
parameters.

Each parameter is a :class:`Distribution`: a fixed value (``"1.2"``), a uniform range
(``"0.9:1.1"``) or a normal law (``"normal:1,0.05"``). What each one means (unit, what it
scales), with the ``uautopilot fly`` option it equals:

- ``wind``: mean wind speed (m/s), blowing from a direction drawn uniformly in [0, 360) deg,
  horizontal (``fly --wind N,E,0``);
- ``gust_std``: gust standard deviation (m/s, horizontal; half of it vertical) (``fly
  --gust-std``), the gusts seeded from the run's own stream (``fly --seed``);
- ``mass``: true mass / the controller's (``fly --mass-scale``);
- ``inertia``: true inertia / the controller's, the same factor on the three axes (``fly
  --inertia-scale S,S,S``);
- ``motor_constant``: true cm / the controller's (rotor thrust and drag torque per V^2 both
  scale with it);
- ``motor_lag``: first-order motor time constant (s; 0 = the thesis's instantaneous motors);
- ``noise``: sensor-noise level, a factor on ``NOISE_STD_1`` (0 = exact measurements).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields

import numpy as np

from uautopilot.errors import InvalidInputError

#: the parameters in the order of their stream index (never reorder: it would change runs)
PARAMETERS = (
    "wind",
    "gust_std",
    "mass",
    "inertia",
    "motor_constant",
    "motor_lag",
    "noise",
)
#: stream index of the wind direction and of the gust generator's seed
_WIND_DIRECTION = 100
_GUST_SEED = 101

#: sensor-noise standard deviations at noise = 1, per state group of the 12-state vector:
#: position (m), velocity (m/s), Euler angles (rad), body rates (rad/s); a GNSS/INS-grade
#: small vehicle, white, independent per sample
NOISE_STD_1 = (0.02, 0.02, math.radians(0.2), math.radians(0.5))

#: the nominal value of each parameter (the controller's belief; no weather, no noise)
NOMINAL = {
    "wind": 0.0,
    "gust_std": 0.0,
    "mass": 1.0,
    "inertia": 1.0,
    "motor_constant": 1.0,
    "motor_lag": 0.0,
    "noise": 0.0,
}
#: the campaign flown when none is given (no dispersion option, no campaign file): a vehicle
#: known to +/- 20 % in mass and inertia, +/- 10 % in motor constant, motors of up to 20 ms,
#: up to 3 m/s of wind with gusts of up to 0.5 m/s, sensors up to the NOISE_STD_1 level
DEFAULT_DISPERSIONS = {
    "wind": "0:3",
    "gust_std": "0:0.5",
    "mass": "0.8:1.2",
    "inertia": "0.8:1.2",
    "motor_constant": "0.9:1.1",
    "motor_lag": "0:0.02",
    "noise": "0:1",
}
#: lower bounds of what each parameter may take (the scales must stay > 0)
_POSITIVE = ("mass", "inertia", "motor_constant")


@dataclass(frozen=True)
class Distribution:
    """A fixed value, a uniform range [a, b] or a normal law (mean a, standard deviation b).

    Normal draws of a scale (mass, inertia, motor constant) are truncated to > 0 by redrawing;
    of the others, to >= 0.
    """

    kind: str  # "fixed", "uniform", "normal"
    a: float
    b: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in ("fixed", "uniform", "normal"):
            raise InvalidInputError(f"distribution kind {self.kind!r}: use fixed, uniform, normal")
        if not (math.isfinite(self.a) and math.isfinite(self.b)):
            raise InvalidInputError(f"distribution {self}: give finite numbers")
        if self.kind == "uniform" and self.b < self.a:
            raise InvalidInputError(f"range {self.a}:{self.b}: the upper end is below the lower")
        if self.kind == "normal" and self.b < 0:
            raise InvalidInputError(f"normal:{self.a},{self.b}: the standard deviation is < 0")

    @property
    def varies(self) -> bool:
        return self.kind != "fixed" and self.b != (self.a if self.kind == "uniform" else 0.0)

    def bounds(self) -> tuple[float, float]:
        """The box it spans: [a, a], [a, b], or mean +/- 3 sigma for a normal law."""
        if self.kind == "fixed":
            return (self.a, self.a)
        if self.kind == "uniform":
            return (self.a, self.b)
        return (self.a - 3.0 * self.b, self.a + 3.0 * self.b)

    def draw(self, rng: np.random.Generator, lower: float, strict: bool) -> float:
        if self.kind == "fixed":
            return self.a
        if self.kind == "uniform":
            return float(rng.uniform(self.a, self.b))
        for _ in range(1000):
            v = float(rng.normal(self.a, self.b))
            if v > lower or (not strict and v == lower):
                return v
        raise InvalidInputError(f"normal:{self.a},{self.b}: no draw above {lower} in 1000 tries")

    def text(self) -> str:
        """The option text that gives this distribution back (``parse_distribution``)."""
        if self.kind == "fixed":
            return repr(self.a)
        if self.kind == "uniform":
            return f"{self.a!r}:{self.b!r}"
        return f"normal:{self.a!r},{self.b!r}"


def parse_distribution(text: str, name: str = "value") -> Distribution:
    """``"1.2"`` (fixed), ``"0.9:1.1"`` (uniform) or ``"normal:1,0.05"`` (mean, std)."""
    s = str(text).strip()
    try:
        if s.startswith("normal:"):
            mean, std = (float(v) for v in s[len("normal:") :].split(","))
            return Distribution("normal", mean, std)
        if ":" in s:
            lo, hi = (float(v) for v in s.split(":"))
            return Distribution("uniform", lo, hi)
        return Distribution("fixed", float(s))
    except ValueError:
        pass
    raise InvalidInputError(
        f"{name}: {text!r}; give a value (1.2), a range (0.9:1.1) or a normal law (normal:1,0.05)"
    )


def _nominal() -> dict[str, Distribution]:
    return {name: Distribution("fixed", NOMINAL[name]) for name in PARAMETERS}


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign varies: one Distribution per parameter of ``PARAMETERS``, and the seed."""

    dispersions: dict[str, Distribution] = field(default_factory=_nominal)
    seed: int = 0

    def __post_init__(self) -> None:
        unknown = set(self.dispersions) - set(PARAMETERS)
        if unknown:
            raise InvalidInputError(
                f"campaign: unknown dispersion {sorted(unknown)}; use {', '.join(PARAMETERS)}"
            )
        full = _nominal()
        full.update(self.dispersions)
        for name, dist in full.items():
            lo, _ = dist.bounds()
            if dist.kind != "normal":
                if name in _POSITIVE and lo <= 0.0:
                    raise InvalidInputError(f"{name}: {dist.text()}; a scale must be > 0")
                if name not in _POSITIVE and lo < 0.0:
                    raise InvalidInputError(f"{name}: {dist.text()}; it must be >= 0")
        object.__setattr__(self, "dispersions", full)
        object.__setattr__(self, "seed", int(self.seed))

    @property
    def varying(self) -> tuple[str, ...]:
        return tuple(n for n in PARAMETERS if self.dispersions[n].varies)

    def as_dict(self) -> dict:
        return {"seed": self.seed, **{n: self.dispersions[n].text() for n in PARAMETERS}}

    @classmethod
    def from_dict(cls, data: dict) -> CampaignSpec:
        """From ``as_dict`` output or a campaign file's table (values: numbers or option text)."""
        data = dict(data)
        seed = data.pop("seed", 0)
        dispersions = {}
        for name, value in data.items():
            key = name.replace("-", "_")
            if key not in PARAMETERS:
                raise InvalidInputError(
                    f"campaign: unknown key {name!r}; use seed, {', '.join(PARAMETERS)}"
                )
            if isinstance(value, bool) or not isinstance(value, int | float | str):
                raise InvalidInputError(f"campaign: {name} = {value!r}; give a number or text")
            dispersions[key] = parse_distribution(str(value), name)
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise InvalidInputError(f"campaign: seed = {seed!r}; give an integer")
        return cls(dispersions, seed)


@dataclass(frozen=True)
class CampaignFile:
    """A campaign file's contents: the spec and the optional mission and number of runs."""

    spec: CampaignSpec
    runs: int | None = None
    mission: str | None = None


def parse_campaign_toml(text: str) -> CampaignFile:
    """A campaign file (TOML)::

    runs = 200          # optional
    mission = "missions/box_20m.plan"  # optional
    [dispersions]
    seed = 7
    mass = "0.8:1.2"
    wind = "0:4"
    noise = 1.0
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"campaign file: {exc}") from exc
    unknown = set(data) - {"runs", "mission", "dispersions"}
    if unknown:
        raise InvalidInputError(
            f"campaign file: unknown key {sorted(unknown)}; use runs, mission, [dispersions]"
        )
    runs = data.get("runs")
    if runs is not None and (isinstance(runs, bool) or not isinstance(runs, int) or runs < 1):
        raise InvalidInputError(f"campaign file: runs = {runs!r}; give an integer >= 1")
    mission = data.get("mission")
    if mission is not None and not isinstance(mission, str):
        raise InvalidInputError(f"campaign file: mission = {mission!r}; give a path")
    table = data.get("dispersions", {})
    if not isinstance(table, dict):
        raise InvalidInputError("campaign file: [dispersions] must be a table")
    return CampaignFile(CampaignSpec.from_dict(table), runs, mission)


@dataclass(frozen=True)
class RunDispersion:
    """The values of one run (the columns of its result row, prefixed ``d_``)."""

    run: int
    wind_n_m_s: float
    wind_e_m_s: float
    gust_std_m_s: float
    gust_seed: int
    mass_scale: float
    inertia_scale: float
    motor_constant_scale: float
    motor_lag_s: float
    noise_scale: float

    @property
    def wind_ned_m_s(self) -> tuple[float, float, float]:
        return (self.wind_n_m_s, self.wind_e_m_s, 0.0)

    @property
    def has_wind(self) -> bool:
        return self.wind_n_m_s != 0.0 or self.wind_e_m_s != 0.0 or self.gust_std_m_s > 0.0

    def noise_std(self) -> tuple[float, ...] | None:
        """The 12 per-state standard deviations, or None without noise."""
        if self.noise_scale == 0.0:
            return None
        return tuple(self.noise_scale * s for s in NOISE_STD_1 for _ in range(3))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @classmethod
    def from_dict(cls, row: dict) -> RunDispersion:
        values = {}
        for f in fields(cls):
            if f.name not in row:
                raise InvalidInputError(f"run dispersion: column {f.name!r} missing")
            values[f.name] = int(row[f.name]) if f.type in (int, "int") else float(row[f.name])
        return cls(**values)


def _stream(seed: int, run: int, index: int) -> np.random.Generator:
    return np.random.default_rng([int(seed), int(run), int(index)])


def draw_run(spec: CampaignSpec, run: int) -> RunDispersion:
    """Run ``run``'s values, from its own streams (module docstring)."""
    if isinstance(run, bool) or int(run) != run or run < 0:
        raise InvalidInputError(f"run {run!r}: give a run index >= 0")
    run = int(run)
    value = {}
    for i, name in enumerate(PARAMETERS):
        strict = name in _POSITIVE
        value[name] = spec.dispersions[name].draw(_stream(spec.seed, run, i), 0.0, strict)
    speed = value["wind"]
    if speed != 0.0:
        heading = float(_stream(spec.seed, run, _WIND_DIRECTION).uniform(0.0, 2.0 * math.pi))
        wind_n, wind_e = -speed * math.cos(heading), -speed * math.sin(heading)  # blowing from
    else:
        wind_n = wind_e = 0.0
    gust_seed = int(_stream(spec.seed, run, _GUST_SEED).integers(0, 2**31 - 1))
    return RunDispersion(
        run=run,
        wind_n_m_s=wind_n,
        wind_e_m_s=wind_e,
        gust_std_m_s=value["gust_std"],
        gust_seed=gust_seed,
        mass_scale=value["mass"],
        inertia_scale=value["inertia"],
        motor_constant_scale=value["motor_constant"],
        motor_lag_s=value["motor_lag"],
        noise_scale=value["noise"],
    )


__all__ = [
    "DEFAULT_DISPERSIONS",
    "NOISE_STD_1",
    "NOMINAL",
    "PARAMETERS",
    "CampaignFile",
    "CampaignSpec",
    "Distribution",
    "RunDispersion",
    "draw_run",
    "parse_campaign_toml",
    "parse_distribution",
]
