"""Protocol tests of the link over 127.0.0.1: framing, drop-and-count, errors, loss.

Each UDP test sends raw datagrams from a plain socket where it needs bytes no Link would
send (garbage, a corrupted CRC, an unknown message id), so what is checked is what arrives.
The pymavlink pitfalls the link exists for are shown next to the tests that guard them: the
same bytes fed to pymavlink's own parser lose the frame that the link returns.
"""

from __future__ import annotations

import math
import random
import socket
import struct
import threading
import time

import pytest

from mavlink_bridge.framing import (
    GOOD,
    MAX_FRAME_LEN,
    FrameParser,
    decode_frame,
    mavlink,
    pack_plan,
)
from mavlink_bridge.link import (
    MAX_UDP_PEERS,
    UDP_DATAGRAM_BYTES,
    Link,
    LinkClosed,
    LinkError,
    LossModel,
)
from uautopilot.errors import InvalidInputError

LOCAL = "127.0.0.1"


def heartbeat(custom_mode: int = 0) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 1, custom_mode, 3, 3
    )


def packed(msg: mavlink.MAVLink_message, seq: int = 0, sysid: int = 1, compid: int = 1) -> bytes:
    mav = mavlink.MAVLink(None, sysid, compid)
    mav.seq = seq
    return msg.pack(mav)


def crafted(msgid: int, payload: bytes, crc: int | None = None, v2: bool = True) -> bytes:
    """A frame with any message id; the CRC is the right one unless ``crc`` is given."""
    if v2:
        header = struct.pack(
            "<BBBBBBBHB", 0xFD, len(payload), 0, 0, 0, 1, 1, msgid & 0xFFFF, msgid >> 16
        )
    else:
        header = struct.pack("<BBBBBB", 0xFE, len(payload), 0, 1, 1, msgid)
    if crc is None:
        acc = mavlink.x25crc(header[1:] + payload)
        acc.accumulate(bytes([mavlink.mavlink_map[msgid].crc_extra]))
        crc = acc.crc
    return header + payload + struct.pack("<H", crc)


@pytest.fixture
def udpin():
    with Link.open(f"udpin:{LOCAL}:0", system_id=1, component_id=1, name="ground station") as link:
        yield link


@pytest.fixture
def raw_udp():
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind((LOCAL, 0))
    sock.settimeout(1.0)
    yield sock
    sock.close()


def recv_until(link: Link, count: int, timeout_s: float = 2.0) -> list:
    """Receive until ``count`` messages arrived or ``timeout_s`` passed (bounded loop)."""
    out: list = []
    deadline = time.monotonic() + timeout_s
    while len(out) < count and time.monotonic() < deadline:
        out.extend(link.recv(0.05))
    return out


def free_port() -> int:
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind((LOCAL, 0))
    port = sock.getsockname()[1]
    sock.close()
    return port


# --- UDP ------------------------------------------------------------------------------------
def test_udp_round_trip_both_ways_reply_reaches_the_udpout_local_port(udpin):
    port = udpin.local_address[1]
    with Link.open(f"udpout:{LOCAL}:{port}", system_id=255, component_id=190) as gcs:
        gcs.send(heartbeat(7))
        got = recv_until(udpin, 1)
        assert [r.msg.get_type() for r in got] == ["HEARTBEAT"]
        assert got[0].msg.custom_mode == 7
        assert (got[0].msg.get_srcSystem(), got[0].msg.get_srcComponent()) == (255, 190)
        assert got[0].peer == (LOCAL, gcs.local_address[1])  # the reply goes to this port
        assert got[0].raw == got[0].msg.get_msgbuf()
        assert udpin.peers == [got[0].peer]

        for mode in (1, 2, 3):  # the vehicle answers whoever wrote to it
            udpin.send(heartbeat(mode))
        back = recv_until(gcs, 3)
        assert [r.msg.custom_mode for r in back] == [1, 2, 3]
        assert [r.msg.get_seq() for r in back] == [0, 1, 2]  # our sequence numbers
        assert all(r.msg.get_srcSystem() == 1 for r in back)
        assert back[0].peer == (LOCAL, port)
        assert gcs.peers == [(LOCAL, port)]
        assert (udpin.stats.frames_in, udpin.stats.frames_out) == (1, 3)
        assert (gcs.stats.frames_in, gcs.stats.frames_out) == (3, 1)


