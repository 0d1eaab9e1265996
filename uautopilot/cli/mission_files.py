"""Mission files on disk: the thin edge around ``uautopilot.mission.formats``.

The format is chosen by the file extension: ``.waypoints`` and ``.txt`` are QGC WPL 110
(MAVProxy, Mission Planner), ``.plan`` is a QGroundControl plan (JSON).
"""

from __future__ import annotations

from pathlib import Path

from uautopilot.mission.formats import dump_plan, dump_wpl, parse_plan, parse_wpl
from uautopilot.mission.model import Mission, MissionError

_WPL_SUFFIXES = (".waypoints", ".txt")
_PLAN_SUFFIXES = (".plan",)
SUPPORTED = "QGC WPL 110 (.waypoints, .txt) or QGroundControl plan (.plan)"


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in _WPL_SUFFIXES:
        return "wpl"
    if suffix in _PLAN_SUFFIXES:
        return "plan"
    raise MissionError(
        f"{path}: the extension {suffix or '(none)'!r} is not a mission format; "
        f"supported: {SUPPORTED}"
    )


def load_mission(path: str | Path) -> Mission:
    """Read a mission file; errors name the path (and the line or item at fault)."""
    path = Path(path)
    kind = _kind(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(
            f"{path}: no such mission file; give the path of a {SUPPORTED} file"
        ) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionError(f"{path}: cannot be read as a text mission file ({exc})") from None
    try:
        return parse_wpl(text) if kind == "wpl" else parse_plan(text)
    except MissionError as exc:
        raise _with_path(exc, path) from None


def save_mission(path: str | Path, mission: Mission) -> None:
    """Write a mission file in the format its extension names (overwrites)."""
    path = Path(path)
    text = dump_wpl(mission) if _kind(path) == "wpl" else dump_plan(mission)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MissionError(f"{path}: cannot write the mission file ({exc})") from None


def _with_path(exc: MissionError, path: Path) -> MissionError:
    located = MissionError(
        f"{path}: {exc}",
        field=exc.field,
        result=exc.mav_mission_result,
    )
    located.seq, located.line, located.where = exc.seq, exc.line, exc.where
    return located
