"""Mission protocol, vehicle side: driven with real MAVLink frames (packed and parsed), no sockets.

Every message a test sends is packed by a pymavlink MAVLink(srcSystem, srcComponent) and parsed
back, so the vehicle sees real sender ids; every message the vehicle returns is packed and parsed
too, so it must be a valid MAVLink 2 frame.
"""

import math
import random
import struct

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.mission_protocol import INT32_MAX, MissionProtocol, WireItem, statustext
from tests.support.common import HOME
from tests.support.wire import MAVSDK, VEHICLE, wire
from uautopilot.mission.formats import parse_wpl
from uautopilot.mission.model import HomePosition, MavMissionResult, MissionItem

MAVPROXY = (255, 230)


def send(proto, msg, src=MAVSDK, now=0.0):
    """Deliver a ground-station message; return the vehicle's replies as parsed frames."""
    return [wire(out, VEHICLE) for out in proto.handle(wire(msg, src), ("127.0.0.1", 14550), now)]


def tick(proto, now):
    return [wire(out, VEHICLE) for out in proto.tick(now, now)]


def of_type(msgs, kind):
    return [m for m in msgs if m.get_type() == kind]


def texts(msgs):
    """The STATUSTEXTs in ``msgs``, chunks joined (by id), texts separated by " | "."""
    out = []
    for m in of_type(msgs, "STATUSTEXT"):
        if m.id != 0 and m.chunk_seq > 0:
            out[-1] += m.text
        else:
            out.append(m.text)
    return " | ".join(out)


def item_int(seq, frame, command, lat, lon, alt, params=(0.0, 0.0, 0.0, math.nan), current=0):
    """A MISSION_ITEM_INT as MAVSDK builds it (lat/lon in degrees here, degE7 on the wire)."""
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, current, 1, *params, round(lat * 1e7), round(lon * 1e7), alt, 0
    )


def px4_mission(n=5):
    """n items in PX4 numbering: takeoff, waypoints, a speed change, RTL (wire seq 0..n-1)."""
    lat, lon = HOME.lat_deg, HOME.lon_deg
    items = [item_int(0, 6, 22, lat, lon, 10.0, current=1)]
    for k in range(1, n - 1):
        if k == 2:
            items.append(
                mavlink.MAVLink_mission_item_int_message(
                    1, 1, k, 2, 178, 0, 1, 1.0, 3.0, -1.0, 0.0, 0, 0, 0.0, 0
                )
            )
        else:
            items.append(
                item_int(k, 6, 16, lat + 1e-4 * k, lon + 2e-4 * k, 10.0 + k, (0, 1.5, 0, math.nan))
            )
    items.append(
        mavlink.MAVLink_mission_item_int_message(1, 1, n - 1, 2, 20, 0, 1, *[0.0] * 4, 0, 0, 0.0, 0)
    )
    return items


# A QGC WPL 110 file as MAVProxy's `wp save` writes it (%f), 5 items after home.
WPL = (
    "QGC WPL 110\n"
    "0\t1\t0\t16\t0.000000\t0.000000\t0.000000\t0.000000\t47.397742\t8.545594\t488.000000\t1\n"
    "1\t0\t3\t22\t0.000000\t0.000000\t0.000000\tnan\t47.397742\t8.545594\t10.000000\t1\n"
    "2\t0\t3\t16\t0.000000\t1.500000\t0.000000\tnan\t47.397842\t8.545794\t10.000000\t1\n"
    "3\t0\t2\t178\t1.000000\t3.000000\t-1.000000\t0.000000\t0.000000\t0.000000\t0.000000\t1\n"
    "4\t0\t3\t16\t2.000000\t1.500000\t0.000000\t90.000000\t47.397942\t8.545994\t12.500000\t1\n"
    "5\t0\t3\t21\t0.000000\t0.000000\t0.000000\tnan\t47.397942\t8.545994\t0.000000\t1\n"
)

_LOCATION_COMMANDS = {16, 17, 19, 21, 22}