def test_udpout_bind_sends_from_the_given_port(udpin):
    port = free_port()
    url = f"udpout://{LOCAL}:{udpin.local_address[1]}?bind={port}"  # '//' accepted too
    with Link.open(url, system_id=2, component_id=1) as tx:
        assert tx.local_address[1] == port
        tx.send(heartbeat())
        assert [r.peer for r in recv_until(udpin, 1)] == [(LOCAL, port)]


def test_garbage_datagram_does_not_swallow_the_next_valid_one(udpin, raw_udp):
    # FD FF: a MAVLink 2 start byte claiming 255 payload bytes, in a 22-byte datagram
    garbage = b"\xfd\xff" + bytes(20)
    frame = packed(heartbeat(42))
    raw_udp.sendto(garbage, udpin.local_address)
    raw_udp.sendto(frame, udpin.local_address)
    got = recv_until(udpin, 1)
    assert [r.msg.custom_mode for r in got] == [42]
    assert udpin.stats.malformed == 1 and udpin.stats.junk_bytes == len(garbage)

    # the pitfall: one pymavlink parser fed the same two datagrams waits for the 267 bytes the
    # garbage announced and swallows the valid frame (robust parsing or not)
    for robust in (False, True):
        naive = mavlink.MAVLink(None)
        naive.robust_parsing = robust
        decoded = []
        for datagram in (garbage, frame):
            decoded.extend(naive.parse_buffer(datagram) or [])
        assert decoded == []
        assert naive.buf_len() == len(garbage) + len(frame)


def test_garbage_before_a_valid_frame_in_the_same_datagram(udpin, raw_udp):
    # junk holding a start byte whose claimed (signed) length runs into the valid frame
    junk = b"\x11\x22\xfd\x10\x01\x33\x44"
    frame = packed(heartbeat(5))
    raw_udp.sendto(junk + frame, udpin.local_address)
    got = recv_until(udpin, 1)
    assert [r.msg.custom_mode for r in got] == [5]
    assert got[0].raw == frame
    assert udpin.stats.junk_bytes == len(junk)

    # pymavlink, even with a fresh parser for this datagram, waits inside the junk's claimed
    # length and never returns the heartbeat
    for robust in (False, True):
        fresh = mavlink.MAVLink(None)
        fresh.robust_parsing = robust
        try:
            decoded = fresh.parse_buffer(junk + frame) or []
        except mavlink.MAVError:  # without robust parsing the junk raises instead
            decoded = []
        assert all(m.get_type() != "HEARTBEAT" for m in decoded)


def test_a_complete_bad_candidate_overlapping_a_valid_frame_does_not_hide_it(udpin, raw_udp):
    # a MAVLink 2 header for a 3-byte HEARTBEAT: it spans the junk and the first 5 bytes of
    # the real frame, and fails its CRC; the frame starts inside it
    junk = b"\xfd\x03" + bytes(8)
    frame = packed(heartbeat(6))
    raw_udp.sendto(junk + frame, udpin.local_address)
    got = recv_until(udpin, 1)
    assert [r.msg.custom_mode for r in got] == [6]
    assert udpin.stats.bad_crc == 0  # no frame plausibly ended where the candidate did

    # pymavlink skips the candidate's whole length and loses the heartbeat
    fresh = mavlink.MAVLink(None)
    fresh.robust_parsing = True
    decoded = fresh.parse_buffer(junk + frame) or []
    assert [m.get_type() for m in decoded] == ["BAD_DATA", "BAD_DATA"]


def test_corrupted_crc_is_counted_and_not_returned(udpin, raw_udp):
    good = packed(heartbeat(9))
    for corrupt in (
        good[:-1] + bytes([good[-1] ^ 0x01]),  # a CRC byte
        good[:12] + bytes([good[12] ^ 0x80]) + good[13:],  # a payload byte
    ):
        raw_udp.sendto(corrupt, udpin.local_address)
    raw_udp.sendto(good, udpin.local_address)
    got = recv_until(udpin, 1)
    assert [r.msg.custom_mode for r in got] == [9]
    time.sleep(0.05)
    assert udpin.recv(0.05) == []
    assert udpin.stats.bad_crc == 2
    assert udpin.stats.frames_in == 1


