"""Mission uploads over a lossy link: 5 % of the frames dropped each way, on both sides.

The simulator runs as a process (paced at real time), the autopilot runtime in a thread of
this process with ``RuntimeConfig(gcs_loss=0.05, gcs_loss_seed=...)``: its ground-station link
drops 5 % of the frames it sends and 5 % of those it receives. Our ``GroundStation`` has its own
``LossModel(0.05, seed)``, so each direction loses about 1 - 0.95^2 = 9.75 % of its frames.
Both models are seeded: a run is reproducible up to the scheduling of the two sides.

- An upload succeeds for every seed, and the runtime then holds exactly that mission.
- An upload cut off halfway (the ground station stops answering MISSION_REQUEST_INT after
  half the items) leaves the previous mission active: the runtime's mission, its version,
  and a download over the same lossy link all still give the old mission.
"""

from __future__ import annotations

import math
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs_client import GroundStation, _item_int
from mavlink_bridge.link import LossModel
from tests.support.sitl_processes import REPO, InProcessAutopilot, free_udp_port
from uautopilot.cli.mission_files import load_mission
from uautopilot.mission.formats import parse_wpl

LOSS = 0.05
SURVEY = load_mission(REPO / "missions" / "survey_multi_alt.waypoints")  # 11 items
_LINES = [
    "QGC WPL 110",
    "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1",
    "1\t0\t3\t22\t0\t0\t0\tnan\t47.397742\t8.545594\t6.0\t1",
]
for _k in range(2, 12):  # ten waypoints on a 10 m zig-zag
    _LINES.append(
        f"{_k}\t0\t3\t16\t0\t0\t0\tnan\t{47.397742 + 9e-5 * (_k % 2):.7f}\t"
        f"{8.545594 + 1.3e-4 * (_k // 2):.7f}\t{6.0 + _k:.1f}\t1"
    )
_LINES.append("12\t0\t3\t21\t0\t0\t0\tnan\t0\t0\t0\t1")
ZIGZAG = parse_wpl("\n".join(_LINES) + "\n")  # 12 items
# what the ground station's _item_int puts on the wire for each MissionItem frame
_WIRE_FRAME = {0: 5, 3: 6}


def _same_items(active, sent) -> bool:
    """The vehicle's items equal the uploaded ones (frames as sent on the wire, coordinates
    to 1e-7 deg: MISSION_ITEM_INT carries degE7)."""
    if len(active) != len(sent):
        return False
    for a, s in zip(active, sent, strict=True):
        if (a.seq, a.frame, a.command) != (s.seq, _WIRE_FRAME.get(s.frame, s.frame), s.command):
            return False
        for name in ("param1", "param2", "param3", "param4", "z"):
            va, vs = getattr(a, name), getattr(s, name)
            if not (va == vs or (math.isnan(va) and math.isnan(vs))):
                return False
        for name in ("x", "y"):
            va, vs = getattr(a, name), getattr(s, name)
            if not (abs(va - vs) <= 0.5e-7 or (math.isnan(va) and math.isnan(vs))):
                return False
    return True


def _gcs(port: int, seed: int) -> GroundStation:
    gs = GroundStation(f"udpin:127.0.0.1:{port}", timeout_s=5.0, loss=LossModel(LOSS, seed))
    gs.wait_heartbeat(10.0)
    return gs


def _vehicle_messages(gs: GroundStation, wait_s: float) -> list:
    out = [
        rx.msg
        for rx in gs.link.recv(wait_s)
        if (rx.msg.get_srcSystem(), rx.msg.get_srcComponent()) == (1, 1)
    ]
    gs.progress.statustext += [m.text for m in out if m.get_type() == "STATUSTEXT"]
    return out


