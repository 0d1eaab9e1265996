"""The MAVLink -> rerun dashboard: a SITL flight's .tlog replayed to .rrd and read back with
rerun's own reader (rerun.chunk.RrdReader), a live link against the replay, a foreign PX4-style
stream, a fixed wing, damaged logs, and the time / event rules on small synthetic streams."""

from __future__ import annotations

import math
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr

from mavlink_bridge import dashboard as d
from mavlink_bridge.framing import mavlink
from mavlink_bridge.gcs.telemetry import DEFAULT_RATES_HZ, statustext
from mavlink_bridge.link import Link
from mavlink_bridge.tlog import TlogReader, TlogWriter
from tests.support.common import HOME, MISSIONS
from uautopilot.cli.dashboard import main as dashboard_main
from uautopilot.cli.dashboard import viewer_environment
from uautopilot.cli.mission_files import load_mission
from uautopilot.cli.sitl import free_port
from uautopilot.mission.model import HomePosition, geodetic_to_ned, ned_to_geodetic
from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR

T0_WALL_US = 1_700_000_000_000_000
PX4_MISSION_MODE = (4 << 16) | (4 << 24)  # AUTO/MISSION


# --- helpers ---------------------------------------------------------------------------------


def replay(tlog, out: Path, **kwargs):
    rec = d.new_recording(recording_id="test")
    rec.save(str(out))
    report = d.replay_tlog(tlog, rec, **kwargs)
    rec.flush()
    rec.disconnect()
    return report, d.read_recording(out)


def series(data, path: str) -> tuple[np.ndarray, np.ndarray]:
    """(times s, values) of a Scalars entity."""
    rows = data[path].rows("Scalars:scalars")
    return (
        np.array([t for t, _ in rows], dtype=float) / 1e9,
        np.array([v[0] for _, v in rows], dtype=float),
    )


def events(data) -> list[tuple[float, str]]:
    return [(t / 1e9, v[0]) for t, v in data["events"].rows("TextLog:text")]


class Stream:
    """A synthetic tlog: messages packed from a given system/component at wall times."""

    def __init__(self):
        self.records: list[tuple[int, bytes]] = []
        self._mav: dict[tuple[int, int], mavlink.MAVLink] = {}

    def add(self, t_wall_s: float, msg, system: int = 1, component: int = 1) -> None:
        mav = self._mav.setdefault((system, component), mavlink.MAVLink(None, system, component))
        self.records.append((T0_WALL_US + round(t_wall_s * 1e6), msg.pack(mav)))

    def write(self, path: Path) -> Path:
        with TlogWriter(path) as log:
            for t, raw in self.records:
                log.write(raw, t)
        return path


def heartbeat(vtype=mavlink.MAV_TYPE_QUADROTOR, armed=False, custom=PX4_MISSION_MODE, status=4):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    )
    return mavlink.MAVLink_heartbeat_message(
        vtype, mavlink.MAV_AUTOPILOT_PX4, base, custom, status, 3
    )


def attitude(t_s: float, roll=0.0, pitch=0.0, yaw=0.0, p=0.0, q=0.0, r=0.0):
    return mavlink.MAVLink_attitude_message(round(t_s * 1e3), roll, pitch, yaw, p, q, r)


def local_position(t_s: float, n: float, e: float, dn: float):
    return mavlink.MAVLink_local_position_ned_message(round(t_s * 1e3), n, e, dn, 0.0, 0.0, 0.0)


def global_position(t_s: float, n: float, e: float, dn: float, home: HomePosition = HOME):
    lat, lon, alt = ned_to_geodetic(n, e, dn, home)
    return mavlink.MAVLink_global_position_int_message(
        round(t_s * 1e3), round(lat * 1e7), round(lon * 1e7), round(alt * 1e3),
        round(-dn * 1e3), 0, 0, 0, 0,
    )  # fmt: skip


def servo(t_s: float, pwm: list[int]):
    return mavlink.MAVLink_servo_output_raw_message(
        round(t_s * 1e6) & 0xFFFFFFFF, 0, *pwm, 0, 0, 0, 0
    )


# --- the SITL flight -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """A SITL takeoff / hover / land over MAVLink (two processes, ~10 s), its tlog replayed."""
    from uautopilot.cli.sitl import fly_sitl

    tmp = tmp_path_factory.mktemp("dashboard")
    mission = load_mission(MISSIONS / "takeoff_hover_land.waypoints")
    tlog = tmp / "flight.tlog"
    result = fly_sitl(mission, tlog_path=str(tlog), timeout_s=120)
    assert result.summary.completed
    report, data = replay(tlog, tmp / "flight.rrd")
    counts: dict[str, int] = {}
    for _, msg in TlogReader(tlog):
        if msg.get_srcSystem() == 1:
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
    return {
        "tlog": tlog,
        "rrd": tmp / "flight.rrd",
        "report": report,
        "data": data,
        "counts": counts,
        "result": result,
        "mission": mission,
        "tmp": tmp,
    }


