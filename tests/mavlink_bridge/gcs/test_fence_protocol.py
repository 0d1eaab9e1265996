"""The fence (mission type 1) and rally (2) lists over the mission protocol, against a
pymavlink peer: upload, download, clear, the double buffer, refusals, and a mission outside
the fence refused at upload."""

from __future__ import annotations

import math

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.mission_protocol import MissionProtocol
from tests.mavlink_bridge.gcs.test_mission_protocol import (
    final_ack,
    item_int,
    of_type,
    send,
    texts,
    tick,
    upload,
)
from tests.support.common import HOME
from tests.support.wire import GCS, MAVSDK
from uautopilot.mission.model import FenceCircle, MavMissionResult

FENCE, RALLY = mavlink.MAV_MISSION_TYPE_FENCE, mavlink.MAV_MISSION_TYPE_RALLY
DLAT = 100.0 / 111_200.0  # ~100 m of latitude
DLON = DLAT / math.cos(math.radians(HOME.lat_deg))


def fence_item(seq, command, param1, lat, lon, kind=FENCE):
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, 0, command, 0, 1, param1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0, kind
    )


def square(half=2.0, command=5001):
    """A square inclusion polygon of side 2 * half * 100 m around home, as 4 vertices."""
    lat, lon = HOME.lat_deg, HOME.lon_deg
    corners = [(-1, -1), (1, -1), (1, 1), (-1, 1)]
    return [
        fence_item(k, command, 4, lat + a * half * DLAT, lon + b * half * DLON)
        for k, (a, b) in enumerate(corners)
    ]


def upload_list(proto, items, kind, src=MAVSDK):
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, len(items), kind), src)
    sent = list(out)
    for expected, item in enumerate(items):
        (request,) = of_type(out, "MISSION_REQUEST_INT")
        assert (request.seq, request.mission_type) == (expected, kind)
        out = send(proto, item, src)
        sent += out
    return sent


def download_list(proto, kind, src=MAVSDK):
    (count,) = send(proto, mavlink.MAVLink_mission_request_list_message(1, 1, kind), src)
    assert count.mission_type == kind
    got = []
    for seq in range(count.count):
        (item,) = send(proto, mavlink.MAVLink_mission_request_int_message(1, 1, seq, kind), src)
        assert (item.seq, item.mission_type) == (seq, kind)
        got.append(item)
    return got


def test_fence_upload_download_and_clear():
    proto = MissionProtocol(home=HOME)
    circle = fence_item(4, 5004, 30.0, HOME.lat_deg + DLAT, HOME.lon_deg)
    out = upload_list(proto, [*square(), circle], FENCE)
    ack = final_ack(out)
    assert (ack.type, ack.mission_type) == (MavMissionResult.ACCEPTED, FENCE)
    assert "Fence accepted: 2 shapes" in texts(out)
    fence = proto.fence
    assert len(fence.polygons) == 1 and fence.polygons[0].inclusion
    lat_e7 = round((HOME.lat_deg + DLAT) * 1e7) / 1e7  # what the wire carries
    assert fence.circles == (FenceCircle(lat_e7, HOME.lon_deg, 30.0, False),)
    assert proto.fence_version == 1 and proto.mission_version == 0  # the mission untouched
    got = download_list(proto, FENCE)
    sent = [*square(), circle]
    assert [(m.command, m.param1, m.x, m.y) for m in got] == [
        (m.command, m.param1, m.x, m.y) for m in sent
    ]
    ack = final_ack(send(proto, mavlink.MAVLink_mission_clear_all_message(1, 1, FENCE)))
    assert (ack.type, ack.mission_type) == (MavMissionResult.ACCEPTED, FENCE)
    assert proto.fence.shapes == 0 and proto.fence_version == 2
    assert download_list(proto, FENCE) == []


def test_a_fence_takes_effect_only_when_its_upload_completes():
    proto = MissionProtocol(home=HOME)
    upload_list(proto, square(), FENCE)
    first = proto.fence
    # a second fence, interrupted after 2 of 4 vertices: the first stays active throughout
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 4, FENCE), MAVSDK)
    for item in square(half=5.0)[:2]:
        assert proto.fence == first
        out = send(proto, item, MAVSDK)
    assert of_type(out, "MISSION_REQUEST_INT")[0].seq == 2
    msgs = []
    for now in (1.0, 2.0, 3.0, 4.0, 5.0, 6.0):
        msgs += tick(proto, now)
    ack = final_ack(msgs)
    assert (ack.type, ack.mission_type) == (MavMissionResult.OPERATION_CANCELLED, FENCE)
    assert "Fence upload timed out (previous fence (4 items) kept)" in texts(msgs)
    assert proto.fence == first and proto.fence_version == 1


