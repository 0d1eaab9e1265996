"""The check a U-state-space design runs on itself: are its internal dynamics stable?

For each operating point (a discrete linear(ised) model x+ = G x + H u of the whole state) the
check computes (docs/thesis.md §4.4):

1. the zero dynamics of the inverted rows (thesis eq. (4.29), discrete form,
   :func:`uautopilot.methods.zero_dynamics.zero_dynamics`): what the other states do while the
   inverted rows are held; unstable means a non-minimum-phase choice of rows;
2. the loop the design makes on that model, A_d + P (G - A_d)
   (:func:`~uautopilot.methods.zero_dynamics.closed_loop_matrix`): the inverted rows move as
   A_d says, the others as the plant does.

The verdict is the second one's: a design is refused when that loop has a mode with
|z| > 1 + tol, because then the inverted rows track while the rest of the state diverges.
Unstable zero dynamics under a stable loop are reported, not refused: the design's desired
rows feed back the internal states and stabilise them (the ch. 6 pendulum, whose cart
velocity row is inverted while the pendulum, with the cart held, would fall). Without a model
of the un-inverted rows (a companion-form design and no operating point) nothing can be
checked and the report says so.

:func:`check_design` is one point, :func:`check_operating_points` several (the worst is
reported), :func:`require_stable` raises the DesignError.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from uautopilot.errors import DesignError, InvalidInputError
from uautopilot.methods.zero_dynamics import (
    MARGINAL_TOL,
    Mode,
    Stability,
    ZeroDynamics,
    closed_loop_matrix,
    describe_modes,
    modes_of,
    selector,
    worst,
    zero_dynamics,
)
from uautopilot.validate import finite_array

__all__ = [
    "DesignCheck",
    "InternalDynamicsReport",
    "OperatingPoint",
    "check_design",
    "check_operating_points",
    "require_stable",
    "unchecked",
]


@dataclass(frozen=True, eq=False)
class OperatingPoint:
    """A discrete linear model of the whole state at one operating point.

    label: what the point is ("hover", "180 m/s, 3,750 m"). G (n, n), H (n, p): x+ = G x + H u
    in deviations from the point, at the design's sample time.
    """

    label: str
    G: np.ndarray
    H: np.ndarray

    def __post_init__(self) -> None:
        g = np.array(finite_array(self.G, "G"), dtype=float)
        h = np.array(finite_array(self.H, "H"), dtype=float)
        if h.ndim == 1:
            h = h.reshape(-1, 1)
        n = h.shape[0]
        if g.ndim != 2 or g.shape != (n, n):
            raise InvalidInputError(f"G: shape {g.shape} given, ({n}, {n}) expected")
        g.setflags(write=False)
        h.setflags(write=False)
        object.__setattr__(self, "G", g)
        object.__setattr__(self, "H", h)
        object.__setattr__(self, "label", str(self.label))


@dataclass(frozen=True, eq=False)
class InternalDynamicsReport:
    """The check at one operating point.

    label: the operating point. rows: names of the inverted rows; state_names: all states.
    zero_dynamics: the rows' zero dynamics (None if unchecked). closed_loop: modes of the loop
    the design makes there, least stable first (empty if unchecked). design_mismatch:
    max |loop - A_d| (0 when the model is the one the design was made on). note: why the check
    could not be made (unchecked) or "".
    """

    label: str
    rows: tuple[str, ...]
    state_names: tuple[str, ...]
    zero_dynamics: ZeroDynamics | None
    closed_loop: tuple[Mode, ...]
    design_mismatch: float
    note: str = ""

    @property
    def checked(self) -> bool:
        return self.zero_dynamics is not None

    @property
    def stability(self) -> Stability | None:
        """The verdict: the worst closed-loop mode (None: unchecked)."""
        return worst([m.stability for m in self.closed_loop]) if self.checked else None

    @property
    def closed_loop_radius(self) -> float:
        """max |eig| of the loop the design makes here (nan: unchecked)."""
        return max((abs(m.eigenvalue) for m in self.closed_loop), default=float("nan"))

    @property
    def offending(self) -> tuple[Mode, ...]:
        """Closed-loop modes outside the unit circle, least stable first."""
        return tuple(m for m in self.closed_loop if m.stability == "unstable")

    def summary(self) -> str:
        rows = ", ".join(self.rows)
        if not self.checked:
            return f"[{self.label}] rows ({rows}): internal dynamics not checked: {self.note}"
        assert self.zero_dynamics is not None
        zd = self.zero_dynamics
        lines = [
            f"[{self.label}] inverted rows ({rows}); internal states "
            f"({', '.join(n for n in self.state_names if n not in self.rows)})",
            f"  zero dynamics (eq. 4.29, rows held): {zd.describe()}",
            f"  closed loop on this model: {self.stability}, max |eig| "
            f"{self.closed_loop_radius:.6g}, max |loop - A_d| {self.design_mismatch:.3g}",
        ]
        if self.offending:
            lines.append("  unstable: " + describe_modes(self.offending))
        elif zd.stability == "unstable":
            lines.append(
                "  the zero dynamics are unstable (a non-minimum-phase choice of rows) but the "
                "design's desired rows feed back the internal states and stabilise them"
            )
        return "\n".join(lines)


@dataclass(frozen=True, eq=False)
class DesignCheck:
    """The check over one or more operating points (what a controller keeps)."""

    reports: tuple[InternalDynamicsReport, ...]

    @property
    def checked(self) -> bool:
        return any(r.checked for r in self.reports)

    @property
    def stability(self) -> Stability | None:
        """Worst closed-loop verdict over the checked points (None: none checked)."""
        verdicts = [r.stability for r in self.reports if r.stability is not None]
        return worst(verdicts) if verdicts else None

    @property
    def worst(self) -> InternalDynamicsReport:
        """The point with the largest closed-loop |eig| (the first if none was checked)."""
        checked = [r for r in self.reports if r.checked]
        if not checked:
            return self.reports[0]
        return max(checked, key=lambda r: r.closed_loop_radius)

    @property
    def worst_zero_dynamics(self) -> InternalDynamicsReport:
        """The point with the least stable zero dynamics."""
        checked = [r for r in self.reports if r.zero_dynamics is not None]
        if not checked:
            return self.reports[0]
        return max(checked, key=lambda r: r.zero_dynamics.radius)  # type: ignore[union-attr]

    def summary(self) -> str:
        head = f"internal dynamics: {self.stability or 'not checked'}"
        if len(self.reports) > 1 and self.checked:
            head += (
                f" over {len(self.reports)} models; worst closed loop at "
                f"[{self.worst.label}], least stable zero dynamics at "
                f"[{self.worst_zero_dynamics.label}]"
            )
        return "\n".join([head, *(r.summary() for r in self.reports)])


def _names(state_names, n: int) -> tuple[str, ...]:
    names = tuple(f"x{i + 1}" for i in range(n)) if state_names is None else tuple(state_names)
    if len(names) != n:
        raise InvalidInputError(f"state_names: {len(names)} given, {n} expected")
    return names


def check_design(
    point: OperatingPoint,
    rows: Sequence[int],
    A_d,
    *,
    state_names: Sequence[str] | None = None,
    tol: float = MARGINAL_TOL,
) -> InternalDynamicsReport:
    """Zero dynamics of ``rows`` and the design's loop at one operating point (see module)."""
    n = point.G.shape[0]
    names = _names(state_names, n)
    a_d = finite_array(A_d, "A_d", (n, n))
    c = selector(rows, n)
    zd = zero_dynamics(point.G, point.H, c, time="discrete", state_names=names, tol=tol)
    loop = closed_loop_matrix(point.G, point.H, c, a_d)
    return InternalDynamicsReport(
        label=point.label,
        rows=tuple(names[int(r)] for r in rows),
        state_names=names,
        zero_dynamics=zd,
        closed_loop=modes_of(loop, "discrete", names, tol=tol),
        design_mismatch=float(np.max(np.abs(loop - a_d))),
    )


