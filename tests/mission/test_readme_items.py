"""The README's mission-items tables list exactly the commands the core accepts and refuses."""

import re
from pathlib import Path

from uautopilot.mission.model import REFUSED_COMMANDS, MavCmd

README = Path(__file__).resolve().parents[2] / "README.md"


def _section(title: str) -> str:
    text = README.read_text()
    start = text.index(f"## {title}")
    return text[start : text.index("\n## ", start + 3)]


def _rows(table_text: str) -> list[tuple[str, set[int]]]:
    rows = []
    for line in table_text.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) >= 3 and re.fullmatch(r"[\d /,]+", cells[1] or "x"):
            rows.append((cells[0], {int(n) for n in re.findall(r"\d+", cells[1])}))
    return rows


def test_the_supported_table_is_the_commands_mavcmd_accepts():
    text = _section("Supported mission commands")
    supported, refused = text.split("Refused, because", 1)
    numbers = set().union(*(n for _, n in _rows(supported)))
    assert numbers == {int(c) for c in MavCmd}
    for names, nums in _rows(supported):  # the row's first name is MAVLink's for its number
        assert names.split(" / ")[0] == MavCmd(min(nums)).name, (names, nums)
    refused_numbers = set().union(*(n for _, n in _rows(refused)))
    assert refused_numbers == set(REFUSED_COMMANDS)