def _download(gs: GroundStation, limit_s: float = 10.0) -> list:
    """The vehicle's mission as MISSION_ITEM_INT messages, asking again after 0.3 s of silence
    (a lossy link loses requests and replies alike)."""
    deadline = time.monotonic() + limit_s
    count = None
    items: dict[int, object] = {}
    last_ask = -math.inf
    while time.monotonic() < deadline:
        if count is not None and len(items) == count:
            gs.link.send(mavlink.MAVLink_mission_ack_message(1, 1, 0, 0))
            return [items[seq] for seq in range(count)]
        if time.monotonic() - last_ask > 0.3:
            if count is None:
                gs.link.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0))
            else:
                seq = min(set(range(count)) - set(items))
                gs.link.send(mavlink.MAVLink_mission_request_int_message(1, 1, seq, 0))
            last_ask = time.monotonic()
        for msg in _vehicle_messages(gs, 0.02):
            kind = msg.get_type()
            if kind == "MISSION_COUNT" and count is None:
                count = msg.count
                last_ask = -math.inf
            elif kind == "MISSION_ITEM_INT" and count is not None and msg.seq not in items:
                items[msg.seq] = msg
                last_ask = -math.inf
    raise AssertionError(f"download incomplete after {limit_s} s: {count=}, {sorted(items)}")


_WIRE_FIELDS = ("seq", "frame", "command", "param1", "param2", "param3", "param4", "x", "y", "z")


def _wire_fields(msgs) -> list[tuple]:
    """The downloaded items' fields, NaN spelled "nan" so that equal lists compare equal."""
    out = []
    for m in msgs:
        values = (getattr(m, name) for name in _WIRE_FIELDS)
        out.append(tuple("nan" if isinstance(v, float) and math.isnan(v) else v for v in values))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("vehicle_seed", [101, 202])
def test_uploads_succeed_with_5_percent_loss_each_way_on_both_sides(tmp_path, vehicle_seed):
    port = free_udp_port()
    with InProcessAutopilot(tmp_path, port, loss=LOSS, loss_seed=vehicle_seed) as ap:
        rt = ap.runtime
        ap.wait_steps(10)
        dropped_gcs = 0
        for k, gs_seed in enumerate((1, 2, 3, 4)):
            mission = SURVEY if k % 2 == 0 else ZIGZAG
            version = rt.missions.mission_version
            gs = _gcs(port, gs_seed)
            try:
                t0 = time.monotonic()
                gs.upload(mission)
                took = time.monotonic() - t0
                dropped_gcs += gs.link.stats.dropped_by_loss
            finally:
                gs.close()
            assert rt.missions.mission_version == version + 1
            assert _same_items(rt.missions.active_mission.items, mission.items)
            print(f"\nseeds {vehicle_seed}/{gs_seed}: {len(mission.items)} items in {took:.2f} s")
        dropped_vehicle = ap.gcs_link.stats.dropped_by_loss
        print(f"frames dropped: vehicle side {dropped_vehicle}, ground-station side {dropped_gcs}")
        # the loss models did drop frames: a test of a lossless link would prove nothing
        assert dropped_vehicle > 0 and dropped_gcs > 0
        assert ap.thread.is_alive()


def _cut_off_upload(gs: GroundStation, mission, answer_below: int, limit_s: float = 10.0):
    """Start uploading ``mission`` and answer only the requests for wire seq < answer_below
    (with the items GroundStation.upload sends); returns the vehicle's MISSION_ACK result once
    it gives up (None if none arrived)."""
    wire = [_item_int(item, seq) for seq, item in enumerate(mission.items)]
    count = mavlink.MAVLink_mission_count_message(1, 1, len(wire), 0)
    gs.link.send(count)
    asked = False
    last = time.monotonic()
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        if not asked and time.monotonic() - last > 0.5:  # our MISSION_COUNT was lost
            gs.link.send(count)
            last = time.monotonic()
        for msg in _vehicle_messages(gs, 0.02):
            kind = msg.get_type()
            if kind == "MISSION_REQUEST_INT":
                asked = True
                if msg.seq < answer_below:
                    gs.link.send(wire[msg.seq])
            elif kind == "MISSION_ACK":
                return msg.type
    return None


