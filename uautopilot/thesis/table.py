"""The thesis reproduction report: every reproducible number of docs/thesis.md, recomputed.

Each case study in ``uautopilot.thesis.cases`` exposes ``report_rows()``; this module only gathers
them
in chapter order and formats the table. It computes nothing itself.
"""

from __future__ import annotations

import importlib

from uautopilot.thesis.report import ReportRow

#: Case-study modules in thesis chapter order.
CASE_MODULES = (
    "uautopilot.thesis.cases.hammerstein",
    "uautopilot.thesis.cases.hammerstein_robust",
    "uautopilot.thesis.cases.ch4_siso",
    "uautopilot.thesis.cases.f16_case3",
    "uautopilot.thesis.cases.stability",
    "uautopilot.thesis.cases.quadrotor_ch5",
    "uautopilot.thesis.cases.pendulum",
)


def collect_rows(modules: tuple[str, ...] = CASE_MODULES) -> list[ReportRow]:
    """Run every case study and return its rows, in order."""
    rows: list[ReportRow] = []
    for name in modules:
        rows.extend(importlib.import_module(name).report_rows())
    return rows


def _fmt(value: float) -> str:
    if value == 0.0 or 1e-3 <= abs(value) < 1e5:
        return f"{value:.6g}"
    return f"{value:.3e}"


def format_table(rows: list[ReportRow]) -> str:
    """Format rows as a fixed-width text table with a closing count line."""
    header = ("section", "quantity", "thesis", "expected", "ours", "tol", "verdict")
    body = [
        (r.section, r.quantity, r.thesis, _fmt(r.expected), _fmt(r.ours), _fmt(r.tol), r.verdict)
        for r in rows
    ]
    widths = [max(len(str(c)) for c in col) for col in zip(header, *body, strict=True)]
    lines = ["  ".join(str(c).ljust(w) for c, w in zip(header, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(str(c).ljust(w) for c, w in zip(row, widths, strict=True)) for row in body]
    failed = sum(not r.ok for r in rows)
    lines.append("")
    lines.append(f"{len(rows) - failed} reproduced, {failed} failed")
    notes = [f"  [{r.section}] {r.quantity}: {r.note}" for r in rows if r.note]
    if notes:
        lines += ["", "Notes:", *notes]
    return "\n".join(lines)