DOCUMENTED = [
    d.WORLD,
    d.VEHICLE,
    d.BODY,
    d.ROTORS,
    d.TRAJECTORY,
    d.HOME,
    d.WAYPOINTS,
    d.LEGS,
    d.CURRENT_ITEM,
    d.EVENTS,
    *(d.position_path(a) for a in d.AXES),
    *(d.attitude_path(a) for a in d.ANGLES),
    *(d.rate_path(r) for r in d.RATES),
    *d.MOTORS,
    d.LIMIT_MIN,
    d.LIMIT_MAX,
    d.SATURATED,
    *(f"{d.FLIGHT}/{n}" for n in ("airspeed", "groundspeed", "altitude_amsl", "throttle_pct")),
]


@pytest.mark.slow
def test_sitl_replay_has_the_documented_entities_on_vehicle_time(flight):
    data = flight["data"]
    missing = [p for p in DOCUMENTED if p not in data]
    assert not missing, f"entities not in the recording: {missing}"
    temporal = {
        d.VEHICLE: "Transform3D:translation",
        d.TRAJECTORY: "LineStrips3D:strips",
        d.HOME: "Points3D:positions",
        d.EVENTS: "TextLog:text",
        **{p: "Scalars:scalars" for p in DOCUMENTED if p.startswith("plots/")},
    }
    for path, component in temporal.items():
        times = [t for t, _ in data[path].rows(component)]
        assert times and all(t is not None for t in times), path
    # the vehicle clock: ATTITUDE's time_boot_ms, not the tlog's wall-clock stamps
    t, _ = series(data, d.attitude_path("roll_deg"))
    boot_ms = [m.time_boot_ms for _, m in TlogReader(flight["tlog"]) if m.get_type() == "ATTITUDE"]
    np.testing.assert_array_equal(np.round(t * 1e3).astype(int), boot_ms)
    # the rerun reader sees the layout store too
    assert rr.chunk.RrdReader(str(flight["rrd"])).blueprints()


@pytest.mark.slow
def test_sitl_sample_counts_are_duration_times_rate(flight):
    data, counts, report = flight["data"], flight["counts"], flight["report"]
    duration = report.last_time_s - report.first_time_s
    assert duration == pytest.approx(flight["result"].summary.flight_time_s, abs=1.5)
    for path, name in (
        (d.attitude_path("roll_deg"), "ATTITUDE"),
        (d.position_path("down"), "LOCAL_POSITION_NED"),
        (d.MOTORS[0], "ACTUATOR_OUTPUT_STATUS"),
        (f"{d.FLIGHT}/airspeed", "VFR_HUD"),
    ):
        rate = DEFAULT_RATES_HZ[getattr(mavlink, f"MAVLINK_MSG_ID_{name}")]
        t, _ = series(data, path)
        assert len(t) == counts[name], path  # one sample per message
        assert len(t) == pytest.approx(duration * rate + 1, abs=2), (path, duration, rate)
    # one trajectory segment per position sample after the first, a pose per position and
    # attitude-quaternion sample (the first ATTITUDE comes before any position)
    assert len(data[d.TRAJECTORY].rows("LineStrips3D:strips")) == counts["LOCAL_POSITION_NED"] - 1
    poses = len(data[d.VEHICLE].rows("Transform3D:translation"))
    assert poses == counts["LOCAL_POSITION_NED"] + counts["ATTITUDE_QUATERNION"] - 1


@pytest.mark.slow
def test_sitl_motors_stay_within_limits_and_fly(flight):
    data = flight["data"]
    for path in d.MOTORS:
        _, u = series(data, path)
        assert THESIS_QUADROTOR.u_min_v2 <= u.min() and u.max() <= THESIS_QUADROTOR.u_max_v2, path
        assert u.max() > 20.0, f"{path}: the motors never ran"
    _, lo = series(data, d.LIMIT_MIN)
    _, hi = series(data, d.LIMIT_MAX)
    assert set(lo) == {THESIS_QUADROTOR.u_min_v2} and set(hi) == {THESIS_QUADROTOR.u_max_v2}
    _, sat = series(data, d.SATURATED)
    assert set(sat) <= {0.0, 1.0}
    # the summary's "0.00 % of steps saturated" and its command range, seen at 10 Hz
    assert flight["result"].summary.saturation_share == 0.0
    # armed idle on the ground (all motors at 0 V^2 until the mission starts) is not saturation
    assert set(sat) == {0.0}
    s = flight["result"].summary
    flying = np.concatenate([series(data, p)[1] for p in d.MOTORS])
    flying = flying[flying > 0]
    assert flying.min() >= s.u_min_v2 - 1e-3 and flying.max() <= s.u_max_v2 + 1e-3


