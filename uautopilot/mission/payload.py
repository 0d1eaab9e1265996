"""Where a camera would be: the camera and gimbal items of a mission, acted on and recorded.

Pure: ``Camera.command(item, t, position)`` when the mission reaches a camera or gimbal item,
``Camera.update(t, position)`` every step; ``photos`` and ``actions`` are the record. No camera
is driven (there is none); what a camera would have done is what is recorded. Positions are the
vehicle's, local NED with the origin at home, metres; t is the mission's time in seconds.

Semantics (PX4's camera_trigger and camera protocol, which ArduPilot's AP_Camera matches here):
- DO_SET_CAM_TRIGG_DIST: param1 the distance D (m, 0 stops distance triggering), param3 1 takes
  one photo at once. While on, a photo is taken each time the vehicle is D metres (horizontal
  ground distance, as PX4 measures it) from where the last photo was taken or triggering began.
- DO_SET_CAM_TRIGG_INTERVAL: param1 the interval (ms, 0 stops); a photo at once and then one
  every interval.
- IMAGE_START_CAPTURE: param2 the interval (s), param3 the number of photos (0: until
  IMAGE_STOP_CAPTURE). Interval 0: param3 photos (at least one) at once. IMAGE_STOP_CAPTURE and
  a DO_SET_CAM_TRIGG_INTERVAL of 0 stop time triggering.
- DO_DIGICAM_CONTROL: param5 (x) 1 takes a photo (the shooting command); other fields recorded.
- DO_MOUNT_CONTROL (param1 pitch, param3 yaw, deg) and DO_GIMBAL_MANAGER_PITCHYAW (param1 pitch,
  param2 yaw, deg; NaN: unchanged) point the gimbal; each photo records the pointing.
- VIDEO_START_CAPTURE / VIDEO_STOP_CAPTURE, SET_CAMERA_MODE, SET_CAMERA_ZOOM / FOCUS,
  DO_DIGICAM_CONFIGURE, DO_MOUNT_CONFIGURE, DO_GIMBAL_MANAGER_CONFIGURE: recorded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uautopilot.mission.model import MavCmd, MissionItem, command_name

_EPS = 1e-9


@dataclass(frozen=True)
class PhotoRecord:
    """A photo the camera would have taken.

    seq: the item that caused it (the trigger item for distance / interval photos).
    t_s: mission time, s. north_m, east_m, down_m: the vehicle's position, local NED.
    trigger: "distance", "interval", "capture" or "shot" (DO_DIGICAM_CONTROL).
    gimbal_pitch_deg, gimbal_yaw_deg: the last gimbal command, or None if none was given.
    """

    seq: int
    t_s: float
    north_m: float
    east_m: float
    down_m: float
    trigger: str
    gimbal_pitch_deg: float | None = None
    gimbal_yaw_deg: float | None = None


@dataclass(frozen=True)
class PayloadAction:
    """A camera or gimbal item as it was acted on: seq, mission time and what it did."""

    seq: int
    t_s: float
    text: str


class Camera:
    """The camera and gimbal a mission commands (module docstring)."""

    def __init__(self) -> None:
        self.photos: list[PhotoRecord] = []
        self.actions: list[PayloadAction] = []
        self.video_on = False
        self._dist: float | None = None  # distance triggering: D, m
        self._dist_seq = 0
        self._dist_from: np.ndarray | None = None
        self._interval: float | None = None  # time triggering: s
        self._interval_seq = 0
        self._next_t = math.inf
        self._left: float = math.inf  # photos still to take by time triggering
        self._pitch: float | None = None
        self._yaw: float | None = None

    def _photo(self, seq: int, t: float, pos: np.ndarray, trigger: str) -> None:
        self.photos.append(
            PhotoRecord(
                seq, t, float(pos[0]), float(pos[1]), float(pos[2]), trigger, self._pitch, self._yaw
            )
        )

    def _act(self, item: MissionItem, t: float, text: str) -> None:
        self.actions.append(PayloadAction(item.seq, t, f"{command_name(item.command)}: {text}"))

    def command(self, item: MissionItem, t: float, position: np.ndarray) -> None:
        """Act on a camera or gimbal item reached at time t with the vehicle at position."""
        pos = np.asarray(position, dtype=float)
        cmd = item.command
        if cmd == MavCmd.DO_SET_CAM_TRIGG_DIST:
            dist = item.param1
            self._dist = dist if dist > 0 else None
            self._dist_seq, self._dist_from = item.seq, pos.copy()
            once = item.param3 == 1
            if once:
                self._photo(item.seq, t, pos, "distance")
            state = f"a photo every {dist:g} m" if dist > 0 else "distance triggering off"
            self._act(item, t, state + (", one photo now" if once else ""))
        elif cmd in (MavCmd.DO_SET_CAM_TRIGG_INTERVAL, MavCmd.IMAGE_START_CAPTURE):
            if cmd == MavCmd.DO_SET_CAM_TRIGG_INTERVAL:
                interval, count = item.param1 / 1000.0, 0.0
            else:
                interval = 0.0 if math.isnan(item.param2) else item.param2
                count = 0.0 if math.isnan(item.param3) else item.param3
            if cmd == MavCmd.DO_SET_CAM_TRIGG_INTERVAL and interval <= 0:
                self._interval = None
                self._act(item, t, "time triggering off")
            elif interval <= 0:
                for _ in range(max(1, int(count))):
                    self._photo(item.seq, t, pos, "capture")
                self._act(item, t, f"{max(1, int(count))} photo(s) now")
            else:
                self._interval, self._interval_seq = interval, item.seq
                self._left = count if count > 0 else math.inf
                self._next_t = t
                self._act(item, t, f"a photo every {interval:g} s")
                self.update(t, pos)
        elif cmd == MavCmd.IMAGE_STOP_CAPTURE:
            self._interval = None
            self._act(item, t, "time triggering off")
        elif cmd == MavCmd.DO_DIGICAM_CONTROL:
            shot = item.x == 1
            if shot:
                self._photo(item.seq, t, pos, "shot")
            self._act(item, t, "photo" if shot else "no shooting command (param5 != 1)")
        elif cmd in (MavCmd.DO_MOUNT_CONTROL, MavCmd.DO_GIMBAL_MANAGER_PITCHYAW):
            yaw = item.param3 if cmd == MavCmd.DO_MOUNT_CONTROL else item.param2
            if not math.isnan(item.param1):
                self._pitch = item.param1
            if not math.isnan(yaw):
                self._yaw = yaw
            self._act(item, t, f"gimbal pitch {self._pitch} deg, yaw {self._yaw} deg")
        elif cmd in (MavCmd.VIDEO_START_CAPTURE, MavCmd.VIDEO_STOP_CAPTURE):
            self.video_on = cmd == MavCmd.VIDEO_START_CAPTURE
            self._act(item, t, "video on" if self.video_on else "video off")
        elif cmd == MavCmd.SET_CAMERA_MODE:
            mode = {0: "image", 1: "video", 2: "image survey"}.get(int(item.param2), "?")
            self._act(item, t, f"camera mode {mode}")
        else:
            params = ", ".join(f"{getattr(item, n):g}" for n in ("param1", "param2", "param3"))
            self._act(item, t, f"recorded ({params})")

    def update(self, t: float, position: np.ndarray) -> None:
        """Take the photos distance and time triggering ask for by time t."""
        if self._dist is not None:
            pos = np.asarray(position, dtype=float)
            delta = pos[:2] - self._dist_from[:2]
            if math.hypot(delta[0], delta[1]) >= self._dist - _EPS:
                self._photo(self._dist_seq, t, pos, "distance")
                self._dist_from = pos.copy()
        if self._interval is not None and t >= self._next_t - _EPS and self._left > 0:
            self._photo(self._interval_seq, t, np.asarray(position, dtype=float), "interval")
            self._left -= 1
            self._next_t += self._interval
            if self._left <= 0:
                self._interval = None