def mavproxy_items(text):
    """What MAVProxy's `wp load` sends: every line (home included) as MISSION_ITEM_INT, lat/lon
    converted with int(deg * 1e7) for commands with a location (its wp_to_mission_item_int)."""
    out = []
    for line in text.splitlines()[1:]:
        a = line.split()
        command, frame = int(a[3]), int(a[2])
        x, y = float(a[8]), float(a[9])
        if command in _LOCATION_COMMANDS:
            x, y = int(x * 1e7), int(y * 1e7)
        params = [float(v) for v in a[4:8]]
        out.append(
            mavlink.MAVLink_mission_item_int_message(
                1,
                0,
                int(a[0]),
                frame,
                command,
                int(a[1]),
                int(a[11]),
                *params,
                int(x),
                int(y),
                float(a[10]),
                0,
            )
        )
    return out


def mavproxy_save(downloaded):
    """MAVProxy's `wp save`: MISSION_ITEM_INT -> degrees (x * 1e-7 for location commands) and
    pymavlink's MAVWPLoader.save format."""
    lines = ["QGC WPL 110"]
    for m in downloaded:
        x, y = (m.x * 1.0e-7, m.y * 1.0e-7) if m.command in _LOCATION_COMMANDS else (m.x, m.y)
        lines.append(
            "%u\t%u\t%u\t%u\t%f\t%f\t%f\t%f\t%f\t%f\t%f\t%u"  # noqa: UP031 (pymavlink's own)
            % (m.seq, m.current, m.frame, m.command, m.param1, m.param2, m.param3, m.param4,
               x, y, m.z, m.autocontinue)
        )  # fmt: skip
    return "\n".join(lines) + "\n"


def fields_of(m):
    """The MISSION_ITEM_INT fields that must round-trip, floats as their float32 bits."""
    f32 = [struct.pack("<f", getattr(m, k)) for k in ("param1", "param2", "param3", "param4", "z")]
    return (m.seq, m.frame, m.command, m.current, m.autocontinue, m.x, m.y, *f32, m.mission_type)


def sent_fields(items, src=MAVSDK):
    return [fields_of(wire(m, src)) for m in items]


def upload(proto, items, src=MAVSDK, now=0.0):
    """A well-behaved client: MISSION_COUNT, then each item when (and only when) requested.

    Checks the vehicle asks with MISSION_REQUEST_INT, in order, addressed to the client.
    Returns every message the vehicle sent.
    """
    sent = []
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, len(items), 0), src, now)
    sent += out
    for expected in range(len(items)):
        requests = of_type(out, "MISSION_REQUEST_INT")
        assert [r.seq for r in requests] == [expected], out
        assert (requests[0].target_system, requests[0].target_component) == src
        assert not of_type(out, "MISSION_REQUEST")
        out = send(proto, items[expected], src, now)
        sent += out
    return sent


def download(proto, src=MAVSDK, legacy=False):
    out = send(proto, mavlink.MAVLink_mission_request_list_message(1, 1, 0), src)
    (count,) = of_type(out, "MISSION_COUNT")
    assert (count.target_system, count.target_component) == src
    got = []
    for seq in range(count.count):
        if legacy:
            req = mavlink.MAVLink_mission_request_message(1, 1, seq, 0)
        else:
            req = mavlink.MAVLink_mission_request_int_message(1, 1, seq, 0)
        (item,) = send(proto, req, src)
        assert item.get_type() == "MISSION_ITEM_INT" and item.seq == seq
        assert (item.target_system, item.target_component) == src
        got.append(item)
    return got


def final_ack(msgs):
    (ack,) = of_type(msgs, "MISSION_ACK")
    return ack


# ---------------------------------------------------------------------------------------------


def test_px4_numbered_upload_of_five_items_becomes_items_1_to_5():
    proto = MissionProtocol(home=HOME)
    items = px4_mission(5)
    out = upload(proto, items)
    ack = final_ack(out)
    assert (ack.type, ack.mission_type) == (MavMissionResult.ACCEPTED, 0)
    assert (ack.target_system, ack.target_component) == MAVSDK
    mission = proto.active_mission
    assert mission is not None and mission.home == HOME
    assert [it.seq for it in mission.items] == [1, 2, 3, 4, 5]
    assert [it.command for it in mission.items] == [22, 16, 178, 16, 20]
    first = mission.items[0]
    assert first.frame == 6 and first.x == 473977420 / 1e7 and first.z == 10.0
    assert math.isnan(first.param4)
    assert proto.mission_version == 1 and not proto.has_home_item
    assert [proto.to_wire_seq(s) for s in (1, 5)] == [0, 4]
    assert [proto.from_wire_seq(w) for w in (0, 4)] == [1, 5]


