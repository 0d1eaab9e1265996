"""The text summaries of `uautopilot fly` say what the mission did besides flying: the photos
(count and where the first few were taken), the DO_JUMPs taken and the geofence / rally
points loaded (issue 12); the same figures as `--json`, which is unchanged."""

from __future__ import annotations

import json
import math

from tests.support.common import EDWARDS
from uautopilot.cli.main import main
from uautopilot.mission.formats import dump_plan, dump_wpl
from uautopilot.mission.model import (
    DEFAULT_HOME,
    FenceCircle,
    FencePolygon,
    GeoFence,
    MavCmd,
    MavFrame,
    Mission,
    MissionItem,
    RallyPoint,
    ned_to_geodetic,
)

NAN = math.nan
REL = MavFrame.GLOBAL_RELATIVE_ALT


def _wp(seq: int, north: float, east: float, alt: float, home=DEFAULT_HOME) -> MissionItem:
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, home)
    return MissionItem(seq=seq, frame=REL, command=MavCmd.NAV_WAYPOINT, x=lat, y=lon, z=alt)


def _do(seq: int, command: int, p1: float = 0.0, p2: float = 0.0) -> MissionItem:
    return MissionItem(seq=seq, frame=MavFrame.MISSION, command=command, param1=p1, param2=p2)


def _run(capsys, argv: list[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().out


def test_fly_text_shows_photos_jumps_and_the_fence_as_json_has_them(tmp_path, capsys):
    lat, lon, _ = ned_to_geodetic(3.0, 3.0, 0.0, DEFAULT_HOME)
    mission = Mission(
        DEFAULT_HOME,
        (
            MissionItem(seq=1, frame=REL, command=MavCmd.NAV_TAKEOFF, x=NAN, y=NAN, z=5.0),
            _do(2, MavCmd.DO_SET_CAM_TRIGG_DIST, 2.0),  # a photo every 2 m
            _wp(3, 6.0, 0.0, 5.0),
            _wp(4, 6.0, 6.0, 5.0),
            _do(5, MavCmd.DO_JUMP, 3.0, 1.0),  # the two legs once more
            MissionItem(seq=6, frame=REL, command=MavCmd.NAV_LAND, x=NAN, y=NAN, z=0.0),
        ),
        fence=GeoFence(  # the flight inside (it is enforced): a triangle round it, a hole away
            polygons=(
                FencePolygon(((lat - 1e-3, lon - 1e-3), (lat + 1e-3, lon), (lat, lon + 1e-3))),
            ),
            circles=(
                FenceCircle(
                    *ned_to_geodetic(60.0, 0.0, 0.0, DEFAULT_HOME)[:2], 10.0, inclusion=False
                ),
            ),
        ),
        rally_points=(RallyPoint(lat, lon, 10.0),),
    )
    plan = tmp_path / "photos.plan"
    plan.write_text(dump_plan(mission))

    code, text = _run(capsys, ["fly", str(plan)])
    code_json, out = _run(capsys, ["fly", str(plan), "--json"])
    s = json.loads(out)
    assert code == code_json == 0 and s["completed"]
    assert s["jumps"] == [[5, 1]] and s["fence_shapes"] == 2 and s["rally_points"] == 1
    photos = s["photos"]
    assert len(photos) > 3  # so that the text shows the first three and counts the rest
    lines = text.splitlines()
    assert f"  photos                 {len(photos)} (where a camera would have taken them)" in lines
    for ph in photos[:3]:
        where = f"{ph['lat_deg']:.7f}, {ph['lon_deg']:.7f}, {ph['alt_amsl_m']:.1f} m AMSL"
        line = f"    item 2 at {ph['t_s']:.1f} s (distance): {where}"
        assert any(t.startswith(line) for t in lines), line
    assert f"    ... {len(photos) - 3} more (all of them with --json)" in lines
    assert "  jumps taken            item 5 1x" in lines
    assert "  geofence / rally       2 shape(s) / 1 point(s) (loaded, not enforced)" in lines


def test_fly_text_has_no_such_lines_for_a_plain_mission(capsys):
    from tests.support.common import MISSIONS

    code, text = _run(capsys, ["fly", str(MISSIONS / "takeoff_hover_land.waypoints")])
    assert code == 0
    assert "photos" not in text and "jumps" not in text and "geofence" not in text


def test_f16_summary_reports_the_jumps_taken(tmp_path, capsys):
    # two 9 km legs, a jump back to the first waypoint once, then a last leg
    mission = Mission(
        EDWARDS,
        (
            _wp(1, 9000.0, 0.0, 3048.0, EDWARDS),
            _wp(2, 9000.0, 9000.0, 3048.0, EDWARDS),
            _do(3, MavCmd.DO_JUMP, 1.0, 1.0),
            _wp(4, 0.0, 9000.0, 3048.0, EDWARDS),
        ),
    )
    path = tmp_path / "jump.waypoints"
    path.write_text(dump_wpl(mission))
    code, text = _run(capsys, ["fly", "--vehicle", "f16", str(path)])
    assert code == 0, text
    assert "  jumps taken            item 3 1x" in text.splitlines()
    code, out = _run(capsys, ["fly", "--vehicle", "f16", str(path), "--json"])
    s = json.loads(out)
    assert s["completed"] and s["jumps"] == [[3, 1]]
    assert s["waypoints_reached"] == s["waypoints_total"] == 3  # repeats count once