def test_unknown_message_id_is_counted_and_not_returned(udpin, raw_udp):
    unknown = crafted(60000, b"\x01\x02\x03", crc=0x1234)  # any CRC: it cannot be checked
    raw_udp.sendto(unknown, udpin.local_address)
    raw_udp.sendto(packed(heartbeat(3)), udpin.local_address)
    got = recv_until(udpin, 1)
    assert [r.msg.get_type() for r in got] == ["HEARTBEAT"]
    assert udpin.stats.unknown_id == 1
    assert udpin.stats.malformed == 0
    # the pitfall: pymavlink returns it, unchecked, as a message
    assert mavlink.MAVLink(None).parse_buffer(unknown)[0].get_type() == "UNKNOWN_60000"


def test_several_frames_in_one_datagram_are_all_returned_in_order(udpin, raw_udp):
    frames = [packed(heartbeat(k), seq=k) for k in range(4)]
    att = packed(mavlink.MAVLink_attitude_message(123, 0.1, -0.2, 0.3, 0.0, 0.0, 0.0), seq=4)
    v1 = crafted(mavlink.MAVLINK_MSG_ID_HEARTBEAT, bytes(9), v2=False)  # MAVProxy's first words
    raw_udp.sendto(b"".join(frames) + att + v1, udpin.local_address)
    got = recv_until(udpin, 6)
    assert [r.msg.get_type() for r in got] == ["HEARTBEAT"] * 4 + ["ATTITUDE", "HEARTBEAT"]
    assert [r.msg.get_seq() for r in got[:5]] == [0, 1, 2, 3, 4]
    assert got[4].msg.pitch == pytest.approx(-0.2)
    assert [r.raw for r in got] == [*frames, att, v1]


def test_truncated_frame_in_a_datagram_is_malformed_and_the_next_datagram_is_fine(udpin, raw_udp):
    frame = packed(heartbeat(1))
    raw_udp.sendto(frame[:-3], udpin.local_address)
    raw_udp.sendto(frame, udpin.local_address)
    got = recv_until(udpin, 1)
    assert len(got) == 1
    assert udpin.stats.malformed == 1
    assert udpin.stats.junk_bytes == len(frame) - 3


def test_udpin_peer_any_remembers_the_most_recent_peers_and_sends_to_all_of_them():
    udpin = Link.open(f"udpin:{LOCAL}:0?peer=any", system_id=1, component_id=1)
    socks = [socket.socket(socket.AF_INET, socket.SOCK_DGRAM) for _ in range(MAX_UDP_PEERS + 4)]
    try:
        for sock in socks:
            sock.bind((LOCAL, 0))
            sock.sendto(packed(heartbeat()), udpin.local_address)
            assert len(recv_until(udpin, 1)) == 1  # one at a time: a known arrival order
        want = [s.getsockname() for s in socks[-MAX_UDP_PEERS:]]
        assert udpin.peers == want
        udpin.send(heartbeat(77))
        assert udpin.stats.frames_out == MAX_UDP_PEERS
        for sock in socks[-MAX_UDP_PEERS:]:
            sock.settimeout(1.0)
            assert FrameParser().parse_datagram(sock.recv(512))[0][0].custom_mode == 77
        socks[0].setblocking(False)
        with pytest.raises(BlockingIOError):  # forgotten: nothing was sent to it
            socks[0].recv(512)
    finally:
        udpin.close()
        for sock in socks:
            sock.close()


def test_udp_send_many_shares_datagrams_up_to_their_size(raw_udp):
    link = Link.open(f"udpout:{LOCAL}:{raw_udp.getsockname()[1]}", system_id=1, component_id=1)
    try:
        raw_udp.settimeout(1.0)
        link.send_many([heartbeat(k) for k in range(5)])
        data = raw_udp.recv(65535)  # one datagram holds all five, in order
        assert data == b"".join(packed(heartbeat(k), seq=k) for k in range(5))
        assert [m.custom_mode for m, _ in FrameParser().parse_datagram(data)] == [0, 1, 2, 3, 4]
        big = [mavlink.MAVLink_statustext_message(6, b"x" * 50, 0, 0) for _ in range(40)]
        link.send_many(big)  # 40 x 64 bytes: cut into datagrams of at most 1,400 bytes
        sizes = []
        while sum(sizes) < 40 * len(packed(big[0])):
            sizes.append(len(raw_udp.recv(65535)))
        assert max(sizes) <= UDP_DATAGRAM_BYTES and len(sizes) == 2
        assert link.stats.frames_out == 45 and link.stats.send_errors == 0
        assert link.stats.bytes_out == len(data) + sum(sizes)
    finally:
        link.close()


