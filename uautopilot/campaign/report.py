"""The statistics of a campaign's results (pure: arrays in, a report out).

``summarise(columns)`` takes the result table as a dict of equal-length arrays (the Parquet
file's columns: ``completed``, the metric columns, ``run`` and the dispersion columns) and
returns a :class:`CampaignReport`: the completion rate with its Wilson score interval,
percentiles of each metric over the runs that have it, and the worst runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import InvalidInputError

#: z of the two-sided 95 % normal quantile
Z_95 = 1.959963984540054
#: the metrics the report gives percentiles of (column, label, unit, factor for display)
METRICS = (
    ("cross_track_rms_m", "cross-track RMS", "m", 1.0),
    ("cross_track_max_m", "cross-track max", "m", 1.0),
    ("max_tilt_deg", "max tilt", "deg", 1.0),
    ("saturation_share", "motor saturation", "% steps", 100.0),
    ("flight_time_s", "flight time", "s", 1.0),
)
PERCENTILES = (50.0, 90.0, 95.0, 99.0, 100.0)
#: dispersion columns shown for the worst runs
DISPERSION_COLUMNS = (
    "mass_scale",
    "inertia_scale",
    "motor_constant_scale",
    "motor_lag_s",
    "wind_n_m_s",
    "wind_e_m_s",
    "gust_std_m_s",
    "noise_scale",
)


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927): the centre
    (k + z^2/2) / (n + z^2), half width z sqrt(k (n - k) / n + z^2 / 4) / (n + z^2).
    It stays inside [0, 1] and is not degenerate at k = 0 or k = n."""
    if n <= 0 or not 0 <= successes <= n:
        raise InvalidInputError(f"wilson_interval: {successes} of {n}; need 0 <= k <= n, n > 0")
    k = float(successes)
    z2 = z * z
    centre = (k + z2 / 2.0) / (n + z2)
    half = z * math.sqrt(k * (n - k) / n + z2 / 4.0) / (n + z2)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class MetricStats:
    column: str
    label: str
    unit: str
    count: int  # runs with a finite value
    mean: float
    percentiles: dict[float, float]


@dataclass(frozen=True)
class CampaignReport:
    runs: int
    completed: int
    completion_rate: float
    completion_ci95: tuple[float, float]
    metrics: tuple[MetricStats, ...]
    worst: tuple[dict, ...]  # failures first, then by cross-track max, then tilt
    reasons: dict[str, int]  # failure reason -> count

    def as_dict(self) -> dict:
        def clean(v):
            return None if isinstance(v, float) and not math.isfinite(v) else v

        return {
            "runs": self.runs,
            "completed": self.completed,
            "completion_rate": self.completion_rate,
            "completion_ci95": list(self.completion_ci95),
            "metrics": {
                m.column: {
                    "label": m.label,
                    "unit": m.unit,
                    "count": m.count,
                    "mean": clean(m.mean),
                    "percentiles": {f"p{p:g}": clean(v) for p, v in m.percentiles.items()},
                }
                for m in self.metrics
            },
            "worst": [{k: clean(v) for k, v in w.items()} for w in self.worst],
            "failure_reasons": dict(self.reasons),
        }


def summarise(columns: dict, worst: int = 5) -> CampaignReport:
    """The report of a result table (module docstring); ``worst``: how many worst runs."""
    if "completed" not in columns or "run" not in columns:
        raise InvalidInputError("campaign results: the columns 'run' and 'completed' are needed")
    completed = np.asarray(columns["completed"], dtype=bool)
    n = int(completed.size)
    if n == 0:
        raise InvalidInputError("campaign results: no runs")
    k = int(completed.sum())
    stats = []
    for column, label, unit, factor in METRICS:
        values = np.asarray(columns.get(column, np.full(n, np.nan)), dtype=float) * factor
        finite = values[np.isfinite(values)]
        pct = {p: float(np.percentile(finite, p)) if finite.size else math.nan for p in PERCENTILES}
        mean = float(finite.mean()) if finite.size else math.nan
        stats.append(MetricStats(column, label, unit, int(finite.size), mean, pct))
    order = _worst_order(columns, completed)
    rows = []
    for i in order[:worst]:
        row = {"run": int(columns["run"][i]), "completed": bool(completed[i])}
        for name in ("reason", "cross_track_max_m", "max_tilt_deg", "saturation_share"):
            if name in columns:
                v = columns[name][i]
                row[name] = v if isinstance(v, str) else float(v)
        for name in DISPERSION_COLUMNS:
            if name in columns:
                row[name] = float(columns[name][i])
        rows.append(row)
    reasons: dict[str, int] = {}
    if "reason" in columns:
        for i in np.flatnonzero(~completed):
            r = str(columns["reason"][i])
            reasons[r] = reasons.get(r, 0) + 1
    return CampaignReport(n, k, k / n, wilson_interval(k, n), tuple(stats), tuple(rows), reasons)


def _worst_order(columns: dict, completed: np.ndarray) -> np.ndarray:
    n = completed.size

    def col(name):
        v = np.asarray(columns.get(name, np.zeros(n)), dtype=float)
        return np.where(np.isfinite(v), v, np.inf)

    # np.lexsort sorts by the last key first: failures, then cross-track max, then tilt (desc)
    return np.lexsort((-col("max_tilt_deg"), -col("cross_track_max_m"), completed))


def format_report(report: CampaignReport) -> str:
    """The terminal table."""
    lo, hi = report.completion_ci95
    lines = [
        f"completed {report.completed} / {report.runs} runs: {100 * report.completion_rate:.1f} %"
        f" (95 % Wilson interval {100 * lo:.1f} .. {100 * hi:.1f} %)"
    ]
    for reason, count in sorted(report.reasons.items(), key=lambda kv: -kv[1]):
        lines.append(f"  not completed: {count} x {reason}")
    head = "  ".join(f"{'p' + format(p, 'g'):>9}" for p in PERCENTILES)
    lines.append(f"{'metric':<28}{'mean':>9}  {head}")
    for m in report.metrics:
        values = "  ".join(f"{m.percentiles[p]:9.4g}" for p in PERCENTILES)
        lines.append(f"{m.label + ' (' + m.unit + ')':<28}{m.mean:9.4g}  {values}")
    if report.worst:
        lines.append("worst runs (re-fly: uautopilot fly MISSION --from-campaign FILE --run K):")
        for w in report.worst:
            disp = ", ".join(
                f"{k.replace('_scale', '')} {w[k]:.3g}"
                for k in DISPERSION_COLUMNS
                if k in w and w[k] != (1.0 if k.endswith("_scale") and k != "noise_scale" else 0.0)
            )
            state = "ok" if w["completed"] else "FAILED"
            lines.append(
                f"  run {w['run']:>5} {state:<6} cross-track max "
                f"{w.get('cross_track_max_m', math.nan):.3g} m, tilt "
                f"{w.get('max_tilt_deg', math.nan):.3g} deg; {w.get('reason', '')}"
                + (f"; {disp}" if disp else "")
            )
    return "\n".join(lines)


__all__ = [
    "METRICS",
    "PERCENTILES",
    "CampaignReport",
    "MetricStats",
    "format_report",
    "summarise",
    "wilson_interval",
]