def test_mavproxy_numbered_upload_takes_wire_item_0_as_home_and_keeps_the_vehicle_home():
    vehicle_home = HomePosition(lat_deg=47.3975, lon_deg=8.5455, alt_amsl_m=490.0)
    proto = MissionProtocol(home=vehicle_home)
    out = upload(proto, mavproxy_items(WPL), MAVPROXY)
    assert final_ack(out).type == MavMissionResult.ACCEPTED
    assert proto.has_home_item
    mission = proto.active_mission
    assert mission.home == vehicle_home  # not the file's home line
    # the same items as the file parsed by our own WPL reader (seq 1..5, same numbers)
    assert mission.items == parse_wpl(WPL).items
    assert [proto.to_wire_seq(s) for s in (1, 5)] == [1, 5]
    assert proto.wire_count == 6 and proto.item_count == 5


def test_mavproxy_wp_load_then_wp_save_gives_back_the_same_file():
    proto = MissionProtocol(home=HOME)
    upload(proto, mavproxy_items(WPL), MAVPROXY)
    assert mavproxy_save(download(proto, MAVPROXY)) == WPL


def test_download_gives_back_exactly_what_was_uploaded_px4_numbering():
    proto = MissionProtocol(home=HOME)
    items = px4_mission(5)
    upload(proto, items)
    for legacy in (False, True):  # MISSION_REQUEST is answered with MISSION_ITEM_INT too
        got = download(proto, legacy=legacy)
        assert [fields_of(m) for m in got] == sent_fields(items)


def test_download_that_ends_without_an_ack_leaves_nothing_pending():
    proto = MissionProtocol(home=HOME)
    upload(proto, px4_mission(5))
    # MAVProxy asks for several items at once and sends no final MISSION_ACK
    out = send(proto, mavlink.MAVLink_mission_request_list_message(1, 0, 0), MAVPROXY)
    assert of_type(out, "MISSION_COUNT")[0].count == 5
    for seq in range(5):
        send(proto, mavlink.MAVLink_mission_request_int_message(1, 0, seq, 0), MAVPROXY)
    assert not proto.upload_in_progress
    assert tick(proto, 100.0) == []
    # a request past the end is an INVALID_SEQUENCE, addressed to the asker
    (ack,) = send(proto, mavlink.MAVLink_mission_request_int_message(1, 1, 5, 0))
    assert ack.get_type() == "MISSION_ACK" and ack.type == MavMissionResult.INVALID_SEQUENCE
    # the client's final ACK of a download is taken silently
    assert send(proto, mavlink.MAVLink_mission_ack_message(1, 1, 0, 0)) == []


class LossyClient:
    """A MAVSDK-like uploader over a link that drops frames both ways.

    Sends an item only when it is requested; resends MISSION_COUNT if no request came within
    0.5 s; resends the last item if no MISSION_ACK came within 0.5 s of sending it.
    """

    def __init__(self, proto, items, rng, drop):
        self.proto, self.items, self.rng, self.drop = proto, items, rng, drop
        self.acks, self.requests, self.dropped = [], [], 0
        self.got_request = False
        self.last_sent = None
        self.deadline = 0.0

    def _to_vehicle(self, msg, now):
        if self.rng.random() < self.drop:
            self.dropped += 1
            return
        for out in self.proto.handle(wire(msg, MAVSDK), ("127.0.0.1", 14540), now):
            self._from_vehicle(wire(out, VEHICLE), now)

    def _from_vehicle(self, msg, now):
        if self.rng.random() < self.drop:
            self.dropped += 1
            return
        if msg.get_type() == "MISSION_REQUEST_INT":
            self.requests.append(msg.seq)
            self.got_request = True
            self.last_sent = msg.seq
            self.deadline = now + 0.5
            self._to_vehicle(self.items[msg.seq], now)
        elif msg.get_type() == "MISSION_ACK":
            self.acks.append(msg.type)

    def run(self, t_end=20.0, dt=0.02):
        now = 0.0
        self._to_vehicle(mavlink.MAVLink_mission_count_message(1, 1, len(self.items), 0), now)
        self.deadline = 0.5
        while now < t_end and not self.acks:
            now += dt
            for out in self.proto.tick(now, now):
                self._from_vehicle(wire(out, VEHICLE), now)
            if not self.acks and now >= self.deadline:
                self.deadline = now + 0.5
                if not self.got_request:
                    count = mavlink.MAVLink_mission_count_message(1, 1, len(self.items), 0)
                    self._to_vehicle(count, now)
                elif self.last_sent == len(self.items) - 1:
                    self._to_vehicle(self.items[-1], now)
        return now