def test_udpin_with_no_peer_yet_counts_the_unsent_frame(udpin):
    udpin.send(heartbeat())
    assert udpin.stats.send_errors == 1 and udpin.stats.frames_out == 0


# --- the decoder ----------------------------------------------------------------------------
def test_decode_frame_equals_pymavlink_decode_for_every_message_of_the_dialect():
    rng = random.Random(4)
    reference = mavlink.MAVLink(None)
    checked = 0
    for msgid, cls in mavlink.mavlink_map.items():
        size = cls.unpacker.size
        for length in {size, rng.randint(1, size), min(255, size + 3)}:  # full, cut, longer
            payload = rng.randbytes(length)
            for v2 in (True, False) if msgid < 256 else (True,):
                raw = crafted(msgid, payload, v2=v2)
                assert FrameParser.check(raw, 0, len(raw)) == (GOOD, len(raw))
                want = reference.decode(bytearray(raw))
                got = decode_frame(raw)
                assert type(got) is type(want)
                assert repr(got.to_dict()) == repr(want.to_dict()), cls.msgname  # NaN-safe
                assert vars(got.get_header()) == vars(want.get_header())
                assert got.get_crc() == want.get_crc()
                assert got.get_msgbuf() == want.get_msgbuf()
                assert got.get_payload() == want.get_payload()
                checked += 1
    assert checked > 2 * len(mavlink.mavlink_map)


