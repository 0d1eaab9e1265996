"""Mission text formats: QGC WPL 110 (MAVProxy, Mission Planner) and QGC .plan JSON.

Strings in, strings out (files are read at the edge, ``uautopilot.cli.mission_files``).

QGC WPL 110: first line ``QGC WPL 110``; then one item a line, 12 fields separated by tabs
(any whitespace is accepted when reading)::

    seq current frame command param1 param2 param3 param4 x(lat) y(lon) z(alt) autocontinue

The first item line is home (seq 0, altitude above mean sea level, frame MAV_FRAME_GLOBAL (0)
or MAV_FRAME_GLOBAL_INT (5)), as MAVProxy and Mission Planner write it; its command is not
read (Mission Planner writes 0 or 16, MAVSDK's sample a takeoff), as MAVProxy reads it. Items
follow and are numbered 1, 2, ... in file order, as MAVProxy loads them (ArduPilot's own
autotest files skip a number now and then); a DO_JUMP's target is the file's number. Blank lines
and ``#`` comment lines are skipped (pymavlink writes comments so), CRLF and any whitespace
between fields are accepted; anything else that is not a number where a number belongs is an
error naming the line and the field. Numbers are written in the shortest form that reads back
to the same double, ``nan`` for "not given" (as MAVProxy writes it).

QGC .plan: JSON with ``mission.plannedHomePosition`` = [lat, lon, alt AMSL] and
``mission.items``; a ``SimpleItem``'s ``params`` are [p1, p2, p3, p4, lat, lon, alt] (``null`` =
NaN, as QGC writes it), or, in the older layout (QGC 3.2 and before), 4 params and a
``coordinate`` [lat, lon, alt]. Items get seq 1, 2, ... in order. A ``ComplexItem`` (survey,
corridor scan) is flown from the items it stores (``TransectStyleComplexItem.Items``, what QGC
generated and would upload); one that stores none (a survey without ``Items``, a structure
scan, which QGC always regenerates) is refused naming what is missing. A DO_JUMP's param1 is the
target's ``doJumpId``, turned into its seq. ``//`` and ``/* */`` comments, which jsoncpp (MAVSDK)
reads and PX4's fw_mission.plan carries, are skipped. ``geoFence`` (polygons, circles; version 1
and 2) and ``rallyPoints`` are loaded into the Mission (``uautopilot.mission.geofence`` and
``.rally`` use them); ``cruiseSpeed`` and ``hoverSpeed`` too, and the vehicles fly at them. A
plan without a ``mission`` section loads as an empty mission at DEFAULT_HOME (a fence-only
plan). The ``current`` flag has no place in a .plan and reads as False.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np

from uautopilot.mission.model import (
    ABSOLUTE_FRAMES,
    DEFAULT_HOME,
    GLOBAL_FRAMES,
    POSITION_COMMANDS,
    RELATIVE_FRAMES,
    FenceCircle,
    FencePolygon,
    GeoFence,
    HomePosition,
    MavCmd,
    MavFrame,
    MavMissionResult,
    Mission,
    MissionError,
    MissionItem,
    RallyPoint,
    check_item_in_mission,
    command_name,
    frame_name,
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
        v["seq"] = len(items) + 1  # file order, as MAVProxy numbers them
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
    if v["frame"] not in ABSOLUTE_FRAMES:
        raise MissionError(
            f"home frame {frame_name(v['frame'])} is not supported; home is written in "
            "MAV_FRAME_GLOBAL (0) or MAV_FRAME_GLOBAL_INT (5), altitude above mean sea level",
            line=line,
            seq=0,
            field="frame",
        )
    # The command is not read (Mission Planner writes 0 or 16), as MAVProxy reads home.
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
_QGC_ALT_CALC_ABOVE_TERRAIN = 3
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


def _strip_json_comments(text: str) -> str:
    """``text`` with // and /* */ comments outside strings blanked (line numbers kept)."""
    out = []
    i, n = 0, len(text)
    in_string = False
    while i < n:
        c = text[i]
        if in_string:
            out.append(c)
            if c == "\\" and i + 1 < n:
                out.append(text[i + 1])
                i += 1
            elif c == '"':
                in_string = False
        elif c == '"':
            in_string = True
            out.append(c)
        elif text.startswith("//", i):
            end = text.find("\n", i)
            i = n if end < 0 else end
            continue
        elif text.startswith("/*", i):
            end = text.find("*/", i + 2)
            end = n if end < 0 else end + 2
            out.append("".join(ch if ch == "\n" else " " for ch in text[i:end]))
            i = end
            continue
        else:
            out.append(c)
        i += 1
    return "".join(out)


