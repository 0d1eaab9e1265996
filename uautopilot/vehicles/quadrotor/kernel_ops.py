"""The few non-arithmetic operations the control kernels need, for floats and for rows.

The cascade (:mod:`uautopilot.vehicles.quadrotor.cascade`) and the allocation
(:mod:`uautopilot.vehicles.quadrotor.allocation`) are written once, as plain arithmetic on per-axis
and
per-motor components plus the operations of a ``KernelOps`` namespace, in the style of
``dynamics.state_rates``. With ``FLOAT_OPS`` the components are Python floats: one vehicle, no
numpy call (numpy costs more than the arithmetic on 3-element arrays). With ``ARRAY_OPS`` they
are equal-length 1-D arrays, one entry per vehicle: N vehicles in one pass. Comparisons
(``>``, ``!=``), ``abs`` and ``|`` (logical or) work on both as they are.

The float versions return what the numpy ufuncs return for finite inputs (``minimum``,
``maximum``, ``clip`` and ``where`` exactly; the transcendental functions to the last bit or
two, ``math`` and numpy use different implementations). Callers keep NaN and Inf out: the
float ``minimum`` / ``maximum`` do not propagate NaN as numpy does.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class KernelOps:
    """sin, cos, asin, atan2(y, x), hypot(x, y), sqrt; minimum(a, b), maximum(a, b),
    clip(x, lo, hi) (lo <= hi), where(cond, a, b) (both a and b are evaluated) and
    divide_positive(num, den, fallback): num / den where den > 0, else fallback (no division
    by zero is attempted, and no warning raised)."""

    sin: Callable
    cos: Callable
    asin: Callable
    atan2: Callable
    hypot: Callable
    sqrt: Callable
    minimum: Callable
    maximum: Callable
    clip: Callable
    where: Callable
    divide_positive: Callable


def _minimum(a: float, b: float) -> float:
    return a if a <= b else b


def _maximum(a: float, b: float) -> float:
    return a if a >= b else b


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


def _where(cond: bool, a: float, b: float) -> float:
    return a if cond else b


def _divide_positive(num: float, den: float, fallback: float) -> float:
    return num / den if den > 0.0 else fallback


def _divide_positive_rows(num, den, fallback):
    positive = den > 0.0
    return np.where(positive, num / np.where(positive, den, 1.0), fallback)


FLOAT_OPS = KernelOps(
    sin=math.sin,
    cos=math.cos,
    asin=math.asin,
    atan2=math.atan2,
    hypot=math.hypot,
    sqrt=math.sqrt,
    minimum=_minimum,
    maximum=_maximum,
    clip=_clip,
    where=_where,
    divide_positive=_divide_positive,
)

ARRAY_OPS = KernelOps(
    sin=np.sin,
    cos=np.cos,
    asin=np.arcsin,
    atan2=np.arctan2,
    hypot=np.hypot,
    sqrt=np.sqrt,
    minimum=np.minimum,
    maximum=np.maximum,
    clip=np.clip,
    where=np.where,
    divide_positive=_divide_positive_rows,
)
