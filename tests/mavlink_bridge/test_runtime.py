"""The runtime's glue between the endpoint pieces and the guidance, without a simulator.

``AutopilotRuntime`` is built with a ground-station link to an unused UDP port (nothing is
received) and a simulator URL it never connects to; the tests hand the mission protocol real
MAVLink frames (packed by a MAVSDK-like sender and parsed back) and look at what the runtime
passes on: the guidance's current item, the MISSION_CURRENT it reports.
"""

import math
import socket
from dataclasses import replace

import numpy as np
import pytest

from mavlink_bridge.framing import decode_frame, mavlink
from mavlink_bridge.gcs.modes import FlightMode
from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig
from tests.support.common import HOME
from uautopilot.cli.sitl import free_port
from uautopilot.vehicles.events import CurrentItemChanged, MissionState

MAVSDK = (245, 190)
PEER = ("127.0.0.1", 14540)
DT = 1.0 / 250.0


@pytest.fixture
def rt():
    port = free_port(socket.SOCK_DGRAM)
    runtime = AutopilotRuntime(
        RuntimeConfig(
            sim_url="tcp:127.0.0.1:9",  # never connected
            gcs_urls=(f"udpout:127.0.0.1:{port}",),
            home=HOME,
        )
    )
    yield runtime
    runtime.close()


def _wire(msg, src):
    return decode_frame(msg.pack(mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])))


def _send(rt, msg, now=0.0) -> list:
    return [_wire(out, (1, 1)) for out in rt.missions.handle(_wire(msg, MAVSDK), PEER, now)]


def _upload_px4(rt, n=4) -> None:
    """Takeoff + n-1 waypoints, PX4 numbering (wire seq 0 = the takeoff), as MAVSDK sends."""
    lat, lon = round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7)
    items = [
        mavlink.MAVLink_mission_item_int_message(
            1, 1, 0, 6, 22, 1, 1, math.nan, math.nan, math.nan, math.nan, lat, lon, 10.0, 0
        )
    ]
    for k in range(1, n):
        items.append(
            mavlink.MAVLink_mission_item_int_message(
                1, 1, k, 6, 16, 0, 1, 0.0, 1.0, 0.0, math.nan, lat + 900 * k, lon, 10.0, 0
            )
        )
    replies = _send(rt, mavlink.MAVLink_mission_count_message(1, 1, n, 0))
    for item in items:
        replies = _send(rt, item)
    assert replies[0].get_type() == "MISSION_ACK" and replies[0].type == 0
    rt._sync()  # the runtime hands the accepted mission to the guidance


def _ground_step(rt):
    return rt.guidance.step(np.zeros(12), DT, None)


def test_mission_set_current_flies_the_wire_item_it_names(rt):
    # MISSION_SET_CURRENT carries a wire seq; the mission protocol converts it to the item
    # number (1..N) once. The runtime used to convert it a second time: MAVSDK's
    # set_current_mission_item(0) made item 2 current (the mission then could not start on
    # the ground: "item 2 ... not a takeoff"), and the last item could not be chosen at all.
    _upload_px4(rt, n=4)
    for wire_seq in (2, 0, 3):
        replies = _send(rt, mavlink.MAVLink_mission_set_current_message(1, 1, wire_seq))
        assert [m.seq for m in replies if m.get_type() == "MISSION_CURRENT"] == [wire_seq]
        assert rt._sync() == []  # no "item 5 does not exist" warning
        g = _ground_step(rt)
        assert g.mission_seq == wire_seq + 1  # item numbering: wire seq + 1 (PX4 numbering)
        assert rt._snapshot(0.0, np.zeros(12), np.zeros(4), g).mission_current == wire_seq
    rt.commander.notify_armed(True)
    rt.guidance.set_armed(True)
    _send(rt, mavlink.MAVLink_mission_set_current_message(1, 1, 0))
    rt._sync()
    assert rt.guidance.start_mission() == (True, "")  # from the takeoff, on the ground


def test_mission_current_on_an_item_change_says_active_in_mission_mode(rt):
    # The MISSION_CURRENT sent when the current item changes must say what the periodic one
    # says: ACTIVE in mission mode (1), not the NOT_STARTED / mode 0 left from the upload.
    _upload_px4(rt, n=4)
    rt.commander.notify_mode(FlightMode.MISSION)
    g = replace(
        _ground_step(rt),
        events=(CurrentItemChanged(2),),
        mission_state=MissionState.ACTIVE,
        mission_seq=2,
        armed=False,
    )
    sent = [m for m in rt._report(g) if m.get_type() == "MISSION_CURRENT"]
    assert [(m.seq, m.total, m.mission_state, m.mission_mode) for m in sent] == [
        (1, 4, mavlink.MISSION_STATE_ACTIVE, 1)
    ]
    rt.telemetry.update(rt._snapshot(0.0, np.zeros(12), np.zeros(4), g))
    periodic = [m for m in rt.telemetry.tick(0.0, 0.0) if m.get_type() == "MISSION_CURRENT"]
    assert [(m.seq, m.total, m.mission_state, m.mission_mode) for m in periodic] == [
        (1, 4, mavlink.MISSION_STATE_ACTIVE, 1)
    ]