def unchecked(
    label: str, rows: Sequence[int], state_names: Sequence[str], note: str
) -> InternalDynamicsReport:
    """The report of a design that could not be checked, saying why."""
    names = tuple(state_names)
    return InternalDynamicsReport(
        label, tuple(names[int(r)] for r in rows), names, None, (), float("nan"), note
    )


def check_operating_points(
    points: Sequence[OperatingPoint],
    rows: Sequence[int],
    A_d,
    *,
    state_names: Sequence[str] | None = None,
    tol: float = MARGINAL_TOL,
) -> DesignCheck:
    """:func:`check_design` at every point; ``DesignCheck.worst`` names the worst."""
    if not points:
        raise InvalidInputError("points: give at least one OperatingPoint")
    return DesignCheck(
        tuple(check_design(p, rows, A_d, state_names=state_names, tol=tol) for p in points)
    )


def require_stable(check: DesignCheck, *, what: str, allow_unstable: bool) -> DesignCheck:
    """Raise DesignError (reason "unstable_internal_dynamics") when a checked point's loop is
    unstable, naming the modes and the zero dynamics, unless ``allow_unstable``."""
    if allow_unstable or check.stability != "unstable":
        return check
    bad = check.worst
    zd = bad.zero_dynamics
    assert zd is not None
    modes = "; ".join(m.describe() for m in bad.offending)
    cause = (
        f"the zero dynamics of rows ({', '.join(bad.rows)}) are unstable: "
        + "; ".join(m.describe() for m in zd.offending if m.stability == "unstable")
        if zd.stability == "unstable"
        else f"the zero dynamics of rows ({', '.join(bad.rows)}) are {zd.stability}"
    )
    raise DesignError(
        f"{what}: unstable internal dynamics at [{bad.label}]: the inverted rows "
        f"({', '.join(bad.rows)}) would follow the design while the loop on the model diverges "
        f"(mode {modes}); {cause}. Invert other rows, or make the desired rows feed back the "
        "internal states (e.g. lqr on the whole model, so that A_d = G - H K), or pass "
        "allow_unstable_internal_dynamics=True to accept it (docs/thesis.md §4.4).",
        reason="unstable_internal_dynamics",
    )
