"""argparse types shared by the command-line parsers: each refuses a bad value at once with a
hint naming what to give (argparse then exits 2 naming the option)."""

from __future__ import annotations

import argparse
import math


def vector3(axes: str, example: str):
    """An argparse type: three finite numbers, its hint naming ``axes`` (e.g. "N,E,D")."""

    def vector3(text: str) -> tuple[float, float, float]:
        try:
            parts = tuple(float(v) for v in text.split(","))
        except ValueError:
            parts = ()
        if len(parts) != 3 or not all(math.isfinite(v) for v in parts):
            raise argparse.ArgumentTypeError(f"{text!r}: give three numbers {axes}, e.g. {example}")
        return parts

    return vector3


def _float(text: str) -> float:
    """The number ``text`` says, NaN if it says none (refused by every check below)."""
    try:
        return float(text)
    except ValueError:
        return math.nan


def positive(text: str) -> float:
    value = _float(text)
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a number > 0")
    return value


def non_negative(text: str) -> float:
    value = _float(text)
    if not (math.isfinite(value) and value >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: give a number >= 0 (m/s)")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: give a whole number >= 1")
    return value