@pytest.mark.slow
def test_sitl_final_position_is_the_last_waypoint(flight):
    data = flight["data"]
    waypoints = data[d.WAYPOINTS].rows("Points3D:positions")[-1][1]
    labels = data[d.WAYPOINTS].rows("Points3D:labels")[-1][1]
    assert labels == ["0 TAKEOFF", "1 LOITER_TIME", "2 LAND"]
    np.testing.assert_allclose(waypoints[0], [0.0, 0.0, -5.0], atol=1e-3)
    final = np.array(data[d.VEHICLE].rows("Transform3D:translation")[-1][1][0])
    np.testing.assert_allclose(final, waypoints[-1], atol=0.3)  # landed at the LAND item
    # and it is where the simulator left the vehicle (telemetry's last 10 Hz sample, landed)
    sim_final = flight["result"].sim_record["states"][-1][:3]
    np.testing.assert_allclose(final, sim_final, atol=0.02)
    _, down = series(data, d.position_path("down"))
    assert down.min() == pytest.approx(-5.0, abs=0.3)  # the hover altitude


@pytest.mark.slow
def test_sitl_events_tell_the_flight_in_order(flight):
    texts = [text for _, text in events(flight["data"])]
    expected = [
        "vehicle: system 1, MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4, mode AUTO/LOITER, disarmed",
        "mission uploaded to the vehicle: 3 items",
        "armed",
        "mode AUTO/LOITER -> AUTO/MISSION",
        "reached item 0 (TAKEOFF)",
        "current item 0 -> 1 (of 3)",
        "reached item 1 (LOITER_TIME)",
        "reached item 2 (LAND)",
    ]
    # ``uautopilot sitl`` stops the autopilot once the ground station has seen the mission
    # complete, sometimes before the disarmed HEARTBEAT that follows the STATUSTEXT went out
    hb = [m for _, m in TlogReader(flight["tlog"]) if m.get_type() == "HEARTBEAT"]
    hb = [m for m in hb if m.get_srcSystem() == 1]
    if not hb[-1].base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
        expected.append("disarmed")
    positions = [texts.index(e) for e in expected]
    assert positions == sorted(positions), texts
    # our autopilot streams its setpoint and desired attitude/rates: nothing of them is lacking
    assert not any(t.startswith("this stream lacks: setpoint") for t in texts), texts
    assert not any("desired attitude" in t for t in texts if "lacks" in t), texts
    assert not any("link lost" in t for t in texts)
    report = flight["report"]
    assert not report.lacks("setpoint") and not report.lacks("desired attitude and rates")
    assert not report.lacks("home") and not report.lacks("mission")
    assert report.other_systems == (255,)  # the ground station, ignored


@pytest.mark.slow
def test_replaying_the_same_tlog_twice_gives_the_same_content(flight):
    _, again = replay(flight["tlog"], flight["tmp"] / "again.rrd")
    assert again == flight["data"]


@pytest.mark.slow
def test_live_link_gives_the_same_content_as_the_replay(flight):
    """The tlog's frames sent over UDP to run_live on a Link: same recording data."""
    records = [(r.time_usec, r.raw) for r in TlogReader(flight["tlog"]).records()]
    port = free_port(socket.SOCK_DGRAM)
    with Link.open(f"udpin:127.0.0.1:{port}", system_id=255, component_id=25, name="test") as link:
        done = threading.Event()

        def send() -> None:
            with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
                for k, (_, raw) in enumerate(records):
                    s.sendto(raw, ("127.0.0.1", port))
                    if k % 20 == 19:
                        time.sleep(0.002)
            time.sleep(0.3)
            done.set()

        rec = d.new_recording(recording_id="test")
        out = flight["tmp"] / "live.rrd"
        rec.save(str(out))
        sender = threading.Thread(target=send)
        sender.start()
        report = d.run_live(link, rec, should_stop=done.is_set, duration_s=30.0)
        sender.join()
        rec.flush()
        rec.disconnect()
    live = d.read_recording(out)
    assert report.messages == flight["report"].messages
    replayed = dict(flight["data"])
    del replayed["__properties"]  # recording name and start time: the link vs the file
    del live["__properties"]
    assert live == replayed


