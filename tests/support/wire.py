"""Messages as the wire carries them, for the tests that drive the bridge without sockets."""

from __future__ import annotations

from mavlink_bridge.framing import decode_frame, mavlink

#: the sender ids the tests use: QGroundControl / MAVProxy, MAVSDK, the vehicle
GCS = (255, 190)
MAVSDK = (245, 190)
VEHICLE = (1, 1)


def wire(msg, src: tuple[int, int] = GCS):
    """``msg`` packed as sent by ``src`` (system, component) and parsed back: what a receiver
    sees (the sender ids, the float32 rounding, MAVLink 2's trailing-zero truncation)."""
    parsed = decode_frame(msg.pack(mavlink.MAVLink(None, srcSystem=src[0], srcComponent=src[1])))
    assert parsed.get_type() == msg.get_type()
    return parsed
