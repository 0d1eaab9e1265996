"""The .tlog writer against pymavlink's own log reader, and the reader against damaged files."""

from __future__ import annotations

import subprocess
import sys
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.link import Link
from mavlink_bridge.tlog import TlogReader, TlogWriter
from uautopilot.errors import InvalidInputError

T0 = 1_700_000_000_000_000  # unix microseconds (Nov 2023)


def messages() -> list[mavlink.MAVLink_message]:
    return [
        mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 129, 4 << 16, 4, 3
        ),
        mavlink.MAVLink_attitude_message(1000, 0.1, -0.2, 0.3, 0.0, 0.01, 0.0),
        mavlink.MAVLink_hil_state_quaternion_message(
            4000, [1.0, 0.0, 0.0, 0.0], 0.1, 0.2, 0.3, 473977418, 85455938, 488000,
            1, 2, 3, 0, 0, 0, 0, -1000,
        ),
        mavlink.MAVLink_statustext_message(mavlink.MAV_SEVERITY_INFO, b"mission started"),
        mavlink.MAVLink_hil_actuator_controls_message(4000, [0.5] * 16, 0, 1),
    ]  # fmt: skip


def write_log(path, count: int = 10) -> tuple[list[int], list[bytes], list[int]]:
    """``count`` records cycling through messages(); returns times, frames, record offsets."""
    mav = mavlink.MAVLink(None, 1, 1)
    msgs = messages()
    times, frames, offsets = [], [], []
    offset = 0
    with TlogWriter(path) as log:
        for k in range(count):
            raw = msgs[k % len(msgs)].pack(mav)
            mav.seq = (mav.seq + 1) & 0xFF
            log.write(raw, T0 + 4000 * k)
            times.append(T0 + 4000 * k)
            frames.append(raw)
            offsets.append(offset)
            offset += 8 + len(raw)
    return times, frames, offsets


def test_mavlogdump_reads_what_we_write(tmp_path):
    path = tmp_path / "flight.tlog"
    write_log(path, 5)
    out = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", str(path)],
        capture_output=True,
        text=True,
        timeout=30,
        check=True,
    ).stdout
    lines = [line for line in out.splitlines() if line.strip()]
    kinds = ["HEARTBEAT", "ATTITUDE", "HIL_STATE_QUATERNION", "STATUSTEXT", "HIL_ACTUATOR_CONTROLS"]
    assert [next(k for k in kinds if f" {k} {{" in line) for line in lines] == kinds
    assert "mission started" in lines[3]
    assert lines[0].startswith(time.strftime("%Y-%m-%d", time.localtime(T0 / 1e6)))


def test_reader_round_trip(tmp_path):
    path = tmp_path / "ok.tlog"
    times, frames, offsets = write_log(path, 12)
    reader = TlogReader(path)
    records = list(reader.records())
    assert [r.time_usec for r in records] == times
    assert [r.raw for r in records] == frames
    assert [r.offset for r in records] == offsets
    assert records[1].msg.pitch == pytest.approx(-0.2)
    assert reader.damage == [] and reader.unknown == 0
    assert [t for t, _ in reader] == times  # plain iteration: (time_usec, msg)


