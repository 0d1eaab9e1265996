"""A photo the mission's camera took (``PhotoTaken``), as PX4 tells it: CAMERA_TRIGGER (time and
number, PX4's camera_trigger module) and CAMERA_IMAGE_CAPTURED (the geotag: where it was taken,
PX4's camera_feedback module, which gives a capture its trigger's number). No I/O: the caller
sends them.

CAMERA_IMAGE_CAPTURED: lat / lon in 1e-7 deg, alt in mm AMSL, relative_alt in mm above home,
from the photo's local NED position and home; ``q`` the camera's attitude, here the gimbal's
last commanded pitch and yaw (0 where none was given: the mission carries no more);
camera_id 0 (deprecated in MAVLink: the component id tells cameras apart); capture_result 1
(taken); no file URL (there is no camera to store one).
"""

from __future__ import annotations

import math

from mavlink_bridge.framing import mavlink
from uautopilot.frames import euler_to_quaternion
from uautopilot.geodesy import ned_to_geodetic
from uautopilot.mission.model import HomePosition
from uautopilot.vehicles.events import PhotoTaken


def photo_messages(event: PhotoTaken, home: HomePosition, time_usec: int) -> list:
    """CAMERA_TRIGGER and CAMERA_IMAGE_CAPTURED of ``event``, stamped ``time_usec`` (the
    vehicle's clock at the step the photo was taken)."""
    ph = event.photo
    lat, lon, alt = ned_to_geodetic(ph.north_m, ph.east_m, ph.down_m, home)
    pitch = math.radians(ph.gimbal_pitch_deg or 0.0)
    yaw = math.radians(ph.gimbal_yaw_deg or 0.0)
    return [
        mavlink.MAVLink_camera_trigger_message(int(time_usec), event.index),
        mavlink.MAVLink_camera_image_captured_message(
            int(time_usec) // 1000,
            0,  # time_utc: unknown (no real clock on simulated time)
            0,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            round(-ph.down_m * 1000.0),
            list(euler_to_quaternion(0.0, pitch, yaw)),
            event.index,
            1,
            b"",
        ),
    ]