def _load_json(text: str):
    text = text.removeprefix("\ufeff")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        first = exc
    try:  # jsoncpp (MAVSDK) reads comments, and PX4 ships a plan with one
        return json.loads(_strip_json_comments(text))
    except json.JSONDecodeError:
        raise MissionError(
            f"not valid JSON: {first.msg} (column {first.colno})", line=first.lineno
        ) from None


#: Survey / corridor-scan ComplexItem versions whose layout this reader knows (QGC 3.4 - 4.x).
_TRANSECT_VERSIONS = {"survey": (3, 4, 5), "CorridorScan": (1, 2, 3)}


def parse_plan(text: str) -> Mission:
    """Read a QGroundControl .plan (JSON) mission."""
    if not isinstance(text, str):
        raise MissionError(f"plan text must be a str, got {type(text).__name__}")
    doc = _load_json(text)
    if not isinstance(doc, dict):
        raise MissionError("a .plan file must hold a JSON object at the top")
    file_type = doc.get("fileType")
    if file_type != "Plan":
        raise MissionError(f"fileType is {file_type!r}; a QGC plan has fileType 'Plan'")
    version = _require(doc, "version", int, "the integer 1", where="plan")
    if version != 1:
        raise MissionError(f"plan version {version} is not supported; only version 1 is")
    fence = _plan_fence(doc.get("geoFence"))
    rally = _plan_rally(doc.get("rallyPoints"))
    if "mission" not in doc:  # a fence / rally plan: nothing to fly
        return Mission(home=DEFAULT_HOME, items=(), fence=fence, rally_points=rally)
    mission = _require(doc, "mission", dict, "an object", where="plan")
    mversion = _require(mission, "version", int, "the integer 2", where="mission")
    if mversion != 2:
        raise MissionError(
            f"mission version {mversion} is not supported; only version 2 (QGC 3.3 and later)"
        )
    speeds = {}
    for key, name in (("cruiseSpeed", "cruise_speed_m_s"), ("hoverSpeed", "hover_speed_m_s")):
        if key in mission and mission[key] is not None:
            value = _plan_number(mission[key], f"mission.{key}")
            if not (math.isfinite(value) and value > 0):
                raise MissionError(f"mission.{key} = {value} must be a speed > 0 m/s")
            speeds[name] = value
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
    flat: list[tuple[dict, str]] = []  # (SimpleItem, where), complex items expanded
    for index, obj in enumerate(raw_items):
        flat += _plan_entries(obj, f"mission.items[{index}]", len(flat) + 1)
    jump_ids = {}
    for k, (obj, _) in enumerate(flat):
        jid = obj.get("doJumpId")
        if isinstance(jid, int) and not isinstance(jid, bool):
            jump_ids.setdefault(jid, k + 1)
    items = [_plan_item(obj, k, home, where, jump_ids) for k, (obj, where) in enumerate(flat)]
    try:
        return Mission(home=home, items=tuple(items), fence=fence, rally_points=rally, **speeds)
    except MissionError as exc:
        where = None if exc.seq is None else flat[exc.seq - 1][1]
        raise exc.located(where=where) from None


