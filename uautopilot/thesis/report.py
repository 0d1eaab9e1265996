"""Rows of the thesis reproduction report: quantity, thesis value, our value, verdict."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ReportRow:
    """One reproduced number.

    ``thesis`` is the value as printed in the thesis (text, since some are typos or ranges);
    ``expected`` is the corrected value docs/thesis.md gives, ``tol`` its absolute tolerance;
    ``ours`` is what the code computed. ``note`` says where it comes from and any correction.
    """

    section: str
    quantity: str
    thesis: str
    expected: float
    ours: float
    tol: float
    note: str = ""

    @property
    def ok(self) -> bool:
        return math.isfinite(self.ours) and abs(self.ours - self.expected) <= self.tol

    @property
    def verdict(self) -> str:
        if not self.ok:
            return "FAIL"
        try:
            printed = float(self.thesis)
        except ValueError:
            return "ok"
        return "ok" if abs(printed - self.expected) <= self.tol else "ok (thesis typo)"
