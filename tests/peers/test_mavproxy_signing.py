"""MAVProxy's ``signing`` module against the autopilot process: ``signing setup PASSPHRASE``
over a link the user marked ``?trusted`` sets the vehicle's key (saved to its --signing-key
file, mode 0600); from then on MAVProxy's signed commands are obeyed, and once MAVProxy stops
signing (``signing disable``, its side only) its commands are refused and reported."""

from __future__ import annotations

import hashlib
import re
import stat

import pytest

from mavlink_bridge.signing import load_key_file
from tests.peers.test_mavproxy import MavProxy
from tests.support.sitl_processes import Processes, free_udp_port
from uautopilot.cli.sitl import free_port

pytestmark = pytest.mark.slow
PASSPHRASE = "correct-horse-battery-staple"


def test_signing_setup_then_signed_commands_then_unsigned_ones_refused(tmp_path):
    sim_port, gcs_port = free_port(), free_udp_port()
    key_file = tmp_path / "vehicle.key"
    state = tmp_path / "mavproxy"
    state.mkdir()
    with Processes(tmp_path) as procs:
        procs.start_sim(sim_port, speed_factor=1.0)
        procs.start_autopilot(
            sim_port,
            gcs_port,
            gcs_url=f"udpout:127.0.0.1:{gcs_port}?trusted",
            extra=(f"--signing-key={key_file}",),
        )
        mp = MavProxy(f"udpin:127.0.0.1:{gcs_port}", state, tmp_path / "mavproxy.log")
        try:
            mp.expect(r"Detected vehicle 1:1", 30.0)
            mp.expect(r"Received (\d+) parameters", 20.0)
            assert not key_file.exists()
            mp.send(f"signing setup {PASSPHRASE}")
            mp.expect(r"Setup signing key", 5.0)
            mp.expect(r"signing key set \(saved to vehicle\.key\)", 5.0)
            key, _ = load_key_file(key_file)
            assert key == hashlib.sha256(PASSPHRASE.encode()).digest()
            assert stat.S_IMODE(key_file.stat().st_mode) == 0o600

            mp.send("arm throttle")  # signed now: obeyed
            mp.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 10.0)
            mp.send("disarm")
            mp.expect(r"COMMAND_ACK: COMPONENT_ARM_DISARM: ACCEPTED", 10.0)

            mp.send("signing disable")  # MAVProxy's side only: it sends unsigned again
            mp.expect(r"Disabled signing", 5.0)
            seen = len(mp.lines)
            mp.send("arm throttle")
            mp.expect(r"refused \d+ frames: \d+ unsigned", 10.0)
            mp.send("status HEARTBEAT")  # a later line: everything before it has been read
            mp.expect(r"HEARTBEAT", 5.0)
            # MAVProxy may print the first arm's ARMED late; after the DISARMED that followed
            # it, nothing may arm again
            lines = [line.strip() for line in mp.lines]
            disarmed = [i for i, line in enumerate(lines) if "DISARMED" in line]
            after = lines[disarmed[-1] + 1 :] if disarmed else lines[seen:]
            assert not [x for x in after if re.search(r"(^|> )ARMED$", x)], after
            assert not any("ARM_DISARM: ACCEPTED" in line for line in mp.lines[seen:])
            procs.check_running()
        finally:
            mp.close()
    assert "Traceback" not in procs.output("autopilot")
