"""A hostile peer on 127.0.0.1 against a running autopilot (simulator process, runtime in a
thread): it tries to arm, force-disarm, change the mode, clear and upload a mission, set a
parameter and hold off the link-loss failsafe with its heartbeats. Nothing it sends may have
an effect, and the legitimate ground station keeps full control (docs/mavlink.md §13-§14).

Two set-ups:
- the default one (the vehicle's udpout link to the ground station): (a) a stranger on
  another local port with an unknown system id, (b) the same with the ground station's own
  system and component id: kept out by address;
- an open link (``udpin ... ?peer=any``, what a spoofed source address amounts to) with
  signing required: (c) frames signed with a wrong key, (d) the ground station's own signed
  frames captured and replayed, (e) a forged far-future timestamp before the ground station
  goes on normally: kept out by the signature check.
"""

from __future__ import annotations

import math
import os
import socket
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.authority import AuthorityConfig
from mavlink_bridge.gcs.parameters import ParamType, encode_param_value
from mavlink_bridge.gcs_client import GroundStation
from mavlink_bridge.signing import Signing, SignMode, save_key_file, timestamp_now
from mavlink_bridge.tlog import TlogReader, TlogWriter
from tests.support.sitl_processes import REPO, InProcessAutopilot, free_udp_port
from uautopilot.cli.mission_files import load_mission

pytestmark = pytest.mark.slow
MISSION = load_mission(REPO / "missions" / "takeoff_hover_land.waypoints")
KEY = os.urandom(32)
WRONG_KEY = os.urandom(32)
DISARM_FORCE = 21196.0


