"""Mission text formats: QGC WPL 110 (MAVProxy, Mission Planner) and QGC .plan JSON.

Strings in, strings out (files are read at the edge, ``uautopilot.cli.mission_files``).

QGC WPL 110: first line ``QGC WPL 110``; then one item a line, 12 fields separated by tabs
(any whitespace is accepted when reading)::

    seq current frame command param1 param2 param3 param4 x(lat) y(lon) z(alt) autocontinue

The first item line is home (seq 0, frame MAV_FRAME_GLOBAL, altitude AMSL), as MAVProxy and
Mission Planner write it; items follow as seq 1, 2, .... Blank lines and ``#`` comment lines
are skipped (pymavlink writes comments so), CRLF and trailing whitespace are accepted; anything
else that is not a number where a number belongs is an error naming the line and the field.
Numbers are written in the shortest form that reads back to the same double, ``nan`` for "not
given" (as MAVProxy writes it).

QGC .plan: JSON with ``mission.plannedHomePosition`` = [lat, lon, alt AMSL] and
``mission.items`` of ``SimpleItem`` objects whose ``params`` are [p1, p2, p3, p4, lat, lon, alt]
(``null`` = NaN, as QGC writes it). Items get seq 1, 2, ... in list order. ``ComplexItem``
(survey, corridor scan, structure scan) is not supported, and neither are geofences and rally
points: a plan holding them is rejected rather than flown without them. ``cruiseSpeed`` and
``hoverSpeed`` are QGC's planning speeds, never sent to a vehicle: they are read for their type
only. The ``current`` flag has no place in a .plan and reads as False.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from uautopilot.mission.model import (
    GLOBAL_FRAMES,
    POSITION_COMMANDS,
    RELATIVE_FRAMES,
    HomePosition,
    MavCmd,
    MavFrame,
    MavMissionResult,
    Mission,
    MissionError,
    MissionItem,
    check_item_in_mission,
)

WPL_HEADER = "QGC WPL 110"
_WPL_FIELDS = (
    "seq",
    "current",
    "frame",
    "command",
    "param1",
    "param2",
    "param3",
    "param4",
    "x",
    "y",
    "z",
    "autocontinue",
)
_INT_FIELDS = frozenset({"seq", "current", "frame", "command", "autocontinue"})
_INT_RE = re.compile(r"[+-]?\d+")
_FLOAT_RE = re.compile(
    r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?(?:nan|inf|infinity)", re.IGNORECASE
)
_FIELD_HELP = " ".join(_WPL_FIELDS)


def _format_number(value: float) -> str:
    # Shortest positional form that reads back to the same double; "nan" as MAVProxy writes.
    if math.isnan(value):
        return "nan"
    return np.format_float_positional(value, unique=True, trim="0")


def _wpl_tokens(tokens: list[str], line: int) -> dict:
    values = {}
    seq = int(tokens[0]) if _INT_RE.fullmatch(tokens[0]) else None
    for name, token in zip(_WPL_FIELDS, tokens, strict=True):
        if name in _INT_FIELDS:
            if not _INT_RE.fullmatch(token):
                raise MissionError(
                    f"field {name} = {token!r} is not an integer", line=line, field=name, seq=seq
                )
            values[name] = int(token)
        else:
            if not _FLOAT_RE.fullmatch(token):
                raise MissionError(
                    f"field {name} = {token!r} is not a number", line=line, field=name, seq=seq
                )
            values[name] = float(token)
    return values


def parse_wpl(text: str) -> Mission:
    """Read a QGC WPL 110 mission (home on the first item line)."""
    if not isinstance(text, str):
        raise MissionError(f"WPL text must be a str, got {type(text).__name__}")
    lines = text.removeprefix("\ufeff").splitlines()
    header = lines[0].strip() if lines else ""
    if header != WPL_HEADER:
        found = f"found {header!r}" if lines else "the text is empty"
        hint = " (QGC WPL 100 is not supported; save as 110)" if header == "QGC WPL 100" else ""
        raise MissionError(f"expected the header {WPL_HEADER!r}, {found}{hint}", line=1)
    home: HomePosition | None = None
    items: list[MissionItem] = []
    for line_no, raw in enumerate(lines[1:], start=2):
        stripped = raw.strip()
        if not stripped or stripped.startswith("#"):
            continue
        tokens = stripped.split()
        if len(tokens) != len(_WPL_FIELDS):
            raise MissionError(
                f"{len(tokens)} fields found, {len(_WPL_FIELDS)} expected ({_FIELD_HELP})",
                line=line_no,
            )
        v = _wpl_tokens(tokens, line_no)
        if home is None:
            home = _wpl_home(v, line_no)
            continue
        try:
            item = MissionItem(
                seq=v["seq"],
                frame=v["frame"],
                command=v["command"],
                current=v["current"],
                autocontinue=v["autocontinue"],
                param1=v["param1"],
                param2=v["param2"],
                param3=v["param3"],
                param4=v["param4"],
                x=v["x"],
                y=v["y"],
                z=v["z"],
            )
            check_item_in_mission(item, len(items), home)
        except MissionError as exc:
            raise exc.located(line=line_no, seq=v["seq"]) from None
        items.append(item)
    if home is None:
        raise MissionError(
            "no home line: the first item line must be home (seq 0, frame 0, lat lon alt AMSL)",
            line=len(lines) + 1,
            seq=0,
        )
    return Mission(home=home, items=tuple(items))


def _wpl_home(v: dict, line: int) -> HomePosition:
    if v["seq"] != 0:
        raise MissionError(
            f"the first item line has seq {v['seq']}; it must be home with seq 0 (MAVProxy "
            "and Mission Planner put home first)",
            line=line,
            field="seq",
        )
    if v["frame"] != MavFrame.GLOBAL:
        raise MissionError(
            f"home frame {v['frame']} is not supported; home is written in MAV_FRAME_GLOBAL (0),"
            " altitude above mean sea level",
            line=line,
            seq=0,
            field="frame",
        )
    # Mission Planner writes command 0 for home; pymavlink reads it as a waypoint too.
    if v["command"] not in (0, MavCmd.NAV_WAYPOINT):
        raise MissionError(
            f"home command {v['command']} is not supported; home is MAV_CMD_NAV_WAYPOINT (16)",
            line=line,
            seq=0,
            field="command",
        )
    try:
        return HomePosition(lat_deg=v["x"], lon_deg=v["y"], alt_amsl_m=v["z"])
    except MissionError as exc:
        raise exc.located(line=line) from None


def dump_wpl(mission: Mission) -> str:
    """Write a QGC WPL 110 mission: header, home (seq 0), the items; tab separated."""
    if not isinstance(mission, Mission):
        raise MissionError(f"dump_wpl needs a Mission, got {type(mission).__name__}")
    h = mission.home
    rows = [WPL_HEADER]
    home_row = [0, 1, int(MavFrame.GLOBAL), int(MavCmd.NAV_WAYPOINT)]
    home_row += [0.0, 0.0, 0.0, 0.0, h.lat_deg, h.lon_deg, h.alt_amsl_m, 1]
    rows.append(_wpl_row(home_row))
    for it in mission.items:
        row = [it.seq, int(it.current), it.frame, it.command]
        row += [it.param1, it.param2, it.param3, it.param4, it.x, it.y, it.z]
        row.append(int(it.autocontinue))
        rows.append(_wpl_row(row))
    return "\n".join(rows) + "\n"


def _wpl_row(values: list) -> str:
    return "\t".join(
        str(v) if name in _INT_FIELDS else _format_number(v)
        for name, v in zip(_WPL_FIELDS, values, strict=True)
    )


# ---------------------------------------------------------------------------------------------
# QGC .plan

_PLAN_PARAM_FIELDS = ("param1", "param2", "param3", "param4", "x", "y", "z")
_QGC_ALT_RELATIVE = 1  # QGC AltitudeMode: 1 relative to launch, 2 AMSL
_QGC_ALT_AMSL = 2
_QGC_FIRMWARE_PX4 = 12  # MAV_AUTOPILOT_PX4
_QGC_VEHICLE_QUADROTOR = 2  # MAV_TYPE_QUADROTOR


def _require(obj: dict, key: str, kind: type, what: str, *, where: str, seq: int | None = None):
    """Return obj[key] if it is of type ``kind`` (bool is not an int here), else raise."""
    field = key if key in ("command", "frame") else None
    if key not in obj:
        raise MissionError(
            f"the key {key!r} is missing ({what})", where=where, seq=seq, field=field
        )
    value = obj[key]
    if (isinstance(value, bool) and kind is not bool) or not isinstance(value, kind):
        raise MissionError(f"{key} = {value!r} must be {what}", where=where, seq=seq, field=field)
    return value


def _plan_number(value, where: str) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MissionError(f"{where} = {value!r} is not a number (or null)")
    return float(value)


def parse_plan(text: str) -> Mission:
    """Read a QGroundControl .plan (JSON) mission."""
    if not isinstance(text, str):
        raise MissionError(f"plan text must be a str, got {type(text).__name__}")
    try:
        doc = json.loads(text.removeprefix("\ufeff"))
    except json.JSONDecodeError as exc:
        raise MissionError(
            f"not valid JSON: {exc.msg} (column {exc.colno})",
            line=exc.lineno,
        ) from None
    if not isinstance(doc, dict):
        raise MissionError("a .plan file must hold a JSON object at the top")
    file_type = doc.get("fileType")
    if file_type != "Plan":
        raise MissionError(f"fileType is {file_type!r}; a QGC plan has fileType 'Plan'")
    version = _require(doc, "version", int, "the integer 1", where="plan")
    if version != 1:
        raise MissionError(f"plan version {version} is not supported; only version 1 is")
    mission = _require(doc, "mission", dict, "an object", where="plan")
    mversion = _require(mission, "version", int, "the integer 2", where="mission")
    if mversion != 2:
        raise MissionError(
            f"mission version {mversion} is not supported; only version 2 (QGC 3.3 and later)"
        )
    for key in ("cruiseSpeed", "hoverSpeed"):
        if key in mission and mission[key] is not None:
            _plan_number(mission[key], f"mission.{key}")
    home_list = _require(mission, "plannedHomePosition", list, "[lat, lon, alt]", where="mission")
    if len(home_list) != 3:
        raise MissionError(
            f"mission.plannedHomePosition has {len(home_list)} values; 3 expected "
            "[lat, lon, alt AMSL]",
            seq=0,
        )
    lat, lon, alt = (
        _plan_number(v, f"mission.plannedHomePosition[{i}]") for i, v in enumerate(home_list)
    )
    try:
        home = HomePosition(lat_deg=lat, lon_deg=lon, alt_amsl_m=alt)
    except MissionError as exc:
        raise exc.located(where="mission.plannedHomePosition") from None
    raw_items = _require(mission, "items", list, "a list of items", where="mission")
    items = [_plan_item(obj, index, home) for index, obj in enumerate(raw_items)]
    _reject_fence_and_rally(doc)
    return Mission(home=home, items=tuple(items))


def _plan_item(obj, index: int, home: HomePosition) -> MissionItem:
    where = f"mission.items[{index}]"
    seq = index + 1
    if not isinstance(obj, dict):
        raise MissionError("a mission item must be a JSON object", seq=seq, where=where)
    kind = obj.get("type")
    if kind == "ComplexItem":
        name = obj.get("complexItemType", "?")
        raise MissionError(
            f"ComplexItem {name!r} is not supported (surveys and scans are out of scope); "
            "in QGroundControl, convert it to waypoints or save a WPL file from the vehicle",
            seq=seq,
            where=where,
            result=MavMissionResult.UNSUPPORTED,
        )
    if kind != "SimpleItem":
        raise MissionError(
            f"item type {kind!r} is not supported; use 'SimpleItem'", seq=seq, where=where
        )
    command = _require(obj, "command", int, "an integer MAV_CMD", where=where, seq=seq)
    frame = _require(obj, "frame", int, "an integer MAV_FRAME", where=where, seq=seq)
    auto = _require(obj, "autoContinue", bool, "true or false", where=where, seq=seq)
    params = _require(obj, "params", list, "a list of 7 numbers", where=where, seq=seq)
    if len(params) != 7:
        raise MissionError(
            f"params has {len(params)} values; 7 expected [p1, p2, p3, p4, lat, lon, alt]",
            seq=seq,
            where=where,
        )
    values = {}
    for name, raw in zip(_PLAN_PARAM_FIELDS, params, strict=True):
        if raw is not None and (isinstance(raw, bool) or not isinstance(raw, int | float)):
            raise MissionError(
                f"{name} = {raw!r} is not a number (or null)", seq=seq, where=where, field=name
            )
        values[name] = math.nan if raw is None else float(raw)
    try:
        item = MissionItem(seq=seq, frame=frame, command=command, autocontinue=auto, **values)
        check_item_in_mission(item, index, home)
    except MissionError as exc:
        raise exc.located(where=where) from None
    return item


def _reject_fence_and_rally(doc: dict) -> None:
    fence = doc.get("geoFence") or {}
    if isinstance(fence, dict):
        count = sum(
            len(fence.get(k) or ()) for k in ("circles", "polygons", "polygon") if k in fence
        )
        if count:
            raise MissionError(
                f"geoFence holds {count} shape(s): geofences are not supported yet, and a plan "
                "is not flown without the fence it asks for; remove the fence from the plan"
            )
    rally = doc.get("rallyPoints") or {}
    if isinstance(rally, dict) and rally.get("points"):
        raise MissionError(
            f"rallyPoints holds {len(rally['points'])} point(s): rally points are not "
            "supported (RTL returns to home); remove them from the plan"
        )


def _json_number(value: float):
    if math.isnan(value):
        return None
    if value.is_integer() and abs(value) < 2.0**53:
        return int(value)
    return value


def dump_plan(
    mission: Mission, *, cruise_speed_m_s: float = 15.0, hover_speed_m_s: float = 5.0
) -> str:
    """Write a QGroundControl .plan (JSON, keys sorted and indented as QGC writes them).

    cruise_speed_m_s, hover_speed_m_s: QGC's planning speeds (its defaults); they are not part
    of the mission the vehicle flies (use DO_CHANGE_SPEED items for that).
    """
    if not isinstance(mission, Mission):
        raise MissionError(f"dump_plan needs a Mission, got {type(mission).__name__}")
    items = []
    for it in mission.items:
        obj = {
            "autoContinue": it.autocontinue,
            "command": it.command,
            "doJumpId": it.seq,
            "frame": it.frame,
            "params": [_json_number(getattr(it, name)) for name in _PLAN_PARAM_FIELDS],
            "type": "SimpleItem",
        }
        if it.command in POSITION_COMMANDS and it.frame in GLOBAL_FRAMES:
            obj["AMSLAltAboveTerrain"] = None
            obj["Altitude"] = _json_number(it.z)
            obj["AltitudeMode"] = (
                _QGC_ALT_RELATIVE if it.frame in RELATIVE_FRAMES else _QGC_ALT_AMSL
            )
        items.append(obj)
    h = mission.home
    doc = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": cruise_speed_m_s,
            "firmwareType": _QGC_FIRMWARE_PX4,
            "globalPlanAltitudeMode": _QGC_ALT_RELATIVE,
            "hoverSpeed": hover_speed_m_s,
            "items": items,
            "plannedHomePosition": [h.lat_deg, h.lon_deg, h.alt_amsl_m],
            "vehicleType": _QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"
