"""``uautopilot sitl --vehicle V`` without a mission serves that vehicle to a ground station
(it used to serve the quadrotor whatever ``--vehicle`` said)."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest

from mavlink_bridge.framing import mavlink
from mavlink_bridge.link import Link
from tests.support.common import REPO
from uautopilot.cli.sitl import free_port


@pytest.mark.slow
@pytest.mark.parametrize(
    ("vehicle", "mav_type"),
    [("f16", mavlink.MAV_TYPE_FIXED_WING), ("quadrotor", mavlink.MAV_TYPE_QUADROTOR)],
)
def test_serve_runs_the_vehicle_asked_for(tmp_path, vehicle, mav_type):
    sim_port, gcs_port = free_port(), free_port(socket.SOCK_DGRAM)
    code = (
        "import sys; from uautopilot.cli.sitl import serve; "
        f"sys.exit(serve(sim_port={sim_port}, gcs_urls=('udpout:127.0.0.1:{gcs_port}',), "
        f"vehicle={vehicle!r}))"
    )
    gcs = Link.open(f"udpin:127.0.0.1:{gcs_port}", system_id=255, component_id=190, name="gcs")
    with open(tmp_path / "serve.log", "w") as log:
        parent = subprocess.Popen([sys.executable, "-c", code], stdout=log, stderr=log, cwd=REPO)
    try:
        seen = None
        deadline = time.monotonic() + 60.0  # two interpreters start, the F-16 trims
        while seen is None and time.monotonic() < deadline and parent.poll() is None:
            for rx in gcs.recv(0.2):
                msg = rx.msg
                if msg.get_type() == "HEARTBEAT" and msg.get_srcSystem() == 1:
                    seen = msg
        assert seen is not None, (tmp_path / "serve.log").read_text()[-2000:]
        assert seen.type == mav_type
    finally:
        gcs.close()
        parent.send_signal(signal.SIGTERM)
        try:
            parent.wait(20)
        except subprocess.TimeoutExpired:
            parent.kill()
            parent.wait(5)