@pytest.mark.slow
def test_cli_replays_a_tlog_and_names_what_it_lacks(flight, capsys):
    out = flight["tmp"] / "cli.rrd"
    mission = str(MISSIONS / "takeoff_hover_land.waypoints")
    assert (
        dashboard_main(["--tlog", str(flight["tlog"]), "--save", str(out), "--mission", mission])
        == 0
    )
    printed = capsys.readouterr().out
    assert "vehicle system 1 (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4)" in printed
    assert "lacks desired attitude" not in printed and "lacks setpoint" not in printed
    assert d.read_recording(out).keys() == flight["data"].keys()


def test_cli_refuses_bad_usage_and_missing_files(tmp_path, capsys):
    assert dashboard_main([]) == 2
    assert dashboard_main(["--tlog", "x.tlog"]) == 2  # no sink
    assert dashboard_main(["udpin:127.0.0.1:0", "--tlog", "x.tlog", "--save", "y.rrd"]) == 2
    assert (
        dashboard_main(["--tlog", str(tmp_path / "none.tlog"), "--save", str(tmp_path / "y.rrd")])
        == 1
    )
    err = capsys.readouterr().err
    assert "none.tlog" in err and "No such file" in err


def test_the_viewer_we_start_has_rerun_analytics_off():
    assert viewer_environment({"PATH": "/bin"})["CI"] == "1"
    assert "CI" not in viewer_environment({"FORCE_RERUN_ANALYTICS": "1"})  # the user's choice


# --- damaged logs ----------------------------------------------------------------------------


def _records_before(tlog: Path, offset: int) -> dict[str, int]:
    counts: dict[str, int] = {}
    for r in TlogReader(tlog).records():
        if r.offset < offset and r.msg.get_srcSystem() == 1:
            counts[r.msg.get_type()] = counts.get(r.msg.get_type(), 0) + 1
    return counts


def _flight_stream(seconds: float = 6.0) -> Stream:
    """A small vehicle stream: 1 Hz heartbeats, 20 Hz ATTITUDE, 10 Hz position."""
    s = Stream()
    for k in range(round(seconds * 20)):
        t = k / 20
        if k % 20 == 0:
            s.add(t, heartbeat(armed=True))
        s.add(t, attitude(t, roll=0.1 * math.sin(t)))
        if k % 2 == 0:
            s.add(t, local_position(t, t, 0.0, -2.0))
    return s


def test_truncated_tlog_replays_up_to_the_cut_and_names_the_offset(tmp_path):
    full = _flight_stream().write(tmp_path / "full.tlog")
    data = full.read_bytes()
    offsets = [r.offset for r in TlogReader(full).records()]
    cut_record = offsets[len(offsets) // 2]
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: cut_record + 12])  # the stamp and 4 bytes of the frame
    report, rec = replay(cut, tmp_path / "cut.rrd")
    assert [x.offset for x in report.damage] == [cut_record]
    assert any(f"byte offset {cut_record}" in text for _, text in events(rec))
    before = _records_before(full, cut_record)
    assert len(series(rec, d.attitude_path("roll_deg"))[0]) == before["ATTITUDE"]
    assert len(series(rec, d.position_path("north"))[0]) == before["LOCAL_POSITION_NED"]
    assert report.warnings and f"{cut_record}" in report.warnings[0]


