"""``fly`` and ``sitl`` agree on a 5,000-item mission: both refuse it, naming the one limit
(``uautopilot.mission.feasibility.MAX_MISSION_ITEMS``; before, ``fly`` flew it and ``sitl``'s
upload was refused at 500)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from tests.support.common import HOME
from uautopilot.mission.feasibility import MAX_MISSION_ITEMS


def _wpl(n: int) -> str:
    lines = ["QGC WPL 110", f"0\t1\t0\t16\t0\t0\t0\t0\t{HOME.lat_deg}\t{HOME.lon_deg}\t488\t1"]
    lines.append(f"1\t0\t3\t22\t0\t0\t0\tnan\t{HOME.lat_deg}\t{HOME.lon_deg}\t5\t1")
    for k in range(2, n + 1):  # hops of ~1 m north and back
        lat = HOME.lat_deg + (k % 2) * 1e-5
        lines.append(f"{k}\t0\t3\t16\t0\t0\t0\tnan\t{lat:.7f}\t{HOME.lon_deg}\t5\t1")
    return "\n".join(lines) + "\n"


@pytest.mark.slow
@pytest.mark.parametrize("command", ["fly", "sitl"])
def test_a_5000_item_mission_is_refused_by_fly_and_sitl_alike(command, tmp_path):
    path = tmp_path / "big.waypoints"
    path.write_text(_wpl(5000))
    out = subprocess.run(
        [sys.executable, "-m", "uautopilot", command, str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode != 0, out.stdout
    said = out.stderr + out.stdout
    assert f"at most {MAX_MISSION_ITEMS}" in said, said[-2000:]