def test_upload_over_a_link_losing_5_percent_each_way_completes():
    items = px4_mission(8)
    dropped = 0
    for seed in range(25):
        proto = MissionProtocol(home=HOME)
        client = LossyClient(proto, items, random.Random(seed), 0.05)
        client.run()
        dropped += client.dropped
        assert client.acks == [MavMissionResult.ACCEPTED], seed
        assert proto.item_count == 8 and proto.mission_version == 1
        assert [fields_of(m) for m in download(proto)] == sent_fields(items)
        # requests come in order, never ahead of the client, at most 5 per item (MAVSDK's limit)
        assert client.requests == sorted(client.requests)
        assert max(client.requests.count(s) for s in set(client.requests)) <= 5
    assert dropped >= 20  # the loss really happened


def test_upload_cut_off_halfway_keeps_the_previous_mission_and_says_so():
    proto = MissionProtocol(home=HOME)
    upload(proto, px4_mission(3))
    before = proto.active_mission
    version = proto.mission_version
    new = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0), now=10.0)
    send(proto, new[0], now=10.0)
    send(proto, new[1], now=10.0)  # then the client goes silent
    seen = []
    now = 10.0
    while now < 14.0:
        now += 0.01
        seen += [(now, m) for m in tick(proto, now)]
    requests = [(t, m.seq) for t, m in seen if m.get_type() == "MISSION_REQUEST_INT"]
    assert [s for _, s in requests] == [2, 2, 2, 2]  # 4 re-requests after the first: 5 in all
    (t_ack, ack) = next((t, m) for t, m in seen if m.get_type() == "MISSION_ACK")
    assert ack.type == MavMissionResult.OPERATION_CANCELLED
    assert t_ack - 10.0 < 2.5  # before MAVSDK gives up on its side
    msgs = [m for _, m in seen]
    assert "timed out" in texts(msgs) and "previous mission (3 items) kept" in texts(msgs)
    assert proto.active_mission == before and proto.mission_version == version
    assert not proto.upload_in_progress
    # the late items of the abandoned upload change nothing
    assert send(proto, new[2], now=20.0) == []
    assert proto.active_mission == before


def _with(msg, **changes):
    values = {name: getattr(msg, name) for name in msg.get_fieldnames()}
    values.update(changes)
    return type(msg)(**values)


@pytest.mark.parametrize(
    ("changes", "result", "words"),
    [
        ({"frame": 7}, MavMissionResult.UNSUPPORTED_FRAME, "frame"),
        ({"command": 999}, MavMissionResult.UNSUPPORTED, "command 999"),
        ({"x": 1230000000}, MavMissionResult.INVALID_PARAM5_X, "latitude 123"),
        ({"y": -2000000000}, MavMissionResult.INVALID_PARAM6_Y, "longitude -200"),
        ({"z": math.nan}, MavMissionResult.INVALID_PARAM7, "altitude"),
        ({"param2": -1.0}, MavMissionResult.INVALID_PARAM2, "acceptance radius"),
        ({"current": 2}, MavMissionResult.INVALID, "current"),
    ],
)
def test_invalid_item_is_rejected_with_its_result_and_the_old_mission_stays(changes, result, words):
    proto = MissionProtocol(home=HOME)
    upload(proto, px4_mission(3))
    before, version = proto.active_mission, proto.mission_version
    bad = px4_mission(5)
    bad[3] = _with(bad[3], **changes)  # a NAV_WAYPOINT
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    for seq in range(4):
        out = send(proto, bad[seq])
    ack = final_ack(out)
    assert ack.type == result and (ack.target_system, ack.target_component) == MAVSDK
    assert not of_type(out, "MISSION_REQUEST_INT")
    assert "wire item 3" in texts(out) and words in texts(out) and "kept" in texts(out)
    assert proto.active_mission == before and proto.mission_version == version
    assert tick(proto, 100.0) == []
    # the client resending the rejected item gets the same answer (the ACK may have been lost)
    assert final_ack(send(proto, bad[3])).type == result


