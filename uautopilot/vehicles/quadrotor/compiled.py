"""numba builds of the float kernels, for batches of vehicles (issue 14).

The control law (``cascade.cascade_kernel``, ``allocation.allocate_kernel``) and the equations
of motion (``dynamics.state_rates``, ``dynamics.input_accels``, ``sim.quadrotor._rk4``) are
written once, as plain arithmetic on components plus a ``KernelOps`` (or ``trig``) namespace.
``compile_kernel`` compiles that same source with numba: the namespace's calls are bound to
the compiled float operations below, the constants (frozen dataclasses) become namedtuples
with the same field names (``as_record``), so a loop over vehicles runs the float code
without the interpreter. Nothing is written twice; the numpy path (``ARRAY_OPS`` on rows)
stays the reference the tests compare with.

numba is optional at run time: ``AVAILABLE`` says whether it imports; callers fall back to
the numpy rows without it. The compiled float arithmetic is IEEE double without fast-math
(no reassociation, no fused multiply-add), the order of the Python source, so it equals the
single-vehicle float path to the last bit except where the C library's sin, cos, asin and
atan2 differ from numpy's loops (a few ulp at most; tests/vehicles/quadrotor/test_compiled.py).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import textwrap
from collections import namedtuple
from functools import cache

import numpy as np

try:  # optional: the numpy rows are the reference and the fallback
    import numba

    AVAILABLE = True
except ImportError:  # pragma: no cover - exercised only where numba is not installed
    numba = None
    AVAILABLE = False

TWO_PI = 2.0 * math.pi


def require() -> None:
    """ImportError naming what to do when the compiled kernels are asked for without numba."""
    if not AVAILABLE:
        raise ImportError("the compiled kernels need numba: pip install numba (or use numpy)")


@cache
def _record_type(cls):
    """A namedtuple with ``cls``'s dataclass fields (what numba can read by attribute)."""
    return namedtuple(cls.__name__ + "Record", [f.name for f in dataclasses.fields(cls)])


def as_record(value):
    """A frozen dataclass of floats and tuples (nested ones too) as namedtuples with the same
    field names; numpy arrays (e.g. ``ModelConstants.input_accel``, which no kernel reads)
    become 0.0."""
    if dataclasses.is_dataclass(value):
        record = _record_type(type(value))
        return record(*(as_record(getattr(value, f.name)) for f in dataclasses.fields(value)))
    if isinstance(value, tuple):
        return tuple(as_record(v) for v in value)
    if hasattr(value, "shape"):
        return 0.0
    return value


def _scalar_ops() -> dict:
    """The compiled ``FLOAT_OPS`` (kernel_ops) and ``wrap_angle`` (frames), by the name the
    source rewrite binds them to."""
    njit = numba.njit

    @njit
    def minimum(a, b):
        return a if a <= b else b

    @njit
    def maximum(a, b):
        return a if a >= b else b

    @njit
    def clip(x, lo, hi):
        return lo if x < lo else hi if x > hi else x

    @njit
    def where(cond, a, b):
        return a if cond else b

    @njit
    def divide_positive(num, den, fallback):
        return num / den if den > 0.0 else fallback

    @njit
    def wrap_angle(angle):
        # frames.wrap_angle's array form: fmod is exact, moving by one period too (Sterbenz),
        # so this is math.remainder's value with -pi moved to pi (numba has no remainder)
        r = np.fmod(angle, TWO_PI)
        half = 0.5 * TWO_PI
        if r > half:
            return r - TWO_PI
        if r <= -half:
            return r + TWO_PI
        return r

    return {
        "_ops_sin": numba.njit(lambda x: math.sin(x)),
        "_ops_cos": numba.njit(lambda x: math.cos(x)),
        "_ops_asin": numba.njit(lambda x: math.asin(x)),
        "_ops_atan2": numba.njit(lambda y, x: math.atan2(y, x)),
        "_ops_hypot": numba.njit(lambda x, y: math.hypot(x, y)),
        "_ops_sqrt": numba.njit(lambda x: math.sqrt(x)),
        "_ops_minimum": minimum,
        "_ops_maximum": maximum,
        "_ops_clip": clip,
        "_ops_where": where,
        "_ops_divide_positive": divide_positive,
        "wrap_angle": wrap_angle,
    }


@cache
def _namespace() -> dict:
    require()
    return {"math": math, "inf": math.inf, **_scalar_ops()}


def compile_kernel(func, **rename):
    """``func`` (a kernel written on floats with ``ops.*`` / ``trig.*`` calls) compiled by
    numba from its own source. Its ``ops`` / ``trig`` argument stays in the signature (pass
    0); ``rename`` maps source text to replace (e.g. a list return to a tuple one). Kernels it
    calls must have been compiled first (they are looked up by name in one namespace)."""
    ns = _namespace()
    src = textwrap.dedent(inspect.getsource(func))
    src = re.sub(r"\bops\.(\w+)", r"_ops_\1", src)
    src = re.sub(r"\btrig\.(\w+)", r"_ops_\1", src)
    src = re.sub(r"def (\w+)\((.*?)\)( -> [^:]+)?:", _strip_annotations, src, count=1, flags=re.S)
    for old, new in rename.items():
        if old not in src:
            raise AssertionError(f"compile_kernel({func.__name__}): {old!r} not in its source")
        src = src.replace(old, new)
    code = compile(src, f"<compiled {func.__module__}.{func.__name__}>", "exec")
    exec(code, ns)  # the project's own kernel source, its ops bound to the compiled ones
    ns[func.__name__] = numba.njit(ns[func.__name__])
    return ns[func.__name__]


def _strip_annotations(match: re.Match) -> str:
    params = re.sub(r":\s*[^,=]+", "", match.group(2))
    return f"def {match.group(1)}({params}):"


@cache
def kernels():
    """The compiled core kernels and ``cascade_rows``, built once per process (numba compiles
    each on its first call). The plant's RK4 is compiled by ``sim.batch`` (core <- sim)."""
    from uautopilot.vehicles.quadrotor import allocation, cascade, dynamics

    compile_kernel(dynamics.thrust_axis)
    compile_kernel(dynamics.input_accels)
    compile_kernel(dynamics.state_rates)
    compile_kernel(allocation._pair_bound)
    compile_kernel(allocation._largest_share)
    compile_kernel(allocation.allocate_kernel)
    kernel = compile_kernel(cascade.cascade_kernel)

    @numba.njit
    def cascade_rows(states, refs, integral, yaw_d, k, u, new_integral, flags, wrench):
        """``cascade_kernel`` for each row: states (N, 12), refs (N, 12), integral (N, 3),
        yaw_d (N,); writes u (N, 4), new_integral (N, 3), flags (N, 4): allocation
        saturated, tilt limited, tilt bound, acceleration bound; wrench (N, 4)."""
        for i in range(states.shape[0]):
            x = states[i]
            f = refs[i]
            s = (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11])
            ref = (f[0], f[1], f[2], f[3], f[4], f[5], f[6], f[7], f[8], f[9], f[10], f[11])
            integ = (integral[i, 0], integral[i, 1], integral[i, 2])
            r = kernel(s, ref, integ, yaw_d[i], k, 0)
            alloc = r[6]
            for j in range(4):
                u[i, j] = alloc[1][j]
                wrench[i, j] = r[5][j]
            for j in range(3):
                new_integral[i, j] = r[8][j]
            flags[i, 0] = alloc[2]
            flags[i, 1] = r[7]
            flags[i, 2] = r[9][0]
            flags[i, 3] = r[9][1]

    ns = _namespace()
    ns["cascade_rows"] = cascade_rows
    return ns