def _plan_entries(obj, where: str, seq: int) -> list[tuple[dict, str]]:
    """The SimpleItems ``obj`` stands for: itself, or a ComplexItem's stored items."""
    if not isinstance(obj, dict):
        raise MissionError("a mission item must be a JSON object", seq=seq, where=where)
    kind = obj.get("type")
    if kind == "SimpleItem":
        return [(obj, where)]
    if kind != "ComplexItem":
        raise MissionError(
            f"item type {kind!r} is not supported; use 'SimpleItem' or 'ComplexItem'",
            seq=seq,
            where=where,
        )
    name = obj.get("complexItemType", "?")
    if name in _TRANSECT_VERSIONS:
        version = obj.get("version")
        if version not in _TRANSECT_VERSIONS[name]:
            raise MissionError(
                f"ComplexItem {name!r} version {version!r} is not a layout this reader knows "
                f"(versions {', '.join(map(str, _TRANSECT_VERSIONS[name]))}, as QGroundControl "
                "3.4 to 4.x write them)",
                seq=seq,
                where=where,
            )
        transect = obj.get("TransectStyleComplexItem")
        stored = transect.get("Items") if isinstance(transect, dict) else None
        if not isinstance(stored, list) or not stored:
            raise MissionError(
                f"ComplexItem {name!r} stores no generated items (TransectStyleComplexItem.Items "
                "is missing or empty), and this reader does not regenerate a survey from its "
                "polygon: open the plan in QGroundControl and save it again (QGC stores them), "
                "or export the mission as a WPL file",
                seq=seq,
                where=where,
                result=MavMissionResult.UNSUPPORTED,
            )
        out = []
        for k, sub in enumerate(stored):
            sub_where = f"{where}.TransectStyleComplexItem.Items[{k}]"
            if not isinstance(sub, dict) or sub.get("type") != "SimpleItem":
                raise MissionError(
                    "a generated item must be a SimpleItem", seq=seq + k, where=sub_where
                )
            out.append((sub, sub_where))
        return out
    if name == "StructureScan":
        raise MissionError(
            "ComplexItem 'StructureScan' stores no generated items: QGroundControl regenerates "
            "the scan from its polygon, layers and camera whenever it loads the plan, and this "
            "reader does not; in QGroundControl, save the mission as a WPL file (or upload it "
            "over MAVLink) to fly it here",
            seq=seq,
            where=where,
            result=MavMissionResult.UNSUPPORTED,
        )
    raise MissionError(
        f"ComplexItem {name!r} is not supported (known: survey, CorridorScan, StructureScan)",
        seq=seq,
        where=where,
        result=MavMissionResult.UNSUPPORTED,
    )


def _plan_item(obj: dict, index: int, home: HomePosition, where: str, jump_ids: dict):
    seq = index + 1
    command = _require(obj, "command", int, "an integer MAV_CMD", where=where, seq=seq)
    frame = _require(obj, "frame", int, "an integer MAV_FRAME", where=where, seq=seq)
    auto = _require(obj, "autoContinue", bool, "true or false", where=where, seq=seq)
    params = _require(obj, "params", list, "a list of 7 numbers", where=where, seq=seq)
    if "coordinate" in obj and len(params) == 4:  # the older layout: 4 params + coordinate
        coordinate = _require(obj, "coordinate", list, "[lat, lon, alt]", where=where, seq=seq)
        if len(coordinate) != 3:
            raise MissionError(
                f"coordinate has {len(coordinate)} values; 3 expected [lat, lon, alt]",
                seq=seq,
                where=where,
            )
        params = list(params) + list(coordinate)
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
    if command == MavCmd.DO_JUMP and values["param1"] in jump_ids:
        values["param1"] = float(jump_ids[values["param1"]])  # doJumpId -> seq
    if obj.get("AltitudeMode") == _QGC_ALT_CALC_ABOVE_TERRAIN and math.isnan(values["z"]):
        raise MissionError(
            f"{command_name(command)} has QGC AltitudeMode 3 (calculated above terrain) and no "
            "calculated altitude (params[6] and AMSLAltAboveTerrain are null): QGroundControl "
            "computes it from terrain data, which this autopilot has none of; give an altitude "
            "relative to home, or save the plan in QGC with terrain data loaded",
            seq=seq,
            where=where,
            field="z",
        )
    try:
        item = MissionItem(seq=seq, frame=frame, command=command, autocontinue=auto, **values)
        check_item_in_mission(item, index, home)
    except MissionError as exc:
        raise exc.located(where=where) from None
    return item


def _lat_lon(pair, where: str) -> tuple[float, float]:
    if not (isinstance(pair, list) and len(pair) >= 2):
        raise MissionError(f"{where} = {pair!r} must be [lat, lon]")
    return _plan_number(pair[0], f"{where}[0]"), _plan_number(pair[1], f"{where}[1]")


