"""Output hygiene: the STATUSTEXT limiter and the routes of replies; the authority's rules."""

from __future__ import annotations

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.authority import Authority, AuthorityConfig, parse_sysid_range
from mavlink_bridge.gcs.routing import Routes, StatusTextLimiter, target_of
from mavlink_bridge.gcs.telemetry import statustext
from uautopilot.errors import InvalidInputError


def texts(msgs) -> list[str]:
    return [m.text if isinstance(m.text, str) else m.text.decode() for m in msgs]


def test_a_flood_of_distinct_texts_gets_ten_a_second_and_one_suppressed_line():
    lim = StatusTextLimiter(per_second=10)
    sent = []
    for k in range(1000):  # 1,000 texts in one second
        sent += lim.filter(statustext(4, f"bad setpoint {k}"), now_s=k / 1000.0)
    assert len(sent) == 10
    assert lim.suppressed == 990
    later = lim.flush(now_s=2.0)  # the flood is over: the count is told once
    assert texts(later) == ["990 messages suppressed"]
    assert lim.flush(now_s=3.0) == []


def test_texts_over_a_minute_never_exceed_the_rate():
    lim = StatusTextLimiter(per_second=10)
    per_second = [0] * 60
    for k in range(60 * 500):  # 500 texts a second for a minute
        t = k / 500.0
        out = lim.filter(statustext(4, f"x{k}"), now_s=t)
        per_second[int(t)] += len(out)
    assert max(per_second) <= 10
    assert sum(per_second) >= 60 * 8  # 10 per 1.2 s window: 8.3 a second sustained


def test_the_same_text_repeated_is_sent_once_a_second():
    lim = StatusTextLimiter()
    sent = []
    for k in range(100):
        sent += lim.filter(statustext(4, "GCS link lost"), now_s=k * 0.02)  # 2 s of repeats
    assert texts(sent) == ["GCS link lost", "49 messages suppressed", "GCS link lost"]
    assert texts(lim.flush(now_s=5.0)) == ["49 messages suppressed"]
    assert lim.suppressed_total == 98


def test_a_chunked_text_counts_once_and_its_chunks_stay_together():
    lim = StatusTextLimiter(per_second=1)
    long = statustext(4, "y" * 120)  # three chunks
    assert len(lim.filter(long, now_s=0.0)) == 3
    second = statustext(4, "z" * 120)
    assert lim.filter(second, now_s=0.1) == []  # no token: none of its chunks
    other = [mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)]
    assert lim.filter(other, now_s=0.2) == other  # other messages are not limited


def test_routes_find_the_component_then_the_system():
    routes = Routes()
    routes.learn(255, 190, 0, ("127.0.0.1", 14550))
    routes.learn(245, 190, 1, ("127.0.0.1", 14540))
    assert routes.find(245, 190) == (1, ("127.0.0.1", 14540))
    assert routes.find(255, 0) == (0, ("127.0.0.1", 14550))
    assert routes.find(66, 1) is None
    ack = mavlink.MAVLink_command_ack_message(400, 0, 0, 0, 245, 190)
    assert target_of(ack) == (245, 190)
    assert target_of(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3)) is None


def test_authority_admits_ground_station_ids_addressed_to_us_only():
    auth = Authority(AuthorityConfig(gcs_sysids=(245, 255)))

    def cmd(src: int, target=(1, 1)):
        m = mavlink.MAVLink_command_long_message(*target, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        m.pack(mavlink.MAVLink(None, src, 190))  # gives it a header with the sender
        return m

    assert auth.admit(cmd(255)) and auth.admit(cmd(245)) and auth.admit(cmd(250, (0, 0)))
    assert not auth.admit(cmd(66)) and not auth.admit(cmd(244))
    assert not auth.admit(cmd(255, (2, 1))) and not auth.admit(cmd(255, (1, 100)))
    assert auth.refused == {"sysid 66": 1, "sysid 244": 1}
    assert auth.not_for_us == 2  # another system's traffic: counted, never reported
    (report,) = auth.report(now_wall=100.0)
    assert texts([report]) == ["refused 2 frames: 1 sysid 66, 1 sysid 244"]
    auth.note_link_counts({"foreign_datagrams": 30})
    assert auth.report(now_wall=100.5) == []  # at most once a second
    assert "30 stranger address" in "".join(texts(auth.report(now_wall=101.0)))


def test_sysid_ranges_parse_and_bad_ones_are_named():
    assert parse_sysid_range("245-255") == (245, 255)
    assert parse_sysid_range("255") == (255, 255)
    for bad in ("0-3", "255-245", "x", "1-300"):
        with pytest.raises(InvalidInputError, match="ground-station system ids"):
            parse_sysid_range(bad)