class Stranger:
    """A plain UDP socket on another local port, speaking as ``sysid``/``compid``."""

    def __init__(self, vehicle: tuple[str, int], sysid: int, compid: int, key=None, ts=None):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.vehicle = vehicle
        self.mav = mavlink.MAVLink(None, sysid, compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.timestamp = timestamp_now() if ts is None else ts
            self.mav.signing.sign_outgoing = True
        self.sent = 0

    def send(self, msg) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle)
        self.sent += 1

    def send_raw(self, raw: bytes) -> None:
        self.sock.sendto(raw, self.vehicle)
        self.sent += 1

    def attack(self) -> None:
        """Every state-changing request, twice, with the MAVLink 1 and 2 variants it has."""
        m = mavlink
        for _ in range(2):
            self.send(m.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))  # "I am the GCS"
            self.send(m.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
            self.send(m.MAVLink_command_long_message(1, 1, 400, 0, 0, DISARM_FORCE, 0, 0, 0, 0, 0))
            self.send(m.MAVLink_command_int_message(1, 1, 0, 400, 0, 0, 1, 0, 0, 0, 0, 0, 0))
            self.send(m.MAVLink_command_long_message(1, 1, 176, 0, 1, 4, 4, 0, 0, 0, 0))
            self.send(m.MAVLink_set_mode_message(1, 1, 4 << 16 | 4 << 24))
            self.send(m.MAVLink_command_long_message(1, 1, 300, 0, 0, 0, 0, 0, 0, 0, 0))
            self.send(m.MAVLink_mission_clear_all_message(1, 1, 0))
            self.send(m.MAVLink_mission_count_message(1, 1, 1, 0))
            self.send(
                m.MAVLink_mission_item_int_message(
                    1, 1, 0, 6, 16, 0, 1, 0, 0, 0, math.nan, 473980000, 85460000, 30.0, 0
                )
            )
            value = encode_param_value(7, ParamType.INT32)
            self.send(m.MAVLink_param_set_message(1, 1, b"COM_DL_LOSS_T", value, ParamType.INT32))
            self.send(
                m.MAVLink_set_position_target_local_ned_message(
                    0, 1, 1, 1, 0b110111111000, 50.0, 0, -20, 0, 0, 0, 0, 0, 0, 0, 0
                )
            )
            self.send(
                m.MAVLink_setup_signing_message(1, 1, list(WRONG_KEY), timestamp_now() + 10**6)
            )
            time.sleep(0.02)

    def close(self) -> None:
        self.sock.close()


def state(rt) -> dict:
    return {
        "armed": rt.commander.armed,
        "mode": rt.commander.mode,
        "mission_version": rt.missions.mission_version,
        "items": rt.missions.active_mission.items if rt.missions.active_mission else None,
        "params_version": rt.params.version,
        "params": rt.params.values,
        "offboard_accepted": rt.offboard.accepted,
        "key": rt.signing.key,
    }


def settle(ap, stranger: Stranger, at_least: int) -> None:
    """Until the runtime's link has seen the stranger's datagrams (bounded), 3 steps more."""
    link = ap.gcs_link
    deadline = time.monotonic() + 5.0
    while (
        link.stats.foreign_datagrams
        + link.stats.bad_signature
        + link.stats.replayed
        + link.stats.unsigned
        < at_least
    ):
        assert time.monotonic() < deadline, f"the runtime did not read the frames: {link.stats}"
        time.sleep(0.005)
    steps = ap.runtime.steps
    while ap.runtime.steps < steps + 3:
        assert time.monotonic() < deadline
        time.sleep(0.002)


def legit_keeps_control(gs: GroundStation, rt) -> None:
    gs.arm()
    assert rt.commander.armed
    assert gs.command(400, 0.0) == mavlink.MAV_RESULT_ACCEPTED  # disarm (on the ground)
    assert not rt.commander.armed


def statustexts(gs: GroundStation, wait_s: float) -> list[str]:
    texts, deadline = [], time.monotonic() + wait_s
    while time.monotonic() < deadline:
        for rx in gs.link.recv(0.05):
            if rx.msg.get_type() == "STATUSTEXT":
                texts.append(rx.msg.text)
    return texts


@pytest.fixture
def default_vehicle(tmp_path):
    port = free_udp_port()
    with InProcessAutopilot(tmp_path, port) as ap:
        ap.wait_steps(10)
        gs = GroundStation(f"udpin:127.0.0.1:{port}", timeout_s=5.0)
        try:
            gs.wait_heartbeat(10.0)
            gs.upload(MISSION)
            yield ap, gs
        finally:
            gs.close()


@pytest.mark.parametrize(("sysid", "compid"), [(66, 1), (255, 190)], ids=["a-unknown", "b-gcs-id"])
def test_a_stranger_on_another_port_changes_nothing(default_vehicle, sysid, compid):
    ap, gs = default_vehicle
    rt = ap.runtime
    before = state(rt)
    stranger = Stranger(ap.gcs_link.local_address, sysid, compid)
    try:
        stranger.attack()
        settle(ap, stranger, stranger.sent)
    finally:
        stranger.close()
    assert state(rt) == before
    assert ap.gcs_link.stats.foreign_datagrams >= stranger.sent
    assert rt.authority.refused["stranger address"] >= stranger.sent
    # the ground station hears one summary a second, not an answer per frame
    texts = statustexts(gs, 1.5)
    assert any(t.startswith("refused ") and "stranger address" in t for t in texts), texts
    assert len(texts) <= 3, texts
    legit_keeps_control(gs, rt)


def test_a_strangers_heartbeats_do_not_hold_off_the_link_loss_failsafe(default_vehicle):
    ap, gs = default_vehicle
    rt = ap.runtime
    value = encode_param_value(1, ParamType.INT32)
    gs.link.send(mavlink.MAVLink_param_set_message(1, 1, b"COM_DL_LOSS_T", value, 6))
    deadline = time.monotonic() + 5.0
    while rt.failsafe.timeout_s != 1.0:
        assert time.monotonic() < deadline, "COM_DL_LOSS_T was not set"
        gs.link.recv(0.05)
    gcs_heartbeat = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)
    gs.link.send(gcs_heartbeat)  # the ground station's last word
    silent_from = time.monotonic()
    deadline = silent_from + 0.5
    while rt.failsafe.link_lost:  # (regained by it if the upload's silence had tripped it)
        assert time.monotonic() < deadline, "the ground station's heartbeat was not seen"
        time.sleep(0.005)
    stranger = Stranger(ap.gcs_link.local_address, 255, 190)
    try:
        while not rt.failsafe.link_lost:
            stranger.send(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3))
            assert time.monotonic() - silent_from < 3.0, "the stranger held the failsafe off"
            time.sleep(0.1)
    finally:
        stranger.close()
    # lost after COM_DL_LOSS_T = 1 s of the ground station's silence, whatever the stranger sent
    assert 0.9 <= time.monotonic() - silent_from < 2.2
    assert stranger.sent >= 8