def test_corrupted_tlog_warns_at_the_offset_and_resumes_or_stops(tmp_path):
    full = _flight_stream().write(tmp_path / "full.tlog")
    records = list(TlogReader(full).records())
    bad = records[len(records) // 3]
    data = bytearray(full.read_bytes())
    data[bad.offset + 8 + 12] ^= 0xFF  # a payload byte: the CRC fails
    broken = tmp_path / "broken.tlog"
    broken.write_bytes(bytes(data))
    report, rec = replay(broken, tmp_path / "broken.rrd")
    assert [x.offset for x in report.damage] == [bad.offset]
    assert any(f"byte offset {bad.offset}" in text for _, text in events(rec))
    total = sum(1 for r in records if r.msg.get_type() == "ATTITUDE")
    lost = 1 if bad.msg.get_type() == "ATTITUDE" else 0
    assert len(series(rec, d.attitude_path("roll_deg"))[0]) == total - lost  # resumed after it
    # ... or stops there when asked
    report2, rec2 = replay(broken, tmp_path / "stop.rrd", stop_at_damage=True)
    before = _records_before(full, bad.offset)
    assert len(series(rec2, d.attitude_path("roll_deg"))[0]) == before["ATTITUDE"]
    assert [x.offset for x in report2.damage] == [bad.offset]


# --- a vehicle that is not ours --------------------------------------------------------------


def _px4_stream(seconds: float = 10.0) -> tuple[Stream, list[tuple[float, tuple]]]:
    """A PX4-style stream without HIL, home, mission, targets or ACTUATOR_OUTPUT_STATUS: a
    ground station's heartbeat first (system 255), then the vehicle (system 1, component 1):
    HEARTBEAT 1 Hz, ATTITUDE 50 Hz, GLOBAL_POSITION_INT and LOCAL_POSITION_NED 10 Hz (a 20 m
    circle at 10 m), SERVO_OUTPUT_RAW 10 Hz."""
    s = Stream()
    s.add(0.0, mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3), system=255, component=190)
    path = []
    for k in range(round(seconds * 50)):
        t = k / 50
        if k % 50 == 0:
            s.add(t, heartbeat(armed=True))
        yaw = 0.2 * t
        s.add(t, attitude(t, 0.05, -0.02, yaw, 0.0, 0.0, 0.2))
        if k % 5 == 0:
            ned = (20.0 * math.cos(0.2 * t), 20.0 * math.sin(0.2 * t), -10.0)
            s.add(t, global_position(t, *ned))
            s.add(t, local_position(t, *ned))
            s.add(t, servo(t, [1500, 1510, 1490, 1600]))
            path.append((t, ned))
    return s, path


def test_foreign_px4_stream_gives_the_3d_pose_and_its_series_and_names_the_rest(tmp_path):
    stream, path = _px4_stream()
    report, data = replay(stream.write(tmp_path / "px4.tlog"), tmp_path / "px4.rrd")
    assert report.vehicle_system_id == 1 and report.other_systems == (255,)
    assert report.vehicle_type == "MAV_TYPE_QUADROTOR"
    poses = data[d.VEHICLE].rows("Transform3D:translation")
    np.testing.assert_allclose(poses[-1][1][0], path[-1][1], atol=1e-4)
    assert len(data[d.TRAJECTORY].rows("LineStrips3D:strips")) == len(path) - 1
    _, north = series(data, d.position_path("north"))
    np.testing.assert_allclose(north, [p[1][0] for p in path], atol=1e-4)
    assert len(series(data, d.attitude_path("yaw_deg"))[0]) == 500
    _, m4 = series(data, d.MOTORS[3])
    np.testing.assert_allclose(m4, 60.0)  # PWM 1600 -> (1600 - 1000) / 1000 * 100
    lacks = {m.what for m in report.missing}
    assert lacks == {
        "home",
        "mission",
        "mission progress",
        "setpoint",
        "desired attitude and rates",
        "airspeed, altitude, throttle",
    }
    for entity in (d.HOME, d.WAYPOINTS, d.SETPOINT, d.attitude_path("roll_deg", "desired")):
        assert entity not in report.entities
    texts = [text for _, text in events(data)]
    assert any(t.startswith("this stream lacks: home (needs HOME_POSITION)") for t in texts)
    assert any("motors from SERVO_OUTPUT_RAW" in w for w in report.warnings)


def test_fixed_wing_gets_an_aircraft_outline_and_flight_series(tmp_path):
    s = Stream()
    for k in range(100):
        t = k / 10
        if k % 10 == 0:
            s.add(t, heartbeat(vtype=mavlink.MAV_TYPE_FIXED_WING, armed=True))
        s.add(t, attitude(t, roll=math.radians(30.0)))
        s.add(t, global_position(t, 150.0 * t, 0.0, -300.0))  # no LOCAL_POSITION_NED
        s.add(t, mavlink.MAVLink_vfr_hud_message(150.0, 150.0, 0, 70, 788.0, 0.0))
        s.add(t, mavlink.MAVLink_named_value_float_message(round(t * 1e3), b"alpha", 4.5))
    report, data = replay(s.write(tmp_path / "fw.tlog"), tmp_path / "fw.rrd")
    body = data[d.BODY].rows("LineStrips3D:strips")[-1][1]
    outline = np.array(body[0])
    assert np.ptp(outline[:, 0]) == pytest.approx(15.0, abs=0.2)  # length, m
    assert np.ptp(outline[:, 1]) == pytest.approx(9.96, abs=0.1)  # span, m
    assert d.ROTORS not in report.entities
    _, alpha = series(data, f"{d.FLIGHT}/alpha_deg")
    _, bank = series(data, d.attitude_path("roll_deg"))
    _, thr = series(data, f"{d.FLIGHT}/throttle_pct")
    assert set(alpha) == {4.5} and bank == pytest.approx(30.0) and set(thr) == {70.0}
    # position from GLOBAL_POSITION_INT, relative to the first fix (no LOCAL_POSITION_NED)
    final = data[d.VEHICLE].rows("Transform3D:translation")[-1][1][0]
    first = HomePosition(*ned_to_geodetic(0.0, 0.0, -300.0, HOME))
    last = ned_to_geodetic(150.0 * 9.9, 0.0, -300.0, HOME)
    last = (round(last[0] * 1e7) / 1e7, round(last[1] * 1e7) / 1e7, last[2])  # as sent
    np.testing.assert_allclose(final, geodetic_to_ned(*last, first), atol=2e-3)
    assert final[0] == pytest.approx(1485.0, abs=0.1)  # 300 m above home: N on a larger sphere
    assert not report.lacks("angle of attack") and report.lacks("home")
    assert len(rr.chunk.RrdReader(str(tmp_path / "fw.rrd")).blueprints()) >= 1