def test_bad_fences_are_refused_naming_the_item_and_the_old_one_stays():
    proto = MissionProtocol(home=HOME)
    upload_list(proto, square(), FENCE)
    lat, lon = HOME.lat_deg, HOME.lon_deg
    cases = {
        "a two-vertex polygon": (
            [fence_item(0, 5001, 2, lat, lon), fence_item(1, 5001, 2, lat + DLAT, lon)],
            "vertex count (>= 3)",
        ),
        "counts that disagree": (
            [*square()[:3], fence_item(3, 5001, 5, lat, lon + DLON)],
            "every vertex of a polygon repeats its kind and count",
        ),
        "a polygon cut short": (square()[:3], "but the fence ends after 3"),
        "a bow tie": (
            [square()[k] for k in (0, 2, 1, 3)],
            "cross; give the vertices in order around the polygon",
        ),
        "a waypoint in the fence": (
            [fence_item(0, 16, 0, lat, lon)],
            "is not a fence item",
        ),
        "a zero radius": ([fence_item(0, 5003, 0.0, lat, lon)], "radius > 0 m"),
    }
    for name, (items, words) in cases.items():
        items = [
            fence_item(k, m.command, m.param1, m.x / 1e7, m.y / 1e7) for k, m in enumerate(items)
        ]
        out = upload_list(proto, items, FENCE) if len(items) > 1 else None
        if out is None:
            out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 1, FENCE), MAVSDK)
            out = send(proto, items[0], MAVSDK)
        ack = final_ack(out)
        assert ack.type != MavMissionResult.ACCEPTED and ack.mission_type == FENCE, name
        assert words in texts(out) and "Fence rejected (previous fence (4 items) kept)" in texts(
            out
        ), (name, texts(out))
        assert proto.fence_version == 1 and len(proto.fence.polygons) == 1, name


def test_a_mission_outside_the_fence_is_denied_naming_the_item():
    proto = MissionProtocol(home=HOME)
    upload_list(proto, square(half=2.0), FENCE)  # 400 m square around home
    lat, lon = HOME.lat_deg, HOME.lon_deg
    inside = [
        item_int(0, 6, 22, lat, lon, 10.0),
        item_int(1, 6, 16, lat + DLAT, lon, 10.0),
    ]
    assert final_ack(upload(proto, inside)).type == MavMissionResult.ACCEPTED
    outside = [*inside, item_int(2, 6, 16, lat + 3 * DLAT, lon, 10.0)]
    out = upload(proto, outside)
    assert final_ack(out).type == MavMissionResult.DENIED
    assert (
        "item 3 (MAV_CMD_NAV_WAYPOINT (16)) is outside the geofence: outside inclusion "
        "polygon 1" in texts(out)
    )
    assert proto.item_count == 2  # the accepted mission stays
    # without the fence the same mission goes up
    send(proto, mavlink.MAVLink_mission_clear_all_message(1, 1, FENCE))
    assert final_ack(upload(proto, outside)).type == MavMissionResult.ACCEPTED


def test_rally_points_upload_download_and_clear_all():
    proto = MissionProtocol(home=HOME)
    lat, lon = HOME.lat_deg, HOME.lon_deg
    points = [
        mavlink.MAVLink_mission_item_int_message(
            1,
            1,
            k,
            6,
            5100,
            0,
            1,
            0,
            0,
            0,
            0,
            round((lat + k * DLAT) * 1e7),
            round(lon * 1e7),
            15.0,
            RALLY,
        )
        for k in range(2)
    ]
    ack = final_ack(upload_list(proto, points, RALLY))
    assert (ack.type, ack.mission_type) == (MavMissionResult.ACCEPTED, RALLY)
    assert [round(p.lat_deg, 7) for p in proto.rally_points] == [lat, round(lat + DLAT, 7)]
    assert [p.alt_m for p in proto.rally_points] == [15.0, 15.0]
    assert [m.z for m in download_list(proto, RALLY)] == [15.0, 15.0]
    upload_list(proto, square(), FENCE)
    all_types = mavlink.MAV_MISSION_TYPE_ALL
    send(proto, mavlink.MAVLink_mission_clear_all_message(1, 1, all_types))
    assert proto.rally_points == () and proto.fence.shapes == 0
    # a fence vertex is no rally point
    wrong = fence_item(0, 5001, 4, lat, lon, kind=RALLY)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 1, RALLY), MAVSDK)
    out = send(proto, wrong, MAVSDK)
    assert final_ack(out).type == MavMissionResult.UNSUPPORTED
    assert "is not a rally point" in texts(out)


def test_one_upload_at_a_time_across_types():
    proto = MissionProtocol(home=HOME)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 4, FENCE), MAVSDK)
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 2, RALLY), GCS)
    ack = final_ack(out)
    assert (ack.type, ack.mission_type) == (MavMissionResult.DENIED, RALLY)
    assert "is uploading" in texts(out)
    assert proto.upload_in_progress
