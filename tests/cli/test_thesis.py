"""`python -m uautopilot thesis` end to end: exit status, the count line, known rows."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.support.common import REPO


@pytest.fixture(scope="module")
def thesis_run() -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "uautopilot", "thesis"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def table_row(stdout: str, quantity: str) -> list[str]:
    """The columns of the one table row whose quantity column equals ``quantity``."""
    rows = [re.split(r"\s{2,}", line.strip()) for line in stdout.splitlines()]
    found = [r for r in rows if len(r) == 7 and r[1] == quantity]
    assert len(found) == 1, f"{len(found)} rows named {quantity!r}"
    return found[0]


@pytest.mark.slow
def test_exits_zero_and_counts_no_failure(thesis_run):
    assert thesis_run.returncode == 0, thesis_run.stderr
    counts = re.findall(r"^(\d+) reproduced, (\d+) failed$", thesis_run.stdout, re.MULTILINE)
    assert len(counts) == 1
    reproduced, failed = (int(c) for c in counts[0])
    assert failed == 0
    assert reproduced >= 50
    assert "FAIL" not in thesis_run.stdout


@pytest.mark.slow
def test_known_rows_appear_with_their_numbers(thesis_run):
    out = thesis_run.stdout
    # ch. 3 case II robust margin, thesis mode: printed 0.4139, recomputed 0.413933
    section, _, thesis, expected, ours, _, verdict = table_row(
        out, "case II margin, thesis mode (alpha box (3.39), A'P+PA<0)"
    )
    assert (section, thesis, expected, verdict) == ("ch3 robust margin", "0.4139", "0.4139", "ok")
    assert float(ours) == pytest.approx(0.4139, abs=1e-3)
    # a corrected typo: the A_c pole's printed minus sign
    row = table_row(out, "A_c pole, real part (3.24)")
    assert row[2] == "-0.6603" and float(row[4]) == pytest.approx(0.66025, abs=5e-5)
    assert row[6] == "ok (thesis typo)"
    # the F-16 alpha row's lambda1 is H[1], not the printed 1
    row = table_row(out, "lambda1 of the alpha row")
    assert float(row[4]) == pytest.approx(-0.045, abs=1e-12) and row[6] == "ok (thesis typo)"
    assert "Notes:" in out