def _plan_fence(fence) -> GeoFence:
    """geoFence: version 2 (``polygons`` and ``circles``) or version 1 (one ``polygon``)."""
    if fence is None:
        return GeoFence()
    if not isinstance(fence, dict):
        raise MissionError(f"geoFence = {fence!r} must be an object")
    polygons, circles = [], []
    try:
        if fence.get("polygon"):  # version 1: one inclusion polygon of [lat, lon]
            where = "geoFence.polygon"
            polygons.append(
                FencePolygon(
                    tuple(_lat_lon(p, f"{where}[{k}]") for k, p in enumerate(fence["polygon"]))
                )
            )
        for k, obj in enumerate(fence.get("polygons") or ()):
            where = f"geoFence.polygons[{k}]"
            if not isinstance(obj, dict) or not isinstance(obj.get("polygon"), list):
                raise MissionError(f"{where} must be an object with a polygon list")
            vertices = tuple(
                _lat_lon(p, f"{where}.polygon[{j}]") for j, p in enumerate(obj["polygon"])
            )
            polygons.append(FencePolygon(vertices, bool(obj.get("inclusion", True))))
        for k, obj in enumerate(fence.get("circles") or ()):
            where = f"geoFence.circles[{k}]"
            circle = obj.get("circle") if isinstance(obj, dict) else None
            if not isinstance(circle, dict):
                raise MissionError(f"{where} must be an object with a circle")
            lat, lon = _lat_lon(circle.get("center"), f"{where}.circle.center")
            radius = _plan_number(circle.get("radius"), f"{where}.circle.radius")
            circles.append(FenceCircle(lat, lon, radius, bool(obj.get("inclusion", True))))
    except MissionError as exc:
        raise MissionError(f"{where}: {exc.detail}") from None
    return GeoFence(polygons=tuple(polygons), circles=tuple(circles))


def _plan_rally(rally) -> tuple[RallyPoint, ...]:
    if rally is None:
        return ()
    if not isinstance(rally, dict):
        raise MissionError(f"rallyPoints = {rally!r} must be an object")
    out = []
    for k, point in enumerate(rally.get("points") or ()):
        where = f"rallyPoints.points[{k}]"
        if not (isinstance(point, list) and len(point) == 3):
            raise MissionError(f"{where} = {point!r} must be [lat, lon, alt]")
        lat, lon = _lat_lon(point, where)
        alt = _plan_number(point[2], f"{where}[2]")
        try:
            out.append(RallyPoint(lat, lon, alt))
        except MissionError as exc:
            raise MissionError(f"{where}: {exc.detail}") from None
    return tuple(out)


def _json_number(value: float):
    if math.isnan(value):
        return None
    if value.is_integer() and abs(value) < 2.0**53:
        return int(value)
    return value


def dump_plan(
    mission: Mission,
    *,
    cruise_speed_m_s: float | None = None,
    hover_speed_m_s: float | None = None,
) -> str:
    """Write a QGroundControl .plan (JSON, keys sorted and indented as QGC writes them).

    cruise_speed_m_s, hover_speed_m_s: the planned speeds to write; None: the mission's own
    (a speed the mission has not is left out, as QGC reads a plan without it).
    """
    if not isinstance(mission, Mission):
        raise MissionError(f"dump_plan needs a Mission, got {type(mission).__name__}")
    cruise = mission.cruise_speed_m_s if cruise_speed_m_s is None else cruise_speed_m_s
    hover = mission.hover_speed_m_s if hover_speed_m_s is None else hover_speed_m_s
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
        "geoFence": {
            "circles": [
                {
                    "circle": {"center": [c.lat_deg, c.lon_deg], "radius": c.radius_m},
                    "inclusion": c.inclusion,
                    "version": 1,
                }
                for c in mission.fence.circles
            ],
            "polygons": [
                {"inclusion": p.inclusion, "polygon": [list(v) for v in p.vertices], "version": 1}
                for p in mission.fence.polygons
            ],
            "version": 2,
        },
        "groundStation": "QGroundControl",
        "mission": {
            "firmwareType": _QGC_FIRMWARE_PX4,
            "globalPlanAltitudeMode": _QGC_ALT_RELATIVE,
            "items": items,
            "plannedHomePosition": [h.lat_deg, h.lon_deg, h.alt_amsl_m],
            "vehicleType": _QGC_VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {
            "points": [[r.lat_deg, r.lon_deg, r.alt_m] for r in mission.rally_points],
            "version": 2,
        },
        "version": 1,
    }
    for key, value in (("cruiseSpeed", cruise), ("hoverSpeed", hover)):
        if value is not None:
            doc["mission"][key] = value
    return json.dumps(doc, indent=4, sort_keys=True, allow_nan=False) + "\n"