def test_link_pack_equals_pymavlink_pack_for_every_message_of_the_dialect():
    """The link's own packer (numeric message types) gives pymavlink's bytes: random field
    values, an all-zero payload (MAVLink 2 keeps one byte), and sequence numbers up to 255."""
    rng = random.Random(5)
    fast = 0
    for msgid, cls in mavlink.mavlink_map.items():
        size = cls.unpacker.size
        payloads = [rng.randbytes(size) for _ in range(3)] + [bytes(size)]
        payloads.append(rng.randbytes(size // 2) + bytes(size - size // 2))  # trailing zeros
        for payload in payloads:
            msg = decode_frame(crafted(msgid, payload))  # valid values of every field type
            seq, sysid, compid = rng.randrange(256), rng.randrange(256), rng.randrange(256)
            link = Link.open("udpout:127.0.0.1:9", system_id=sysid, component_id=compid)
            try:
                link._mav.seq = seq
                got = link._pack(msg)
                assert link._mav.seq == (seq + 1) % 256
            finally:
                link.close()
            want = packed(msg, seq, sysid, compid)
            assert got == want, cls.msgname
            plan = pack_plan(cls)
            if plan is not None:  # its own bytes, not a fallback to pymavlink's pack
                assert plan.frame(msg, seq, sysid, compid) == want, cls.msgname
        fast += pack_plan(cls) is not None
    assert fast > 150  # all but the ~30 types with char fields take the link's packer
    for name in ("ODOMETRY", "HIL_SENSOR", "HIL_GPS", "HIL_STATE_QUATERNION"):
        assert pack_plan(getattr(mavlink, f"MAVLink_{name.lower()}_message")) is not None
    assert pack_plan(mavlink.MAVLink_hil_actuator_controls_message) is not None
    assert pack_plan(mavlink.MAVLink_statustext_message) is None  # char field: pymavlink's


def test_link_pack_of_bad_fields_fails_as_pymavlink_pack_does():
    link = Link.open("udpout:127.0.0.1:9", system_id=1, component_id=1)
    try:
        short = mavlink.MAVLink_hil_actuator_controls_message(0, [0.5] * 15, 1, 1)
        for bad in (
            mavlink.MAVLink_heartbeat_message(2, 12, 1.5, 0, 3, 3),  # float in a uint8
            mavlink.MAVLink_heartbeat_message(2, 12, 300, 0, 3, 3),  # out of range
            short,  # an array one short (pymavlink: IndexError)
        ):
            with pytest.raises(InvalidInputError, match="cannot pack"):
                link._pack(bad)
        assert link._mav.seq == 0
        long = mavlink.MAVLink_hil_actuator_controls_message(0, [0.5] * 17, 1, 1)
        assert link._pack(long) == packed(long)  # pymavlink packs the first 16, so do we
    finally:
        link.close()


def test_decode_frame_refuses_anything_but_one_good_frame():
    good = packed(heartbeat())
    assert decode_frame(good).get_type() == "HEARTBEAT"
    for bad, why in [
        (good[:-1] + bytes([good[-1] ^ 1]), "bad CRC"),
        (good[:-2], "cut short"),
        (good + good, "bytes after the frame"),
        (crafted(60000, b"\x01", crc=0), "not in the common dialect"),
        (b"\x00" + good, "start byte"),
    ]:
        with pytest.raises(InvalidInputError, match=why):
            decode_frame(bad)


# --- TCP ------------------------------------------------------------------------------------
def stream_frames() -> list[bytes]:
    return [
        packed(heartbeat(1), seq=0),
        packed(
            mavlink.MAVLink_hil_state_quaternion_message(
                1000, [1.0, 0.0, 0.0, 0.0], 0.1, 0.2, 0.3, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11
            ),
            seq=1,
        ),
        crafted(60000, b"\x05\x06", crc=0),  # unknown id, dropped in passing
        packed(mavlink.MAVLink_hil_actuator_controls_message(1000, [0.5] * 16, 0, 1), seq=2),
    ]


def test_stream_split_at_every_byte_boundary_still_decodes():
    frames = stream_frames()
    stream = b"".join(frames)
    want = [frames[0], frames[1], frames[3]]
    for cut in range(1, len(stream)):
        parser = FrameParser()
        got = parser.feed(stream[:cut]) + parser.feed(stream[cut:])
        assert [raw for _, raw in got] == want, cut
        assert parser.stats.unknown_id == 1 and parser.stats.malformed == 0
        assert parser.buffered == 0
    parser = FrameParser()  # and one byte at a time
    got = [item for k in range(len(stream)) for item in parser.feed(stream[k : k + 1])]
    assert [raw for _, raw in got] == want


def test_tcp_stream_sent_byte_by_byte_decodes():
    frames = stream_frames()
    with (
        Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1, name="autopilot") as server,
        socket.create_connection(server.local_address, timeout=1.0) as client,
    ):
        client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        assert server.accept(1.0)
        for byte in b"".join(frames):
            client.sendall(bytes([byte]))
        got = recv_until(server, 3)
        assert [r.raw for r in got] == [frames[0], frames[1], frames[3]]
        assert got[0].peer == client.getsockname()
        assert server.stats.unknown_id == 1


def test_send_many_sends_in_order_in_one_write_or_not_at_all():
    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1) as server:
        client = Link.open(f"tcp:{LOCAL}:{server.local_address[1]}", system_id=9, component_id=1)
        try:
            assert server.accept(1.0)
            bad = mavlink.MAVLink_heartbeat_message(2, 12, 1.5, 0, 3, 3)  # float in a uint8
            with pytest.raises(InvalidInputError, match="cannot pack HEARTBEAT"):
                client.send_many([heartbeat(1), bad])
            assert client.stats.frames_out == 0
            client.send_many([heartbeat(k) for k in range(5)])
            got = recv_until(server, 5)
            assert [r.msg.custom_mode for r in got] == [0, 1, 2, 3, 4]
            assert [r.msg.get_seq() for r in got] == [0, 1, 2, 3, 4]  # no gap from the failure
            assert client.stats.frames_out == 5
        finally:
            client.close()


def test_recv_frames_returns_the_checked_frames_undecoded(udpin, raw_udp):
    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1) as server:
        client = Link.open(f"tcp:{LOCAL}:{server.local_address[1]}", system_id=9, component_id=1)
        try:
            assert server.accept(1.0)
            bad = bytearray(packed(heartbeat(7)))
            bad[-1] ^= 0xFF
            client._send_stream(packed(heartbeat(1)) + bytes(bad) + packed(heartbeat(2), seq=1))
            got: list[bytes] = []
            deadline = time.monotonic() + 2.0
            while len(got) < 2 and time.monotonic() < deadline:
                got += server.recv_frames(0.1)
            assert got == [packed(heartbeat(1)), packed(heartbeat(2), seq=1)]
            assert [decode_frame(raw).custom_mode for raw in got] == [1, 2]
            assert server.stats.frames_in == 2 and server.stats.bad_crc == 1
        finally:
            client.close()
    raw_udp.sendto(packed(heartbeat(3)) + b"\x00junk", udpin.local_address)
    deadline = time.monotonic() + 2.0
    frames: list[bytes] = []
    while not frames and time.monotonic() < deadline:
        frames = udpin.recv_frames(0.1)
    assert frames == [packed(heartbeat(3))] and udpin.stats.malformed == 1


