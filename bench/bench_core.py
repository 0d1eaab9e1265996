"""Micro-benchmark of the control core: one controller step, one inversion, the root solver.

Prints a table of median times (over ``--runs`` repeats, each timing many calls with
time.perf_counter) of:

- one ``UStateSpaceController.step`` on the ch. 4 case II plant (2 states, affine row) and on
  the F-16 case III model (4 states), single call;
- one 4x4 MIMO ``invert`` (square lambda1, linear solve), single call;
- one ``solve_input`` on a single Hammerstein-like cubic (closed form) and a single quintic
  (Newton, eq. 2.8, checked against companion-matrix roots);
- the vectorised ``solve_input`` on N = 10,000 cubics and N = 10,000 quintics: the time of one
  call, the time per plant, and per plant / single call (below 1 means the batch pays off).

``invert`` and ``UStateSpaceController.step`` take one state at a time (no batch axis); the
table says so instead of timing a Python loop as if it were a batch.

Run: .venv/bin/python bench/bench_core.py [--runs 7] [--n 10000]
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uautopilot.methods.umodel import RootCase, solve_input
from uautopilot.methods.ustatespace import invert
from uautopilot.thesis.cases import ch4_siso, f16_case3

#: x(k) = 1 + u - u^2 + 0.2 u^3 of thesis eq. (3.29): the cubic part of the Hammerstein U-model.
CUBIC = (1.0, -1.0, 0.2)
#: a quintic with one real root: lambda_0 + u + 0.1 u^3 + 0.01 u^5 (strictly increasing).
QUINTIC = (1.0, 0.0, 0.1, 0.0, 0.01)


@dataclass(frozen=True)
class Timing:
    label: str
    seconds: float  # median time of one call
    plants: int = 1  # plants solved by one call


def median_seconds_per_call(fn: Callable[[], object], calls: int, runs: int) -> float:
    """Median over ``runs`` repeats of (time of ``calls`` calls) / calls, after a warm-up."""
    fn()
    per_call = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        per_call.append((time.perf_counter() - t0) / calls)
    return statistics.median(per_call)


def cubic_plants(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """N Hammerstein-like cubics (lambda_0 varies), targets and previous inputs."""
    coeffs = np.empty((n, 4))
    coeffs[:, 0] = rng.uniform(0.5, 1.5, n)
    coeffs[:, 1:] = CUBIC
    return coeffs, rng.uniform(-1.0, 2.0, n), rng.uniform(-0.5, 0.5, n)


def quintic_plants(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    coeffs = np.empty((n, 6))
    coeffs[:, 0] = rng.uniform(-1.0, 1.0, n)
    coeffs[:, 1:] = QUINTIC
    return coeffs, rng.uniform(-2.0, 2.0, n), rng.uniform(-0.5, 0.5, n)


def check_batch(coeffs, target, u_prev, method: str, expected: RootCase) -> None:
    """The batch answer equals the one-plant answers (first 20 plants) and is exact."""
    batch = solve_input(coeffs, target, u_prev, method=method)
    if not np.all(batch.case == expected):
        raise SystemExit(f"benchmark plants are not all {expected.name}: fix the plant set")
    for i in range(20):
        one = solve_input(coeffs[i], target[i], u_prev[i], method=method)
        if abs(float(one.u) - float(batch.u[i])) > 1e-12 * max(1.0, abs(float(one.u))):
            raise SystemExit(f"plant {i}: batch u {batch.u[i]} != single u {one.u}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=7, help="repeats; the median is shown")
    parser.add_argument("--n", type=int, default=10_000, help="plants in the vectorised solve")
    args = parser.parse_args(argv)
    runs, n = max(args.runs, 1), args.n
    rng = np.random.default_rng(0)

    # one controller step, single call
    ctrl_ii = ch4_siso.controller("II")
    x_ii, w_ii = np.array(ch4_siso.X0), np.zeros(1)
    ctrl_f16 = f16_case3.controller()
    x_f16, w_f16 = np.array(f16_case3.X0), np.zeros(1)

    # one 4x4 MIMO inversion
    l1 = rng.normal(size=(4, 4)) + 4.0 * np.eye(4)
    l0, x_d = rng.normal(size=4), rng.normal(size=4)

    c3, t3, u3 = cubic_plants(n, rng)
    c5, t5, u5 = quintic_plants(n, rng)
    check_batch(c3, t3, u3, "auto", RootCase.CLOSED_FORM)
    check_batch(c5, t5, u5, "auto", RootCase.NEWTON)

    single = [
        Timing(
            "UStateSpaceController.step, ch4 case II (n=2, 1 row)",
            median_seconds_per_call(lambda: ctrl_ii.step(x_ii, w_ii, ch4_siso.DT), 2000, runs),
        ),
        Timing(
            "UStateSpaceController.step, F-16 case III (n=4, 1 row)",
            median_seconds_per_call(lambda: ctrl_f16.step(x_f16, w_f16, f16_case3.DT), 2000, runs),
        ),
        Timing(
            "invert, 4x4 MIMO (linear solve)",
            median_seconds_per_call(lambda: invert(x_d, l0, l1), 2000, runs),
        ),
    ]
    cubic_one = Timing(
        "solve_input, 1 cubic (closed form)",
        median_seconds_per_call(lambda: solve_input(c3[0], t3[0], u3[0]), 1000, runs),
    )
    quintic_one = Timing(
        "solve_input, 1 quintic (Newton + companion check)",
        median_seconds_per_call(lambda: solve_input(c5[0], t5[0], u5[0]), 500, runs),
    )
    cubic_batch = Timing(
        f"solve_input, {n:,} cubics (closed form, vectorised)",
        median_seconds_per_call(lambda: solve_input(c3, t3, u3), 5, runs),
        plants=n,
    )
    quintic_batch = Timing(
        f"solve_input, {n:,} quintics (Newton, vectorised)",
        median_seconds_per_call(lambda: solve_input(c5, t5, u5), 3, runs),
        plants=n,
    )

    print(f"Control-core timings: median of {runs} repeats, each many calls (time.perf_counter)")
    print()
    head = f"{'what':<56} {'per call':>12} {'per plant':>12} {'/ single':>9}"
    print(head)
    print("-" * len(head))
    for t in (*single, cubic_one, quintic_one):
        print(f"{t.label:<56} {t.seconds * 1e6:>9.1f} us {t.seconds * 1e6:>9.1f} us {'1':>9}")
    for t, one in ((cubic_batch, cubic_one), (quintic_batch, quintic_one)):
        per_plant = t.seconds / t.plants
        ratio = per_plant / one.seconds
        print(f"{t.label:<56} {t.seconds * 1e3:>9.2f} ms {per_plant * 1e6:>9.3f} us {ratio:>9.4f}")
    print()
    print(
        "invert / UStateSpaceController.step: no batch support (one state per call; "
        "lambda0/lambda1 are callables of one state), so no vectorised figure."
    )
    print(
        "'/ single' = vectorised time per plant / time of one single-plant call "
        "(0.01 = 100x cheaper per plant)."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
