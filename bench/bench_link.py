"""Benchmark of the MAVLink link: lockstep-style round trips between two processes over loopback.

One round trip is what a lockstep simulator step costs on the wire: the "simulator" (this
process) sends the state (HIL_STATE_QUATERNION alone, or with HIL_SENSOR and HIL_GPS: "state
msgs" 1 or 3; one by one with ``send`` or in one write with ``send_many``) and waits for the
"autopilot" (a child process) to answer with one HIL_ACTUATOR_CONTROLS, which it sends once it
has the whole state. Both sides use ``mavlink_bridge.link.Link`` (pymavlink's pack, a socket,
FrameParser and decode_frame) over 127.0.0.1 TCP (simulator ``tcpin``, autopilot ``tcp``) and
UDP (simulator ``udpin``, autopilot ``udpout``). The table shows the median, min and max over
``--runs`` repeats of round trips per second; "1-process" is the same exchange with both links
in this process taking turns (no scheduler wake-up between processes: the CPU cost alone).
Above it, the in-process cost of packing and of parsing one frame of each message.

A 250 Hz lockstep flight at 20x real time needs 5,000 round trips/s with the control, the
physics and the telemetry still to fit in, so the transport alone must be well above that.
The machine is shared: expect factors of 2 between runs on the two-process rows.

Run: .venv/bin/python bench/bench_link.py [--runs 5] [--trips 3000] [--messages 3]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

from mavlink_bridge.framing import FrameParser, mavlink
from mavlink_bridge.link import Link


def state_messages(step: int, count: int) -> list[mavlink.MAVLink_message]:
    t = step * 4000
    msgs = [
        mavlink.MAVLink_hil_state_quaternion_message(
            t,
            [1.0, 0.0, 0.0, 0.0],
            0.01,
            -0.02,
            0.03,
            473977418,
            85455938,
            488000,
            10,
            -20,
            30,
            0,
            0,
            1,
            2,
            -981,
        ),
        mavlink.MAVLink_hil_sensor_message(
            t,
            0.1,
            0.2,
            -9.81,
            0.01,
            0.02,
            0.03,
            0.2,
            0.0,
            0.4,
            1013.2,
            0.0,
            12.0,
            20.0,
            0x1FFF,
            0,
        ),
        mavlink.MAVLink_hil_gps_message(
            t,
            3,
            473977418,
            85455938,
            488000,
            100,
            100,
            50,
            10,
            -20,
            30,
            9000,
            10,
            0,
            0,
        ),
    ]
    return msgs[:count]


def actuator_message(t: int) -> mavlink.MAVLink_message:
    return mavlink.MAVLink_hil_actuator_controls_message(
        t, [0.55, 0.56, 0.57, 0.58] + [0.0] * 12, 0, 1
    )


def serve_autopilot(url: str, count: int) -> None:
    """Child process: answer each complete state with HIL_ACTUATOR_CONTROLS until the
    simulator goes away (TCP) or stays silent for 0.5 s after the first state (UDP)."""
    with Link.open(url, system_id=1, component_id=1, name="simulator") as link:
        if link.kind == "udpout":
            link.send(mavlink.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3))  # make us heard
        seen = 0
        silence_s = 10.0  # until the first state
        last = time.monotonic()
        while time.monotonic() - last < silence_s:
            try:
                received = link.recv(0.1)
            except ConnectionError:
                return
            for r in received:
                last = time.monotonic()
                silence_s = 0.5
                seen += 1
                if seen == count:
                    seen = 0
                    link.send(actuator_message(r.msg.time_usec))


def round_trips_per_s(kind: str, count: int, trips: int, batch: bool) -> float:
    """One run: start a child autopilot, time ``trips`` round trips, return trips per second."""
    server_url = "tcpin:127.0.0.1:0" if kind == "tcp" else "udpin:127.0.0.1:0"
    with Link.open(server_url, system_id=1, component_id=51, name="autopilot") as sim:
        port = sim.local_address[1]
        child_url = f"tcp:127.0.0.1:{port}" if kind == "tcp" else f"udpout:127.0.0.1:{port}"
        child = subprocess.Popen(
            [sys.executable, __file__, "--serve", child_url, "--messages", str(count)]
        )
        try:
            deadline = time.monotonic() + 10.0
            if kind == "tcp":
                while not sim.accept(0.5):
                    if time.monotonic() > deadline:
                        raise RuntimeError("the autopilot child did not connect within 10 s")
            else:
                while not sim.recv(0.5):
                    if time.monotonic() > deadline:
                        raise RuntimeError("the autopilot child was not heard within 10 s")
            states = [state_messages(k, count) for k in range(trips + 100)]

            def trip(k: int) -> None:
                if batch:
                    sim.send_many(states[k])
                else:
                    for msg in states[k]:
                        sim.send(msg)
                while True:
                    received = sim.recv(2.0)
                    if not received:
                        raise RuntimeError(f"no HIL_ACTUATOR_CONTROLS for step {k} within 2 s")
                    if any(r.msg.get_type() == "HIL_ACTUATOR_CONTROLS" for r in received):
                        return

            for k in range(100):  # warm-up
                trip(k)
            t0 = time.perf_counter()
            for k in range(100, 100 + trips):
                trip(k)
            elapsed = time.perf_counter() - t0
        finally:
            sim.close()
            try:
                child.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()
    return trips / elapsed


def in_process_round_trips_per_s(kind: str, count: int, trips: int, batch: bool) -> float:
    """The same round trip with both links in this process, taking turns: the CPU cost of
    the wire path without the scheduler's wake-up latency between two processes."""
    if kind == "tcp":
        sim = Link.open("tcpin:127.0.0.1:0", system_id=1, component_id=51)
        ap = Link.open(f"tcp:127.0.0.1:{sim.local_address[1]}", system_id=1, component_id=1)
        sim.accept(1.0)
    else:
        sim = Link.open("udpin:127.0.0.1:0", system_id=1, component_id=51)
        ap = Link.open(f"udpout:127.0.0.1:{sim.local_address[1]}", system_id=1, component_id=1)
        ap.send(actuator_message(0))
        sim.recv(1.0)
    with sim, ap:
        states = [state_messages(k, count) for k in range(trips)]
        t0 = time.perf_counter()
        for k in range(trips):
            if batch:
                sim.send_many(states[k])
            else:
                for msg in states[k]:
                    sim.send(msg)
            got = 0
            while got < count:
                got += len(ap.recv(1.0))
            ap.send(actuator_message(states[k][0].time_usec))
            while not sim.recv(1.0):
                pass
        return trips / (time.perf_counter() - t0)


