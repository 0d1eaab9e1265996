"""MAVProxy's ``fence`` module (1.8.75, the mission-item protocol with MAV_MISSION_TYPE_FENCE)
loads a fence onto our vehicle, lists it back, sees it in SYS_STATUS, and is told why a
crossed polygon is refused (simulator and autopilot as processes, as
tests/peers/test_mavproxy.py)."""

from __future__ import annotations

import re

import pytest

from tests.peers.test_mavproxy import mavproxy  # noqa: F401  (the fixture)
from tests.support.common import HOME
from uautopilot.geodesy import local_to_geodetic

pytestmark = pytest.mark.slow


def fence_file(corners, circle_m: float) -> str:
    """QGC WPL 110 fence items as MAVProxy's loader reads them: an inclusion polygon of the
    (north, east) corners (param1 = vertex count) and an exclusion circle at home."""
    lines = ["QGC WPL 110"]
    for seq, (n, e) in enumerate(corners):
        lat, lon, _ = local_to_geodetic(n, e, 0.0, HOME)
        lines.append(f"{seq}\t0\t0\t5001\t{len(corners)}\t0\t0\t0\t{lat:.7f}\t{lon:.7f}\t0\t1")
    lines.append(
        f"{len(corners)}\t0\t0\t5004\t{circle_m}\t0\t0\t0\t{HOME.lat_deg}\t{HOME.lon_deg}\t0\t1"
    )
    return "\n".join(lines) + "\n"


SQUARE = [(-50.0, -50.0), (50.0, -50.0), (50.0, 50.0), (-50.0, 50.0)]


def test_fence_load_list_and_a_refused_polygon(mavproxy, tmp_path):  # noqa: F811
    mp = mavproxy
    good = tmp_path / "fence.txt"
    good.write_text(fence_file(SQUARE, 10.0))
    mp.send(f"fence load {good}")
    mp.expect(rf"Loaded 5 fence items from {re.escape(str(good))}", 10.0)
    mp.expect(r"Sent all 5 fence items", 10.0)
    mp.expect(r"Got MISSION_ACK: TYPE_FENCE: ACCEPTED", 10.0)
    mp.expect(r"Fence accepted: 2 shapes", 10.0)

    mp.send("fence list")
    mp.expect(r"Requesting 5 fence items", 10.0)
    listed = [mp.expect(r"^(500[14]) 0 (\S+) (\S+) \S+ p1=(\S+)", 10.0) for _ in range(5)]
    assert [m.group(1) for m in listed] == ["5001"] * 4 + ["5004"]
    assert [float(m.group(4)) for m in listed] == [4.0] * 4 + [10.0]
    lat0, lon0, _ = local_to_geodetic(-50.0, -50.0, 0.0, HOME)
    assert float(listed[0].group(2)) == pytest.approx(lat0, abs=2e-7)
    assert float(listed[0].group(3)) == pytest.approx(lon0, abs=2e-7)
    mp.expect(r"Saved fence items to", 10.0)
    # its reading of SYS_STATUS's MAV_SYS_STATUS_GEOFENCE bits (GF_MAX_VER_DIST is a fence
    # from the start), and no breach on the ground
    assert {"fence present", "fence enabled"} <= set(mp.lines)
    assert "fence breach" not in mp.lines

    bow_tie = tmp_path / "bow_tie.txt"
    bow_tie.write_text(fence_file([SQUARE[k] for k in (0, 2, 1, 3)], 10.0))
    mp.send(f"fence load {bow_tie}")
    mp.expect(r"Sent all 5 fence items", 10.0)
    either = r"Got MISSION_ACK: TYPE_FENCE: (?!ACCEPTED)(\w+)|(Fence rejected .*)"
    seen = [mp.expect(either, 10.0) for _ in range(2)]  # the ACK and the reason, either order
    (result,) = [m.group(1) for m in seen if m.group(1)]
    (reason,) = [m.group(2) for m in seen if m.group(2)]
    assert result == "INVALID_PARAM5_X"  # the vertices' x (latitude) is what is wrong
    assert (
        "(previous fence (5 items) kept): wire item 0: fence polygon edges 1-2 and 3-4 "
        "cross; give the vertices in order around the polygon" in reason
    )
    mp.send("fence list")
    mp.expect(r"Requesting 5 fence items", 10.0)  # the first fence is still the vehicle's