def test_a_megabyte_of_tcp_garbage_keeps_the_buffer_bounded_and_a_later_frame_decodes():
    garbage = random.Random(7).randbytes(1 << 20)
    frame = packed(heartbeat(99))
    with (
        Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1, name="autopilot") as server,
        socket.create_connection(server.local_address, timeout=2.0) as client,
    ):
        assert server.accept(1.0)
        sender = threading.Thread(target=client.sendall, args=(garbage + frame,))
        sender.start()
        try:
            got = recv_until(server, 1, timeout_s=5.0)
        finally:
            sender.join(timeout=5.0)
        assert [r.msg.custom_mode for r in got] == [99]
        stats = server.stats
        assert stats.bytes_in == len(garbage) + len(frame)
        assert stats.rx_buffer_peak < MAX_FRAME_LEN  # one incomplete frame at most
        assert stats.buffer_overflow == 0
        assert stats.junk_bytes > 0.95 * len(garbage)  # the rest: candidate frames counted
        assert stats.bad_crc + stats.unknown_id > 0


def test_peer_close_raises_link_closed_naming_the_peer_on_both_sides():
    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1, name="autopilot") as server:
        port = server.local_address[1]
        client = Link.open(f"tcp:{LOCAL}:{port}", system_id=1, component_id=1, name="simulator")
        try:
            assert server.accept(1.0)
            client.send(heartbeat(4))
            server.close()  # the simulator process goes away
            # the frame already in flight is not what the client waits for: it gets the close
            with pytest.raises(LinkClosed, match=f"simulator at 127.0.0.1:{port} closed"):
                recv_until(client, 1)
            with pytest.raises(LinkClosed, match="simulator"):  # and keeps saying so
                client.recv(0.0)
            with pytest.raises(LinkClosed, match="simulator"):
                client.send(heartbeat())
        finally:
            client.close()

    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1, name="autopilot") as server:
        client = Link.open(f"tcp:{LOCAL}:{server.local_address[1]}", system_id=1, component_id=1)
        here = client.local_address
        assert server.accept(1.0)
        client.send(heartbeat(8))
        client.close()
        got = recv_until(server, 1)  # what the peer sent before closing is delivered first
        assert [r.msg.custom_mode for r in got] == [8]
        with pytest.raises(LinkClosed, match=f"autopilot at 127.0.0.1:{here[1]} closed"):
            recv_until(server, 1)
        assert server.peers == []
        assert not server.accept(0.01)  # accept again waits for a new peer


def test_tcp_connect_refused_names_host_and_port():
    port = free_port()
    with pytest.raises(ConnectionError, match=f"simulator at 127.0.0.1:{port}") as info:
        Link.open(f"tcp:{LOCAL}:{port}", system_id=1, component_id=1, name="simulator")
    assert "refused" in str(info.value) and "start it first" in str(info.value)


def test_port_in_use_names_the_port():
    with Link.open(f"udpin:{LOCAL}:0", system_id=1, component_id=1) as first:
        port = first.local_address[1]
        with pytest.raises(LinkError, match=f"UDP port {port} .*already in use"):
            Link.open(f"udpin:{LOCAL}:{port}", system_id=1, component_id=1)
    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1) as first:
        port = first.local_address[1]
        with pytest.raises(LinkError, match=f"TCP port {port} .*already in use"):
            Link.open(f"tcpin:{LOCAL}:{port}", system_id=1, component_id=1)


def test_tcpin_accept_times_out_without_a_peer():
    with Link.open(f"tcpin:{LOCAL}:0", system_id=1, component_id=1) as server:
        t0 = time.monotonic()
        assert server.accept(0.05) is False
        assert server.recv(0.05) == []
        assert 0.09 <= time.monotonic() - t0 < 1.0
        server.send(heartbeat())  # nobody to send to yet: counted, not an error
        assert server.stats.send_errors == 1


