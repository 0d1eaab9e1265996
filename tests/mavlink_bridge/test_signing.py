"""MAVLink 2 signing (mavlink_bridge.signing), with pymavlink's MAVLink class as the reference
peer: it signs frames we must accept, checks the frames we sign, and shows the weakness of its
own check that ours does not have."""

from __future__ import annotations

import os
import socket
import struct

import pytest

from mavlink_bridge.framing import FrameParser, mavlink
from mavlink_bridge.link import Link
from mavlink_bridge.signing import (
    KEY_LEN,
    NEW_STREAM_WINDOW,
    Signing,
    SigningVerdict,
    SignMode,
    load_key_file,
    passphrase_key,
    save_key_file,
    timestamp_now,
)
from uautopilot.errors import InvalidInputError

KEY = bytes(range(1, 33))
OTHER_KEY = bytes(range(101, 133))
NOW_S = 1_800_000_000.0  # a fixed Unix time (2027)


def clock():
    return NOW_S


def pymavlink_peer(key: bytes | None, timestamp: int, sysid: int = 255, link_id: int = 0):
    mav = mavlink.MAVLink(None, sysid, 190)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.link_id = link_id
        mav.signing.timestamp = timestamp
        mav.signing.sign_outgoing = True
    return mav


def arm(mav) -> bytes:
    return mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0).pack(mav)


def test_frames_pymavlink_signs_with_our_key_are_accepted_once_in_order():
    ours = Signing(KEY, SignMode.REQUIRE, clock=clock)
    peer = pymavlink_peer(KEY, timestamp_now(NOW_S))
    frames = [arm(peer) for _ in range(3)]
    assert [ours.check(f, "link") for f in frames] == [SigningVerdict.ACCEPTED] * 3
    assert ours.check(frames[1], "link") is SigningVerdict.REPLAY  # captured and sent again
    assert ours.check(frames[2], "link") is SigningVerdict.REPLAY
    # the same frame on another link is another stream (per link, system, component, link id)
    assert ours.check(frames[0], "other link") is SigningVerdict.ACCEPTED


def test_wrong_key_corrupted_signature_unsigned_and_stale_are_refused():
    ours = Signing(KEY, SignMode.REQUIRE, clock=clock)
    now = timestamp_now(NOW_S)
    assert ours.check(arm(pymavlink_peer(OTHER_KEY, now)), 0) is SigningVerdict.BAD_SIGNATURE
    good = bytearray(arm(pymavlink_peer(KEY, now)))
    good[-1] ^= 0x01
    assert ours.check(bytes(good), 0) is SigningVerdict.BAD_SIGNATURE
    assert ours.check(arm(pymavlink_peer(None, 0)), 0) is SigningVerdict.UNSIGNED
    old = now - NEW_STREAM_WINDOW - 1  # a new stream more than a minute behind us
    assert ours.check(arm(pymavlink_peer(KEY, old)), 0) is SigningVerdict.STALE
    within = now - NEW_STREAM_WINDOW + 100
    assert ours.check(arm(pymavlink_peer(KEY, within, sysid=250)), 0) is SigningVerdict.ACCEPTED


def test_modes_and_the_unsigned_allow_list():
    radio = mavlink.MAVLink_radio_status_message(1, 2, 3, 4, 5, 6, 7).pack(pymavlink_peer(None, 0))
    unsigned_arm = arm(pymavlink_peer(None, 0))
    wrong = arm(pymavlink_peer(OTHER_KEY, timestamp_now(NOW_S)))
    require = Signing(KEY, SignMode.REQUIRE, clock=clock)
    assert require.check(radio, 0) is SigningVerdict.ACCEPTED_UNSIGNED
    assert require.check(unsigned_arm, 0) is SigningVerdict.UNSIGNED
    sign = Signing(KEY, SignMode.SIGN, clock=clock)
    assert sign.check(unsigned_arm, 0) is SigningVerdict.ACCEPTED_UNSIGNED
    assert sign.check(wrong, 0) is SigningVerdict.BAD_SIGNATURE  # a claimed signature is checked
    off = Signing(KEY, SignMode.OFF, clock=clock)
    assert off.check(wrong, 0) is SigningVerdict.ACCEPTED_UNSIGNED
    no_key = Signing(None, SignMode.REQUIRE, clock=clock)
    assert no_key.check(unsigned_arm, 0) is SigningVerdict.ACCEPTED_UNSIGNED
    none_allowed = Signing(KEY, SignMode.REQUIRE, allow_unsigned=(), clock=clock)
    assert none_allowed.check(radio, 0) is SigningVerdict.UNSIGNED
    with pytest.raises(InvalidInputError, match="NOT_A_MESSAGE"):
        Signing(KEY, allow_unsigned=("NOT_A_MESSAGE",))
    with pytest.raises(InvalidInputError, match="off \\(0\\), sign \\(1\\), require \\(2\\)"):
        SignMode.parse("maybe")