@pytest.mark.slow
@pytest.mark.parametrize("seed", [7, 8])
def test_an_upload_cut_off_halfway_keeps_the_old_mission(tmp_path, seed):
    port = free_udp_port()
    with InProcessAutopilot(tmp_path, port, loss=LOSS, loss_seed=seed) as ap:
        rt = ap.runtime
        ap.wait_steps(10)
        gs = _gcs(port, seed + 1000)
        try:
            gs.upload(SURVEY)
            version = rt.missions.mission_version
            before = _download(gs)
            assert len(before) == len(SURVEY.items)
            half = len(ZIGZAG.items) // 2
            t0 = time.monotonic()
            result = None
            while result is None and time.monotonic() - t0 < 10.0:
                result = _cut_off_upload(gs, ZIGZAG, half, limit_s=3.0)
                # the vehicle's final MISSION_ACK may be lost too: then it has given up
                if result is None and not rt.missions.upload_in_progress:
                    break
            gave_up = time.monotonic() - t0
            assert not rt.missions.upload_in_progress
            assert result in (None, mavlink.MAV_MISSION_OPERATION_CANCELLED)
            # the old mission is still the active one: in the runtime, in the guidance it
            # flies, and in what a download gives
            assert rt.missions.mission_version == version
            assert _same_items(rt.missions.active_mission.items, SURVEY.items)
            assert _same_items(rt.guidance.mission.items, SURVEY.items)
            after = _download(gs)
            assert _wire_fields(after) == _wire_fields(before)
            texts = " ".join(gs.progress.statustext)
            print(
                f"\nseed {seed}: cut off after {half} items, vehicle gave up after "
                f"{gave_up:.2f} s (ACK {result}); {texts!r}"
            )
        finally:
            gs.close()


def test_the_ground_station_repeats_a_lost_mission_count_and_a_lost_final_ack():
    """A scripted vehicle (the real MissionProtocol behind a plain link) that loses the
    first MISSION_COUNT it receives and the first final MISSION_ACK it sends: the upload
    still succeeds, because the ground station repeats its COUNT and then its last item."""
    import threading

    from mavlink_bridge.gcs.mission_protocol import MissionProtocol
    from mavlink_bridge.link import Link

    port = free_udp_port()
    protocol = MissionProtocol(home=SURVEY.home)
    seen: list[str] = []
    stop = threading.Event()
    vehicle = Link.open(f"udpout:127.0.0.1:{port}", system_id=1, component_id=1)

    def serve():
        lost = {"MISSION_COUNT": 1, "MISSION_ACK": 1}
        last_heartbeat = -math.inf
        while not stop.is_set():
            if time.monotonic() - last_heartbeat > 0.2:
                vehicle.send(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
                last_heartbeat = time.monotonic()
            out = protocol.tick(None, time.monotonic())
            for rx in vehicle.recv(0.01):
                kind = rx.msg.get_type()
                seen.append(kind)
                if lost.get(kind, 0) and kind == "MISSION_COUNT":
                    lost[kind] -= 1
                    continue
                if kind in protocol.HANDLES:
                    out += protocol.handle(rx.msg, rx.peer, time.monotonic())
            for msg in out:
                if msg.get_type() == "MISSION_ACK" and lost["MISSION_ACK"]:
                    lost["MISSION_ACK"] -= 1
                    seen.append("lost final ACK")
                    continue
                vehicle.send(msg)

    thread = threading.Thread(target=serve, daemon=True)
    gs = GroundStation(f"udpin:127.0.0.1:{port}", timeout_s=3.0)
    thread.start()
    try:
        gs.wait_heartbeat(5.0)
        gs.upload(ZIGZAG, resend_s=0.2)
    finally:
        stop.set()
        thread.join(5.0)
        gs.close()
        vehicle.close()
    assert seen.count("MISSION_COUNT") == 2  # the first was lost, the repeat started it
    assert "lost final ACK" in seen
    n = len(ZIGZAG.items)
    assert seen.count("MISSION_ITEM_INT") == n + 1  # the last item was sent again
    assert _same_items(protocol.active_mission.items, ZIGZAG.items)