# --- rules on small streams ------------------------------------------------------------------


def _one(tmp_path: Path, stream: Stream, **kwargs):
    return replay(stream.write(tmp_path / "s.tlog"), tmp_path / "s.rrd", **kwargs)


def test_pose_quaternion_rotates_the_body_x_axis_to_the_euler_heading(tmp_path):
    s = Stream()
    s.add(0.0, heartbeat())
    s.add(0.0, local_position(0.5, 1.0, 2.0, -3.0))
    roll, pitch, yaw = 0.3, -0.2, 1.0
    s.add(0.0, attitude(1.0, roll, pitch, yaw))
    _, data = _one(tmp_path, s)
    x, y, z, w = data[d.VEHICLE].rows("Transform3D:quaternion")[-1][1][0]
    # rotate (1, 0, 0) by the quaternion: the nose direction in NED
    nose = np.array([1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)])
    expected = [math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)]
    np.testing.assert_allclose(nose, expected, atol=1e-6)
    t, _ = series(data, d.attitude_path("pitch_deg"))
    assert t[-1] == pytest.approx(1.0)


def test_messages_without_time_take_the_latest_vehicle_time(tmp_path):
    s = Stream()
    s.add(0.0, heartbeat())
    s.add(0.1, attitude(1.5))
    s.add(0.2, mavlink.MAVLink_vfr_hud_message(3.0, 3.0, 0, 40, 490.0, 0.5))
    # a time_usec that is a UNIX time is not a boot time: the latest vehicle time again
    s.add(0.3, mavlink.MAVLink_actuator_output_status_message(T0_WALL_US, 4, [1.0] * 32))
    s.add(0.4, attitude(2.5))
    _, data = _one(tmp_path, s)
    assert series(data, f"{d.FLIGHT}/airspeed")[0].tolist() == [1.5]
    assert series(data, d.MOTORS[0]) == ([1.5], [1.0])


def test_servo_output_raw_32_bit_time_is_unwrapped(tmp_path):
    s = Stream()
    s.add(0.0, heartbeat())
    s.add(0.5, attitude(4297.0))  # the vehicle has run 4297 s: past 2**32 us
    s.add(0.6, servo(4297.25, [1000, 1250, 1500, 2000]))
    s.add(0.7, attitude(4298.0))
    assert (round(4297.25e6) & 0xFFFFFFFF) == round(4297.25e6) - 2**32  # the field wrapped
    _, data = _one(tmp_path, s)
    assert series(data, d.MOTORS[0])[0].tolist() == pytest.approx([4297.25])
    assert [series(data, m)[1][0] for m in d.MOTORS] == [0.0, 25.0, 50.0, 100.0]


def test_link_loss_on_vehicle_time_and_on_wall_time(tmp_path):
    s = Stream()
    for k in range(100):  # 10 s of ATTITUDE, heartbeats stop between 2 s and 7 s
        t = k / 10
        if k % 10 == 0 and not 2.0 < t < 7.0:
            s.add(t, heartbeat())
        s.add(t, attitude(t))
    _, data = _one(tmp_path, s)
    ev = [(t, text) for t, text in events(data) if "link" in text]
    assert [text for _, text in ev] == [
        "link lost: no HEARTBEAT for 3.1 s of vehicle time",
        "link regained after 5.0 s",
    ]
    # the heartbeat at 2.0 s came after ATTITUDE 1.9 s: lost at the 5.0 s sample, regained at
    # the heartbeat sent after the 6.9 s sample; the gap is the tlog's (wall) 2.0 -> 7.0 s
    assert ev[0][0] == pytest.approx(5.0) and ev[1][0] == pytest.approx(6.9)
    # wall time: nothing arrives at all for 4 s (a live link checks between messages)
    rec = d.new_recording(recording_id="wall")
    rec.save(str(tmp_path / "wall.rrd"))
    dash = d.Dashboard(rec)
    hb = _decoded(heartbeat())
    dash.handle(hb, 100.0)
    dash.check_link(102.9)
    dash.check_link(103.2)
    dash.handle(hb, 104.0)
    dash.finish()
    rec.flush()
    rec.disconnect()
    texts = [text for _, text in events(d.read_recording(tmp_path / "wall.rrd"))]
    assert "link lost: no HEARTBEAT for 3.2 s of wall time" in texts
    assert "link regained after 4.0 s" in texts


