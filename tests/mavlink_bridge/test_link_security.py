"""Where the links bind and whom they hear (docs/mavlink.md §13): loopback unless the URL
names another address; udpout hears only its target; udpin its first (or a given) peer."""

from __future__ import annotations

import socket
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.link import Link
from uautopilot.errors import InvalidInputError

LOCAL = "127.0.0.1"


def heartbeat(mode: int = 0) -> bytes:
    msg = mavlink.MAVLink_heartbeat_message(6, 8, 0, mode, 0, 3)
    return msg.pack(mavlink.MAVLink(None, 255, 190))


def recv_until(link: Link, n: int, limit_s: float = 2.0) -> list:
    got, deadline = [], time.monotonic() + limit_s
    while len(got) < n and time.monotonic() < deadline:
        got += link.recv(0.05)
    return got


def udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOCAL, 0))
    s.settimeout(1.0)
    return s


@pytest.mark.parametrize(
    "url",
    ["udpin::0", "udpin:127.0.0.1:0", "udpout:127.0.0.1:14999", "udpout:localhost:14999"],
)
def test_links_bind_loopback_unless_told_otherwise(url):
    with Link.open(url, system_id=1, component_id=1) as link:
        assert link.local_address[0] == LOCAL


def test_tcpin_without_a_host_listens_on_loopback():
    with Link.open("tcpin::0", system_id=1, component_id=1) as link:
        assert link.local_address[0] == LOCAL


def test_another_interface_only_when_the_url_names_it():
    with Link.open("udpin:0.0.0.0:0", system_id=1, component_id=1) as link:
        assert link.local_address[0] == "0.0.0.0"
    with Link.open("udpout:127.0.0.1:14999?bind=127.0.0.2:0", system_id=1, component_id=1) as l2:
        assert l2.local_address[0] == "127.0.0.2"


def test_udpout_hears_only_the_address_it_sends_to():
    gcs, stranger = udp_socket(), udp_socket()
    link = Link.open(f"udpout:{LOCAL}:{gcs.getsockname()[1]}", system_id=1, component_id=1)
    try:
        for _ in range(5):
            stranger.sendto(heartbeat(66), link.local_address)
        gcs.sendto(heartbeat(1), link.local_address)
        got = recv_until(link, 1)
        time.sleep(0.05)
        got += link.recv(0.05)
        assert [r.msg.custom_mode for r in got] == [1]
        assert link.stats.foreign_datagrams == 5
    finally:
        link.close()
        gcs.close()
        stranger.close()


def test_udpin_first_peer_locks_the_link_and_a_fixed_peer_is_the_only_one():
    first, second = udp_socket(), udp_socket()
    link = Link.open(f"udpin:{LOCAL}:0", system_id=1, component_id=1)
    try:
        first.sendto(heartbeat(1), link.local_address)
        assert len(recv_until(link, 1)) == 1
        second.sendto(heartbeat(2), link.local_address)
        time.sleep(0.05)
        assert link.recv(0.05) == []
        assert link.peers == [first.getsockname()]
        assert link.stats.foreign_datagrams == 1
        link.send(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))
        assert first.recv(512)
        second.setblocking(False)
        with pytest.raises(BlockingIOError):
            second.recv(512)
    finally:
        link.close()
    fixed = f"udpin:{LOCAL}:0?peer={LOCAL}:{second.getsockname()[1]}"
    link = Link.open(fixed, system_id=1, component_id=1)
    try:
        first.sendto(heartbeat(1), link.local_address)
        second.sendto(heartbeat(2), link.local_address)
        got = recv_until(link, 1)
        time.sleep(0.05)
        got += link.recv(0.05)
        assert [r.msg.custom_mode for r in got] == [2]
    finally:
        link.close()
        first.close()
        second.close()


def test_send_many_to_one_peer_of_an_open_udpin():
    a, b = udp_socket(), udp_socket()
    link = Link.open(f"udpin:{LOCAL}:0?peer=any", system_id=1, component_id=1)
    try:
        a.sendto(heartbeat(1), link.local_address)
        b.sendto(heartbeat(2), link.local_address)
        assert len(recv_until(link, 2)) == 2
        link.send_many([mavlink.MAVLink_heartbeat_message(2, 12, 0, 7, 3, 3)], b.getsockname())
        assert b.recv(512)
        a.setblocking(False)
        with pytest.raises(BlockingIOError):
            a.recv(512)
    finally:
        link.close()
        a.close()
        b.close()


@pytest.mark.parametrize(
    ("url", "words"),
    [
        ("udpin:127.0.0.1:0?peer=some", "peer='some'"),
        ("udpout:127.0.0.1:1?peer=first", "unknown option 'peer=first'"),
        ("udpin:127.0.0.1:0?colour=red", "the options are bind"),
        ("udpout:127.0.0.1:1?bind=x", "bind port 'x'"),
    ],
)
def test_bad_url_options_are_named(url, words):
    with pytest.raises(InvalidInputError, match=words.replace("(", r"\(").replace("?", r"\?")):
        Link.open(url, system_id=1, component_id=1)


def test_trusted_is_a_flag_of_the_url():
    with Link.open("udpin:127.0.0.1:0?trusted", system_id=1, component_id=1) as t:
        assert t.trusted
    with Link.open("udpin:127.0.0.1:0", system_id=1, component_id=1) as u:
        assert not u.trusted


def test_the_autopilot_and_the_simulator_bind_loopback_by_default():
    from mavlink_bridge.runtime import AutopilotRuntime, RuntimeConfig
    from sim.server import SimulatorServer

    server = SimulatorServer(port=0)
    try:
        host, port = server.open()
        assert host == LOCAL
        runtime = AutopilotRuntime(RuntimeConfig(sim_url=f"tcp:{LOCAL}:{port}"))
        try:
            assert [link.url.kind for link in runtime.endpoint.links] == ["udpout", "udpout"]
            assert [link.local_address[0] for link in runtime.endpoint.links] == [LOCAL, LOCAL]
            assert [link.peers for link in runtime.endpoint.links] == [
                [(LOCAL, 14550)],
                [(LOCAL, 14540)],
            ]
        finally:
            runtime.close()
    finally:
        server.close()