@pytest.fixture
def signed_vehicle(tmp_path):
    key_file = tmp_path / "vehicle.key"
    save_key_file(key_file, KEY, 0)
    authority = AuthorityConfig(sign_mode=SignMode.REQUIRE, signing_key_path=str(key_file))
    with InProcessAutopilot(
        tmp_path, 0, gcs_url="udpin:127.0.0.1:0?peer=any", authority=authority
    ) as ap:
        ap.wait_steps(10)
        tlog = TlogWriter(tmp_path / "gcs.tlog")
        gs = GroundStation(
            f"udpout:127.0.0.1:{ap.gcs_link.local_address[1]}",
            timeout_s=5.0,
            signing=Signing(KEY, SignMode.REQUIRE),
            tlog=tlog,
        )
        try:
            gs.wait_heartbeat(10.0)
            gs.upload(MISSION)
            yield ap, gs, tlog
        finally:
            gs.close()
            tlog.close()


def test_c_wrong_key_changes_nothing_and_the_signed_ground_station_flies(signed_vehicle):
    ap, gs, _ = signed_vehicle
    rt = ap.runtime
    assert gs.link.stats.bad_signature == 0 and ap.gcs_link.stats.bad_signature == 0
    before = state(rt)
    stranger = Stranger(ap.gcs_link.local_address, 255, 190, key=WRONG_KEY)
    unsigned = Stranger(ap.gcs_link.local_address, 255, 190)
    try:
        stranger.attack()
        unsigned.attack()
        settle(ap, stranger, stranger.sent + unsigned.sent)
    finally:
        stranger.close()
        unsigned.close()
    assert state(rt) == before
    assert ap.gcs_link.stats.bad_signature == stranger.sent
    assert ap.gcs_link.stats.unsigned == unsigned.sent
    legit_keeps_control(gs, rt)


def test_d_replayed_signed_frames_change_nothing(signed_vehicle, tmp_path):
    ap, gs, tlog = signed_vehicle
    rt = ap.runtime
    legit_keeps_control(gs, rt)  # arm, disarm: the frames an eavesdropper captures
    tlog.flush()
    captured = [
        r.raw
        for r in TlogReader(tmp_path / "gcs.tlog").records()
        if r.msg.get_srcSystem() == 255 and r.msg.get_type() in ("COMMAND_LONG", "MISSION_COUNT")
    ]
    assert len(captured) >= 3 and all(raw[2] & 0x01 for raw in captured)
    before = state(rt)
    stranger = Stranger(ap.gcs_link.local_address, 255, 190)
    try:
        for raw in captured * 3:
            stranger.send_raw(raw)
        settle(ap, stranger, stranger.sent)
    finally:
        stranger.close()
    assert state(rt) == before
    assert ap.gcs_link.stats.replayed == stranger.sent
    legit_keeps_control(gs, rt)


def test_e_a_forged_future_timestamp_does_not_lock_out_the_ground_station(signed_vehicle):
    ap, gs, _ = signed_vehicle
    rt = ap.runtime
    before = state(rt)
    timestamp_before = rt.signing.timestamp
    future = timestamp_now() + 10**10  # a day ahead
    stranger = Stranger(ap.gcs_link.local_address, 255, 190, key=WRONG_KEY, ts=future)
    try:
        stranger.attack()
        settle(ap, stranger, stranger.sent)
    finally:
        stranger.close()
    assert state(rt) == before
    assert rt.signing.timestamp < future  # nothing moved towards the forged one
    assert rt.signing.timestamp - timestamp_before < 10**7
    legit_keeps_control(gs, rt)  # its normal timestamps are still new