def _decoded(msg, system: int = 1, component: int = 1):
    from mavlink_bridge.framing import decode_frame

    return decode_frame(msg.pack(mavlink.MAVLink(None, system, component)))


def test_mode_arming_failsafe_statustext_and_acks_become_events(tmp_path):
    s = Stream()
    hold = (4 << 16) | (3 << 24)
    s.add(0.0, heartbeat(custom=hold))
    s.add(0.1, attitude(1.0))
    s.add(0.2, heartbeat(custom=PX4_MISSION_MODE, armed=True, status=4))
    s.add(0.3, heartbeat(custom=PX4_MISSION_MODE, armed=True, status=5))
    long_text = "battery low: returning to launch now, " * 3
    for chunk in statustext(mavlink.MAV_SEVERITY_WARNING, long_text):
        s.add(0.4, chunk)
    s.add(0.5, mavlink.MAVLink_command_ack_message(400, 4, 0, 0, 255, 190))
    s.add(0.6, heartbeat(custom=hold, armed=False, status=3))
    _, data = _one(tmp_path, s)
    texts = [text for _, text in events(data)]
    for expected in (
        "mode AUTO/LOITER -> AUTO/MISSION",
        "armed",
        "failsafe: MAV_STATE_CRITICAL",
        long_text,
        "command COMPONENT_ARM_DISARM: FAILED",
        "failsafe cleared: MAV_STATE_STANDBY",
        "disarmed",
    ):
        assert expected in texts, (expected, texts)
    levels = dict(zip(texts, (v[0] for _, v in data["events"].rows("TextLog:level")), strict=True))
    assert levels[long_text] == "WARN" and levels["failsafe: MAV_STATE_CRITICAL"] == "ERROR"


def test_mission_seen_on_the_link_with_a_wpl_home_item_and_setpoint_targets(tmp_path):
    s = Stream()
    s.add(0.0, heartbeat())
    s.add(0.0, mavlink.MAVLink_home_position_message(
        round(HOME.lat_deg * 1e7), round(HOME.lon_deg * 1e7), round(HOME.alt_amsl_m * 1e3),
        0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
    ), )  # fmt: skip
    north_lat, north_lon, _ = ned_to_geodetic(30.0, 10.0, 0.0, HOME)
    items = [  # MAVProxy-style: seq 0 is the home item
        (0, 0, 16, HOME.lat_deg, HOME.lon_deg, HOME.alt_amsl_m),
        (1, 6, 22, HOME.lat_deg, HOME.lon_deg, 8.0),
        (2, 6, 16, north_lat, north_lon, 12.0),
        (3, 2, 20, 0.0, 0.0, 0.0),
    ]
    s.add(
        0.1, mavlink.MAVLink_mission_count_message(1, 1, len(items), 0), system=255, component=190
    )
    for seq, frame, cmd, lat, lon, alt in items:
        msg = mavlink.MAVLink_mission_item_int_message(
            1, 1, seq, frame, cmd, 0, 1, 0.0, 0.0, 0.0, 0.0,
            round(lat * 1e7), round(lon * 1e7), alt, 0,
        )  # fmt: skip
        s.add(0.2, msg, system=255, component=190)
    s.add(0.3, mavlink.MAVLink_position_target_local_ned_message(
        2000, 1, 0b110111111000, 3.0, 4.0, -5.0, 0, 0, 0, 0, 0, 0, 0.0, 0.0,
    ))  # fmt: skip
    s.add(0.4, mavlink.MAVLink_attitude_target_message(
        2000, 0, [math.cos(0.25), 0.0, 0.0, math.sin(0.25)], 0.0, 0.0, 0.1, 0.5,
    ))  # fmt: skip
    report, data = _one(tmp_path, s)
    labels = data[d.WAYPOINTS].rows("Points3D:labels")[-1][1]
    assert labels == ["1 TAKEOFF", "2 WAYPOINT"]
    points = np.array(data[d.WAYPOINTS].rows("Points3D:positions")[-1][1])
    lat7, lon7 = round(north_lat * 1e7) / 1e7, round(north_lon * 1e7) / 1e7  # as sent, degE7
    n, e, _ = geodetic_to_ned(lat7, lon7, HOME.alt_amsl_m, HOME)
    np.testing.assert_allclose(points, [[0.0, 0.0, -8.0], [n, e, -12.0]], atol=1e-3)
    legs = np.array(data[d.LEGS].rows("LineStrips3D:strips")[-1][1][0])
    np.testing.assert_allclose(legs[[0, -1]], [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]], atol=1e-9)
    assert len(legs) == 4  # home, takeoff, waypoint, RTL back home
    assert series(data, d.position_path("east", "setpoint"))[1].tolist() == [4.0]
    assert series(data, d.attitude_path("yaw_deg", "desired"))[1] == pytest.approx(
        [28.6479], abs=1e-3
    )
    assert series(data, d.rate_path("r_deg_s", "desired"))[1] == pytest.approx([math.degrees(0.1)])
    assert d.rate_path("p_deg_s", "desired") in data  # type_mask 0: all rates given
    assert not report.lacks("setpoint") and not report.lacks("mission")


