"""The reproduction table's verdict logic."""

import math

from uautopilot.thesis.report import ReportRow
from uautopilot.thesis.table import format_table


def _row(thesis, expected, ours, tol):
    return ReportRow("s", "q", thesis, expected, ours, tol)


def test_within_tolerance_is_ok_and_printed_value_agrees():
    assert _row("0.4139", 0.4139, 0.41395, 1e-3).verdict == "ok"


def test_printed_typo_is_flagged_when_our_value_matches_the_correction():
    row = _row("1.1239", 1.1164, 1.1170, 0.011164 * 0.5)
    assert row.ok and row.verdict == "ok (thesis typo)"


def test_outside_tolerance_or_nan_fails():
    assert _row("0.5", 0.5, 0.51, 1e-3).verdict == "FAIL"
    assert not _row("0.5", 0.5, math.nan, 1e-3).ok


def test_table_counts_failures():
    text = format_table([_row("1", 1.0, 1.0, 1e-9), _row("2", 2.0, 3.0, 1e-9)])
    assert text.splitlines()[-1] == "1 reproduced, 1 failed" or "1 reproduced, 1 failed" in text
