"""Argument checks shared by the core: shapes and finiteness, with errors that say what to do."""

from __future__ import annotations

import numpy as np

from uautopilot.errors import InvalidInputError


def finite_array(value, name: str, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float array, raising InvalidInputError if it is not finite.

    ``shape`` may use None for a free dimension, e.g. (None, 12) for N states.
    """
    if (
        type(value) is np.ndarray
        and value.dtype == np.float64
        and (shape is None or value.shape == shape)
        and np.isfinite(value).all()
    ):
        return value  # fast path: already a finite float array of the right shape
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidInputError(f"{name}: cannot be read as numbers ({exc})") from exc
    if shape is not None:
        ok = arr.ndim == len(shape) and all(
            want is None or want == got for want, got in zip(shape, arr.shape, strict=True)
        )
        if not ok:
            want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
            raise InvalidInputError(f"{name}: shape {arr.shape} given, {want} expected")
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))
        where = tuple(int(i) for i in bad[0]) if arr.ndim else ()
        raise InvalidInputError(
            f"{name}: holds NaN or Inf (first at index {where}); "
            "check the sensor or estimator feeding it"
        )
    return arr


def square_matrix(value, name: str, n: int | None = None) -> np.ndarray:
    """Return a finite square float matrix of size n (any size if n is None)."""
    arr = finite_array(value, name)
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or (n is not None and arr.shape[0] != n):
        want = f"({n}, {n})" if n is not None else "square"
        raise InvalidInputError(f"{name}: shape {arr.shape} given, {want} expected")
    return arr


def argparse_type(parse):
    """``parse`` as an argparse ``type=``: its InvalidInputError becomes the usage error's
    message (argparse would otherwise print only "invalid value")."""
    import argparse

    def convert(text: str):
        try:
            return parse(text)
        except InvalidInputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None

    convert.__name__ = getattr(parse, "__name__", "value")
    return convert