def test_mission_item_ahead_of_sequence_is_answered_by_requesting_the_expected_one():
    proto = MissionProtocol(home=HOME)
    items = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    send(proto, items[0])
    out = send(proto, items[3])  # skipped 1 and 2
    assert [m.seq for m in of_type(out, "MISSION_REQUEST_INT")] == [1]
    assert proto.upload_in_progress and proto.active_mission is None


def test_duplicate_items_and_final_ack_retransmission_are_idempotent():
    proto = MissionProtocol(home=HOME)
    items = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    for seq in range(5):
        out = send(proto, items[seq])
        if seq < 4:
            assert send(proto, items[seq]) == []  # a retransmission changes nothing
    assert final_ack(out).type == MavMissionResult.ACCEPTED
    mission, version = proto.active_mission, proto.mission_version
    # the client did not get the ACK and resends the last item: same ACK, nothing changes
    again = send(proto, items[4])
    assert [m.get_type() for m in again] == ["MISSION_ACK"]
    assert again[0].type == MavMissionResult.ACCEPTED
    assert proto.active_mission == mission and proto.mission_version == version
    assert [fields_of(m) for m in download(proto)] == sent_fields(items)


def test_second_mission_count_restarts_the_upload():
    proto = MissionProtocol(home=HOME)
    first = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    send(proto, first[0])
    send(proto, first[1])
    second = px4_mission(3)
    out = upload(proto, second)
    assert "restarted" in texts(out)
    assert final_ack(out).type == MavMissionResult.ACCEPTED
    assert [it.command for it in proto.active_mission.items] == [22, 16, 20]


def test_a_second_station_cannot_take_over_an_upload_in_progress():
    proto = MissionProtocol(home=HOME)
    first = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    send(proto, first[0])
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 3, 0), src=MAVPROXY)
    (ack,) = [m for m in out if m.get_type() == "MISSION_ACK"]
    assert ack.type == MavMissionResult.DENIED and ack.target_system == MAVPROXY[0]
    assert "system 245 is uploading (1/5 items)" in texts(out)
    assert not [m for m in out if m.get_type() == "MISSION_REQUEST_INT"]
    rest = []
    for item in first[1:]:  # the first station goes on undisturbed
        rest += send(proto, item)
    assert final_ack(rest).type == MavMissionResult.ACCEPTED
    assert len(proto.active_mission.items) == 5


def test_a_clear_during_anothers_upload_tells_the_uploader():
    proto = MissionProtocol(home=HOME)
    first = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    send(proto, first[0])
    out = send(proto, mavlink.MAVLink_mission_clear_all_message(1, 1, 0), src=MAVPROXY)
    acks = {(m.target_system, m.type) for m in out if m.get_type() == "MISSION_ACK"}
    assert acks == {
        (MAVSDK[0], MavMissionResult.OPERATION_CANCELLED),
        (MAVPROXY[0], MavMissionResult.ACCEPTED),
    }
    assert not proto.upload_in_progress


def test_repeated_mission_count_before_any_item_just_asks_again():
    proto = MissionProtocol(home=HOME)
    count = mavlink.MAVLink_mission_count_message(1, 1, 5, 0)
    first = send(proto, count)
    again = send(proto, count, now=0.5)  # the client did not hear our request
    assert [m.get_type() for m in first] == [m.get_type() for m in again] == ["MISSION_REQUEST_INT"]
    assert again[0].seq == 0
    assert final_ack(upload(proto, px4_mission(5), now=0.6)).type == MavMissionResult.ACCEPTED


def test_cancel_by_the_uploader_keeps_the_previous_mission():
    proto = MissionProtocol(home=HOME)
    upload(proto, px4_mission(3))
    before = proto.active_mission
    items = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0))
    send(proto, items[0])
    cancel = mavlink.MAVLink_mission_ack_message(1, 1, MavMissionResult.OPERATION_CANCELLED, 0)
    out = send(proto, cancel)
    assert "cancelled" in texts(out) and "kept" in texts(out)
    assert not proto.upload_in_progress and proto.active_mission == before