def test_options_are_checked():
    with pytest.raises(ValueError, match="system_id"):
        d.DashboardOptions(system_id=0)
    with pytest.raises(ValueError, match="link_timeout_s"):
        d.DashboardOptions(link_timeout_s=math.nan)
    with pytest.raises(ValueError, match="RecordingStream"):
        d.Dashboard("not a recording")


# --- controller internals --------------------------------------------------------------------


def test_controller_log_shows_the_rate_rows_deliver_what_they_ask(tmp_path):
    """The cascade's CascadeStep per step: on the thesis model the body-rate rows
    w(k+1) = lambda0 + lambda1 tau are exact, so the desired-next and achieved rate series
    coincide (to the plant's RK4 substeps); the allocation stays in its box."""
    from sim.quadrotor import QuadrotorSim
    from uautopilot.vehicles.quadrotor.cascade import QuadrotorCascade
    from uautopilot.vehicles.quadrotor.params import THESIS_QUADROTOR as P
    from uautopilot.vehicles.quadrotor.setpoints import PositionSetpointNed

    cascade, sim, dt = QuadrotorCascade(), QuadrotorSim(), 0.004
    rec = d.new_recording(recording_id="controller")
    rec.save(str(tmp_path / "c.rrd"))
    rec.send_blueprint(d.blueprint(controller=True))
    log = d.ControllerLog(rec)
    x = np.zeros(12)
    x[2] = -5.0
    setpoint = PositionSetpointNed(np.array([1.0, 0.5, -4.0]))  # climbs: motors hit a limit
    steps = 300
    for k in range(steps):
        u = cascade.step(x, setpoint, dt)
        log.log(k * dt, cascade.last, x, dt)
        x = sim.step(x, u, dt)
    log.flush()
    rec.flush()
    rec.disconnect()
    data = d.read_recording(tmp_path / "c.rrd")
    for axis in d.RATES:
        t_d, w_d = series(data, f"controller/rates/{axis}/desired_next")
        t_a, w_a = series(data, f"controller/rates/{axis}/achieved")
        assert len(t_d) == len(t_a) == steps
        np.testing.assert_allclose(t_d[:-1], t_a[1:], atol=1e-9)  # the same samples
        np.testing.assert_allclose(w_d[:-1], w_a[1:], atol=0.02)  # deg/s, rates up to 200
    assert np.abs(series(data, "controller/rates/q_deg_s/achieved")[1]).max() > 50.0
    for axis, inertia in zip("pqr", (P.ixx_kg_m2, P.iyy_kg_m2, P.izz_kg_m2), strict=True):
        np.testing.assert_allclose(series(data, f"controller/lambda1/{axis}")[1], dt / inertia)
    _, sat = series(data, "controller/allocation/saturated")
    req = np.array([series(data, f"controller/allocation/requested/m{i}")[1] for i in range(1, 5)])
    app = np.array([series(data, f"controller/allocation/applied/m{i}")[1] for i in range(1, 5)])
    assert app.min() >= 0.0 and app.max() <= 100.0
    np.testing.assert_allclose(app[:, sat == 0], req[:, sat == 0], atol=1e-9)
    assert 0 < sat.sum() < steps  # some steps asked for more than the box
    cut = np.abs(app - req).max(axis=0)
    assert (cut[sat == 1] > 1e-6).all()
    assert ((req[:, sat == 1] < 0) | (req[:, sat == 1] > 100)).any(axis=0).all()