@pytest.mark.parametrize(
    "url",
    ["udp:127.0.0.1:14550", "udpin:127.0.0.1", "udpout:127.0.0.1:0", "tcp::4560",
     "udpin:127.0.0.1:70000", "tcpin:127.0.0.1:4560?bind=1", "serial:/dev/ttyACM0"],
)  # fmt: skip
def test_bad_urls_are_refused_with_the_accepted_forms(url):
    with pytest.raises(InvalidInputError, match="link url"):
        Link.open(url, system_id=1, component_id=1)


def test_bad_ids_and_timeouts_are_refused():
    with pytest.raises(InvalidInputError, match="system_id"):
        Link.open(f"udpin:{LOCAL}:0", system_id=256, component_id=1)
    with Link.open(f"udpin:{LOCAL}:0", system_id=1, component_id=1) as link:
        for bad in (-1.0, math.nan, math.inf):
            with pytest.raises(InvalidInputError, match="timeout_s"):
                link.recv(bad)
        with pytest.raises(InvalidInputError, match="cannot pack HEARTBEAT"):
            link.send(mavlink.MAVLink_heartbeat_message(2, 12, 1.5, 0, 3, 3))  # float in uint8
    with pytest.raises(LinkError, match="closed"):
        link.send(heartbeat())


def test_sequence_numbers_wrap_at_256(udpin):
    with Link.open(f"udpout:{LOCAL}:{udpin.local_address[1]}", system_id=2, component_id=3) as tx:
        seqs = []
        for _ in range(300):
            tx.send(heartbeat())
            seqs.extend(r.msg.get_seq() for r in udpin.recv(0.0))
        seqs.extend(r.msg.get_seq() for r in recv_until(udpin, 300 - len(seqs)))
    assert seqs == [k % 256 for k in range(300)]


# --- loss -----------------------------------------------------------------------------------
def test_loss_model_drop_rate_is_binomial_and_reproducible():
    n, p = 20_000, 0.05
    model = LossModel(p, seed=11)
    drops = [model.drop() for _ in range(n)]
    sigma = math.sqrt(n * p * (1 - p))
    assert abs(sum(drops) - n * p) < 4 * sigma
    again = LossModel(p, seed=11)
    assert [again.drop() for _ in range(n)] == drops
    assert not any(LossModel(0.0, seed=1).drop() for _ in range(1000))
    assert all(LossModel(1.0, seed=1).drop() for _ in range(1000))
    for bad in (-0.1, 1.5, math.nan, "0.1"):
        with pytest.raises(InvalidInputError, match="drop_probability"):
            LossModel(bad, seed=1)


def test_lossy_link_drops_whole_frames_both_ways_and_counts_them(udpin):
    n, p = 1000, 0.2
    port = udpin.local_address[1]
    received = 0
    with Link.open(
        f"udpout:{LOCAL}:{port}", system_id=2, component_id=1, loss=LossModel(p, seed=3)
    ) as tx:
        for k in range(n):
            tx.send(heartbeat(k))
            if k % 50 == 49:  # drain as we go: the kernel's receive buffer is small
                received += len(recv_until(udpin, tx.stats.frames_out - received, 1.0))
        received += len(recv_until(udpin, tx.stats.frames_out - received, 1.0))
        dropped = tx.stats.dropped_by_loss
        sigma = math.sqrt(n * p * (1 - p))
        assert abs(dropped - n * p) < 4 * sigma
        assert tx.stats.frames_out == n - dropped == received

    # receive side: a lossy udpin drops what it reads
    with (
        Link.open(f"udpin:{LOCAL}:0", system_id=1, component_id=1, loss=LossModel(p, seed=5)) as rx,
        Link.open(f"udpout:{LOCAL}:{rx.local_address[1]}", system_id=2, component_id=1) as tx,
    ):
        got = 0
        for k in range(n):
            tx.send(heartbeat(k))
            if k % 50 == 49:
                deadline = time.monotonic() + 1.0
                while rx.stats.frames_in + rx.stats.dropped_by_loss < k + 1:
                    got += len(rx.recv(0.05))
                    assert time.monotonic() < deadline
        assert rx.stats.frames_in + rx.stats.dropped_by_loss == n
        assert abs(rx.stats.dropped_by_loss - n * p) < 4 * sigma
        assert got == rx.stats.frames_in