def test_clear_all_and_count_zero_empty_the_mission():
    for clear in (
        mavlink.MAVLink_mission_clear_all_message(1, 1, 0),
        mavlink.MAVLink_mission_clear_all_message(1, 1, mavlink.MAV_MISSION_TYPE_ALL),
        mavlink.MAVLink_mission_count_message(1, 1, 0, 0),
    ):
        proto = MissionProtocol(home=HOME)
        upload(proto, px4_mission(5))
        ack = final_ack(send(proto, clear))
        assert ack.type == MavMissionResult.ACCEPTED and ack.target_system == MAVSDK[0]
        assert proto.active_mission is None and proto.item_count == 0
        assert proto.mission_version == 2
        assert download(proto) == []
        current = proto.mission_current_msg()
        assert (current.seq, current.total, current.mission_state) == (
            0,
            65535,
            mavlink.MISSION_STATE_NO_MISSION,
        )


def test_messages_for_another_vehicle_are_ignored_broadcast_is_answered():
    proto = MissionProtocol(home=HOME)
    for target in ((2, 1), (1, 50), (2, 0)):
        assert send(proto, mavlink.MAVLink_mission_count_message(*target, 5, 0)) == []
        assert send(proto, mavlink.MAVLink_mission_request_list_message(*target, 0)) == []
        assert send(proto, mavlink.MAVLink_mission_clear_all_message(*target, 0)) == []
    assert not proto.upload_in_progress and proto.mission_version == 0
    (count,) = send(proto, mavlink.MAVLink_mission_request_list_message(0, 0, 0))
    assert count.count == 0 and count.target_system == MAVSDK[0]
    # items of an upload from one ground station are not taken from another
    items = px4_mission(5)
    send(proto, mavlink.MAVLink_mission_count_message(1, 1, 5, 0), MAVSDK)
    assert send(proto, items[0], MAVPROXY) == []
    assert proto.upload_in_progress


def test_legacy_mission_item_with_float_degrees_is_accepted():
    proto = MissionProtocol(home=HOME)
    legacy = [
        mavlink.MAVLink_mission_item_message(
            1, 1, 0, 3, 22, 1, 1, 0, 0, 0, math.nan, 47.397742, 8.545594, 10.0, 0
        ),
        mavlink.MAVLink_mission_item_message(
            1, 1, 1, 3, 16, 0, 1, 0, 0, 0, math.nan, math.nan, math.nan, 10.0, 0
        ),
    ]
    out = upload(proto, legacy)
    assert final_ack(out).type == MavMissionResult.ACCEPTED
    takeoff, here = proto.active_mission.items
    # float32 on the wire (47.397742 -> 47.39774322...), rounded to MISSION_ITEM_INT's 1e-7 deg
    (lat32,) = struct.unpack("<f", struct.pack("<f", 47.397742))
    assert takeoff.x == 473977432 / 1e7 == round(lat32 * 1e7) / 1e7
    assert math.isnan(here.x) and math.isnan(here.y)  # "where the vehicle is"
    got = download(proto)
    assert got[1].x == INT32_MAX and got[1].y == INT32_MAX


def test_partial_lists_are_unsupported():
    proto = MissionProtocol(home=HOME)
    partial = mavlink.MAVLink_mission_write_partial_list_message(1, 1, 0, 2, 0)
    assert final_ack(send(proto, partial)).type == MavMissionResult.UNSUPPORTED


def test_too_many_items_is_no_space():
    proto = MissionProtocol(home=HOME, max_items=10)
    ack = final_ack(send(proto, mavlink.MAVLink_mission_count_message(1, 1, 11, 0)))
    assert ack.type == MavMissionResult.NO_SPACE and not proto.upload_in_progress


def test_set_current_and_progress_messages_use_wire_numbers_px4():
    proto = MissionProtocol(home=HOME)
    upload(proto, px4_mission(5))
    (current,) = send(proto, mavlink.MAVLink_mission_set_current_message(1, 1, 2))
    assert current.get_type() == "MISSION_CURRENT" and current.seq == 2 and current.total == 5
    assert proto.take_requested_current() == 3
    assert proto.take_requested_current() is None
    msg = proto.mission_current_msg(4, mavlink.MISSION_STATE_ACTIVE)
    assert (msg.seq, msg.total, msg.mission_state) == (3, 5, mavlink.MISSION_STATE_ACTIVE)
    assert proto.item_reached_msg(5).seq == 4
    bad = proto.set_current(5)
    assert not bad.accepted and "no such item" in texts(bad.messages)
    assert proto.current_seq == 4 and proto.take_requested_current() is None