def test_truncated_log_yields_every_whole_record_and_names_the_offset(tmp_path):
    path = tmp_path / "cut.tlog"
    times, frames, offsets = write_log(path, 8)
    data = path.read_bytes()
    path.write_bytes(data[: offsets[-1] + 8 + len(frames[-1]) // 2])  # killed mid-record
    reader = TlogReader(path)
    assert [t for t, _ in reader] == times[:-1]
    assert len(reader.damage) == 1
    assert reader.damage[0].offset == offsets[-1]
    assert reader.damage[0].length == 8 + len(frames[-1]) // 2
    assert "truncated" in reader.damage[0].reason

    path.write_bytes(data[: offsets[-1] + 5])  # cut inside the timestamp
    reader = TlogReader(path)
    assert len(list(reader)) == 7
    assert [(d.offset, d.length) for d in reader.damage] == [(offsets[-1], 5)]


def test_corrupted_record_is_skipped_and_the_reader_resynchronises(tmp_path):
    path = tmp_path / "bad.tlog"
    times, frames, offsets = write_log(path, 10)
    data = bytearray(path.read_bytes())
    data[offsets[3] + 8 + 12] ^= 0x55  # a payload byte of record 3: its CRC no longer matches
    garbage = b"\xfd\xff\x00junk\xfe\x10"
    data[offsets[7] : offsets[7]] = garbage  # bytes inserted before record 7
    path.write_bytes(bytes(data))

    reader = TlogReader(path)
    got = [t for t, _ in reader]
    assert got == times[:3] + times[4:]
    assert [d.offset for d in reader.damage] == [offsets[3], offsets[7]]
    assert reader.damage[0].reason == "bad CRC"
    assert reader.damage[0].length == 8 + len(frames[3])
    assert reader.damage[1].length == len(garbage)


def test_a_corrupted_timestamp_is_damage_not_a_jump_in_time(tmp_path):
    path = tmp_path / "ts.tlog"
    times, _, offsets = write_log(path, 6)
    data = bytearray(path.read_bytes())
    data[offsets[2]] ^= 0x40  # the top byte of record 2's timestamp: far in the future
    path.write_bytes(bytes(data))
    reader = TlogReader(path)
    assert [t for t, _ in reader] == times[:2] + times[3:]
    assert [d.offset for d in reader.damage] == [offsets[2]]
    assert "timestamp" in reader.damage[0].reason


def test_frames_of_another_dialect_are_skipped_not_damage(tmp_path):
    path = tmp_path / "other.tlog"
    mav = mavlink.MAVLink(None, 1, 1)
    hb = messages()[0].pack(mav)
    # ardupilotmega's AHRS (163) has no place in common: a whole, unknown frame
    other = bytes([0xFD, 2, 0, 0, 0, 1, 1, 163, 0, 0, 0x01, 0x02, 0x33, 0x44])
    with TlogWriter(path) as log:
        log.write(hb, T0)
        log.write(other, T0 + 1)
        log.write(hb, T0 + 2)
    reader = TlogReader(path)
    assert [t for t, _ in reader] == [T0, T0 + 2]
    assert reader.damage == [] and reader.unknown == 1


def test_link_logs_both_directions_with_wall_clock_stamps(tmp_path):
    path = tmp_path / "link.tlog"
    before = time.time_ns() // 1000
    with (
        TlogWriter(path) as log,
        Link.open("udpin:127.0.0.1:0", system_id=1, component_id=1, tlog=log) as vehicle,
        Link.open(
            f"udpout:127.0.0.1:{vehicle.local_address[1]}", system_id=255, component_id=190
        ) as gcs,
    ):
        gcs.send(messages()[0])
        got = []
        deadline = time.monotonic() + 2.0
        while not got and time.monotonic() < deadline:
            got = vehicle.recv(0.05)
        vehicle.send(messages()[1])
    after = time.time_ns() // 1000
    records = list(TlogReader(path).records())
    assert [(r.msg.get_type(), r.msg.get_srcSystem()) for r in records] == [
        ("HEARTBEAT", 255),  # received
        ("ATTITUDE", 1),  # sent
    ]
    assert all(before <= r.time_usec <= after for r in records)
    assert records[0].raw == got[0].raw


def test_writer_refuses_bad_input(tmp_path):
    with TlogWriter(tmp_path / "x.tlog") as log:
        with pytest.raises(InvalidInputError, match="time_usec"):
            log.write(b"\xfd", -1)
        with pytest.raises(InvalidInputError, match="frame"):
            log.write(b"", 0)
    with pytest.raises(InvalidInputError, match="cannot create"):
        TlogWriter(tmp_path / "missing" / "x.tlog")
    with pytest.raises(InvalidInputError, match="cannot read"):
        TlogReader(tmp_path / "nope.tlog")