def codec_costs(repeats: int) -> list[tuple[str, int, float, float]]:
    """(message, frame bytes, pack us, parse us) measured in-process."""
    mav = mavlink.MAVLink(None, 1, 1)
    parser = FrameParser()
    rows = []
    for msg in [*state_messages(0, 3), actuator_message(0)]:
        raw = msg.pack(mav)
        t0 = time.perf_counter()
        for _ in range(repeats):
            msg.pack(mav)
        pack_us = (time.perf_counter() - t0) / repeats * 1e6
        t0 = time.perf_counter()
        for _ in range(repeats):
            parser.parse_datagram(raw)
        parse_us = (time.perf_counter() - t0) / repeats * 1e6
        rows.append((msg.get_type(), len(raw), pack_us, parse_us))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5, help="repeats per row (median is shown)")
    ap.add_argument("--trips", type=int, default=3000, help="round trips timed per repeat")
    ap.add_argument("--serve", help=argparse.SUPPRESS)
    ap.add_argument("--messages", type=int, default=None, help="state messages per step (1-3)")
    args = ap.parse_args()
    if args.serve:
        serve_autopilot(args.serve, args.messages or 1)
        return
    print(f"{'message':<24}{'bytes':>7}{'pack us':>10}{'parse us':>10}")
    for name, size, pack_us, parse_us in codec_costs(20000):
        print(f"{name:<24}{size:>7}{pack_us:>10.1f}{parse_us:>10.1f}")
    print()
    print(f"round trips over 127.0.0.1, two processes, median of {args.runs} x {args.trips}")
    print("(the rows take turns within each repeat, so a burst of load hits them all)")
    counts = [args.messages] if args.messages else [1, 3]
    rows = [("tcp", 1, False), ("udp", 1, False)] if 1 in counts else []
    if 3 in counts or args.messages not in (None, 1):
        count = args.messages or 3
        rows += [("tcp", count, False), ("tcp", count, True), ("udp", count, False)]
    rates: dict[tuple[str, int, bool], list[float]] = {row: [] for row in rows}
    in_process: dict[tuple[str, int, bool], list[float]] = {row: [] for row in rows}
    for _ in range(args.runs):
        for kind, count, batch in rows:
            rate = round_trips_per_s(kind, count, args.trips, batch)
            rates[(kind, count, batch)].append(rate)
            rate = in_process_round_trips_per_s(kind, count, args.trips, batch)
            in_process[(kind, count, batch)].append(rate)
    print(
        f"{'transport':<10}{'state msgs':>11}{'sent with':>11}{'trips/s':>10}{'min':>9}"
        f"{'max':>9}{'1-process':>11}"
    )
    for (kind, count, batch), values in rates.items():
        how = "send_many" if batch else "send"
        one = statistics.median(in_process[(kind, count, batch)])
        print(
            f"{kind:<10}{count:>11}{how:>11}{statistics.median(values):>10.0f}"
            f"{min(values):>9.0f}{max(values):>9.0f}{one:>11.0f}"
        )
    print("1-process: both links in this process taking turns (no wake-up latency): the CPU cost")


if __name__ == "__main__":
    main()