def test_set_current_and_progress_messages_use_wire_numbers_wpl():
    proto = MissionProtocol(home=HOME)
    upload(proto, mavproxy_items(WPL), MAVPROXY)
    assert proto.item_reached_msg(5).seq == 5
    assert proto.mission_current_msg(2).seq == 2
    result = proto.set_current(0)  # MAVProxy's `wp set 0`: restart
    assert result.accepted and proto.take_requested_current() == 1
    assert result.messages[0].seq == 1


def test_upload_before_home_is_known_waits_for_it():
    proto = MissionProtocol()
    out = upload(proto, px4_mission(5))
    assert final_ack(out).type == MavMissionResult.ACCEPTED
    assert proto.active_mission is None and proto.item_count == 5
    assert proto.set_home(HOME) == []
    assert proto.active_mission.home == HOME and proto.mission_version == 2
    assert proto.set_home(HOME) == [] and proto.mission_version == 2


def test_home_that_breaks_the_mission_clears_it_and_says_so():
    proto = MissionProtocol(home=HOME)
    # takeoff to 495 m AMSL: above the home at 488 m, below a home at 500 m
    takeoff = item_int(0, 5, 22, HOME.lat_deg, HOME.lon_deg, 495.0, current=1)
    upload(proto, [takeoff])
    assert proto.active_mission is not None
    out = proto.set_home(HomePosition(HOME.lat_deg, HOME.lon_deg, 500.0))
    assert "cleared" in texts(out)
    assert proto.active_mission is None and proto.item_count == 0


def test_wire_item_round_trips_mission_item_numbers():
    msg = wire(item_int(0, 6, 16, 47.1234567, -122.7654321, 15.0), MAVSDK)
    item = WireItem.from_message(msg).to_item(1)
    assert item == MissionItem(
        seq=1,
        frame=6,
        command=16,
        param4=math.nan,
        x=471234567 / 1e7,
        y=-1227654321 / 1e7,
        z=15.0,
    )
    assert round(item.x * 1e7) == msg.x and round(item.y * 1e7) == msg.y


def test_statustext_fits_or_is_chunked():
    (short,) = [wire(m, VEHICLE) for m in statustext(4, "Mission accepted")]
    assert (short.severity, short.text, short.id, short.chunk_seq) == (4, "Mission accepted", 0, 0)
    text = "x" * 100
    chunks = [wire(m, VEHICLE) for m in statustext(4, text)]
    assert [c.chunk_seq for c in chunks] == [0, 1, 2]
    assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0
    assert "".join(c.text for c in chunks) == text
    assert chunks[-1].text == ""  # the NUL-only chunk that ends a text filling 50 exactly


def test_the_file_formats_items_go_over_the_wire_and_a_px4_jump_target_is_a_wire_seq():
    proto = MissionProtocol(home=HOME)
    items = px4_mission(5)  # 0 takeoff, 1 wp, 2 speed, 3 wp, 4 RTL
    loiter = item_int(3, 6, 18, HOME.lat_deg, HOME.lon_deg, 10.0, (2.0, 0.0, 5.0, math.nan))
    jump = mavlink.MAVLink_mission_item_int_message(1, 1, 4, 2, 177, 0, 1, 1, 2, 0, 0, 0, 0, 0, 0)
    photo = mavlink.MAVLink_mission_item_int_message(
        1, 1, 5, 2, 2000, 0, 1, 0, 2.0, 3, 0, 0, 0, 0.0, 0
    )
    rtl = mavlink.MAVLink_mission_item_int_message(1, 1, 6, 2, 20, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0)
    ack = final_ack(upload(proto, [*items[:3], loiter, jump, photo, rtl]))
    assert ack.type == MavMissionResult.ACCEPTED
    mission = proto.active_mission
    assert [it.command for it in mission.items] == [22, 16, 178, 18, 177, 2000, 20]
    assert mission.items[4].param1 == 2.0  # wire seq 1 is item 2
    # a wire item the vehicle cannot fly is refused by name and number, with the reason
    vtol = mavlink.MAVLink_mission_item_int_message(1, 1, 1, 2, 3000, 0, 1, 4, 0, 0, 0, 0, 0, 0, 0)
    out = send(proto, mavlink.MAVLink_mission_count_message(1, 1, 2, 0))
    send(proto, items[0])
    out = send(proto, vtol)
    assert final_ack(out).type == MavMissionResult.UNSUPPORTED
    assert (
        "MAV_CMD_DO_VTOL_TRANSITION (3000) is not supported: this vehicle is not a VTOL"
        in texts(out)
    )