def test_a_forged_future_timestamp_moves_nothing_here_but_silences_pymavlinks_check():
    now = timestamp_now(NOW_S)
    forged = bytearray(arm(pymavlink_peer(OTHER_KEY, now + 10**9)))  # wrong key, far future
    genuine = arm(pymavlink_peer(KEY, now + 10))
    ours = Signing(KEY, SignMode.REQUIRE, clock=clock)
    before = ours.timestamp
    assert ours.check(bytes(forged), 0) is SigningVerdict.BAD_SIGNATURE
    assert ours.timestamp == before
    assert ours.check(genuine, 0) is SigningVerdict.ACCEPTED
    # pymavlink 2.4.50 stores the stream's timestamp before comparing the signature
    reference = mavlink.MAVLink(None, 1, 1)
    reference.signing.secret_key = KEY
    reference.signing.timestamp = now
    sysid, compid = forged[5], forged[6]
    assert not reference.check_signature(bytearray(forged), sysid, compid)
    if reference.check_signature(bytearray(genuine), sysid, compid):
        pytest.fail("pymavlink no longer has the forged-timestamp weakness: update the docs")


def test_what_we_sign_pymavlink_verifies_with_increasing_timestamps_that_follow_the_clock():
    wall = [NOW_S]
    ours = Signing(KEY, SignMode.REQUIRE, clock=lambda: wall[0])
    receiver = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    receiver.bind(("127.0.0.1", 0))
    receiver.settimeout(2.0)
    link = Link.open(
        f"udpout:127.0.0.1:{receiver.getsockname()[1]}",
        system_id=1,
        component_id=1,
        signing=ours,
        link_id=3,
    )
    reference = mavlink.MAVLink(None, 255, 190)
    reference.signing.secret_key = KEY
    reference.signing.timestamp = timestamp_now(NOW_S)
    stamps = []
    try:
        for k in range(5):
            if k == 3:
                wall[0] += 120.0  # two minutes later: the timestamps jump with the clock
            link.send(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
            raw = receiver.recv(512)
            assert raw[2] & 0x01, "not signed"
            assert reference.check_signature(bytearray(raw), raw[5], raw[6])
            assert raw[-13] == 3  # our link id
            stamps.append(int.from_bytes(raw[-12:-6], "little"))
            assert FrameParser().parse_datagram(raw)[0][0].get_type() == "HEARTBEAT"
    finally:
        link.close()
        receiver.close()
    assert stamps[:3] == [stamps[0], stamps[0] + 1, stamps[0] + 2]
    assert stamps[3] >= timestamp_now(NOW_S + 120.0) > stamps[2]
    assert stamps[4] == stamps[3] + 1


def test_key_file_round_trip_keeps_timestamps_increasing_across_restarts(tmp_path):
    path = tmp_path / "vehicle.key"
    save_key_file(path, KEY, 0)
    assert oct(path.stat().st_mode & 0o777) == "0o600"
    first = Signing.from_key_file(path, clock=clock)
    for _ in range(1000):
        last = first.next_timestamp()
    assert first.save()
    assert load_key_file(path) == (KEY, last)
    # restarted with the clock set back an hour: still after everything sent before
    again = Signing.from_key_file(path, clock=lambda: NOW_S - 3600.0)
    assert again.next_timestamp() > last


def test_key_file_problems_are_named(tmp_path):
    path = tmp_path / "k.bin"
    with pytest.raises(InvalidInputError, match="not found; create one"):
        load_key_file(path)
    path.write_bytes(KEY)
    os.chmod(path, 0o644)
    with pytest.raises(InvalidInputError, match=r"mode 0644 lets other users read.*chmod 600"):
        load_key_file(path)
    os.chmod(path, 0o600)
    assert load_key_file(path) == (KEY, 0)
    path.write_bytes(KEY[:31])
    with pytest.raises(InvalidInputError, match="31 bytes; expected 32"):
        load_key_file(path)
    path.write_bytes(KEY + struct.pack("<Q", 12345))
    assert load_key_file(path) == (KEY, 12345)


def test_passphrase_key_is_mavproxys_and_a_zero_key_disables():
    import hashlib

    assert passphrase_key("secret") == hashlib.sha256(b"secret").digest()
    assert len(passphrase_key("x")) == KEY_LEN
    s = Signing(KEY, clock=clock)
    s.set_key(bytes(KEY_LEN))
    assert s.key is None and not s.active
