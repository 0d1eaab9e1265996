"""Thesis ch. 3 robust stability margin of the U-model pole placement loop (section 3.3.2,
cases I and II around eqs. (3.34)-(3.39)), in two modes.

The design (thesis eqs. (3.24)-(3.28)): A_c = q^2 - 1.3205 q + 0.4966, R = q^2 - 0.9 q + 0.009
and, from the Diophantine equation R + S = A_c (eq. (3.27)), S = -0.4205 q + 0.4876; it is the
one design of the ch. 3 case study, ``hammerstein.thesis_design()`` (solved by
``pole_placement.diophantine``). The plant is the Hammerstein model (3.29),
y(t) = a y(t-1) + x(t-1) + 0.1 x(t-2) with a = 0.5 in the U-model (3.30).

Thesis-reproduction mode (``thesis_alpha_margin``)
    The thesis fits a second-order "closed loop" q^2 + alpha1 q + alpha2 (eqs. (3.35), (3.38))
    to simulations, boxes alpha1 and alpha2 independently (eqs. (3.36), (3.39): a box of two
    parameters, so 4 vertices), and applies the continuous-time test A'P + PA < 0 of eq. (3.7)
    (written for x' = A x, eq. (3.6)) to the companion matrix. This reproduces the printed
    numbers (case II 0.4139; case I 1.1164, printed 1.1239, docs/thesis.md §3.4) but it is not a
    stability test of the loop:

    * the loop is discrete-time (the controller (3.28) and A_c (3.24) are in the shift operator
      q), so stability means roots inside the unit circle, tested by A'PA - P < 0; A'P + PA < 0
      tests the left half plane, which is neither necessary nor sufficient. The design's own
      A_c (roots 0.660 +/- 0.246j, stable) fails the continuous test (alpha1 = -1.3205 < 0),
      while the case II box (3.39), declared stable up to theta = 0.4139, holds
      q^2 + 0.0752 q + 1.9010, whose roots have modulus sqrt(1.9010) > 1 (unstable), and the
      case I box (3.36) holds q^2 + 1.7580 q + 1.4700 (modulus 1.21, unstable);
    * alpha1 and alpha2 do not vary independently: both move with the single physical
      parameter a, so the box over-approximates the family; and the mismatched loop is of
      third order, not second;
    * the alpha ranges come from a least squares fit that cannot be reproduced (docs/thesis.md §8).

Sound mode (``sound_margin``, the recommended default)
    Derive the exact closed loop under plant mismatch delta = a - 0.5 and apply the
    discrete-time test. The controller inverts the U-model, so it makes
    0.5 y(t-1) + x(t-1) + 0.1 x(t-2) = U(t); the true plant then gives
    y(t) = U(t) + delta y(t-1), i.e. U = (1 - delta q^-1) y. With the control law
    R U = T w - S y (eq. (3.3)) the loop is [(q - delta) R + q S] y = q T w, with the
    characteristic polynomial (q - delta) R + q S, which is q A_c at delta = 0 (eq. (3.4)) and
    for the thesis design q^3 - (1.3205 + delta) q^2 + (0.4966 + 0.9 delta) q - 0.009 delta.
    It is affine in delta, so its companion matrix is an exact one-parameter polytope (two
    vertices, no over-approximation). The thesis's alpha0(t) is time varying; quadratic
    stability covers that too. The uncertainty enters with rank one, so the quadratic margin is
    the same in the physical state-space realisation (``mismatch_state_space``) as in the
    companion one (checked in the tests).
"""

from __future__ import annotations

import numpy as np

from uautopilot.errors import InvalidInputError
from uautopilot.methods.pole_placement import PolePlacementDesign
from uautopilot.methods.robust import (
    MarginResult,
    companion,
    pointwise_stability_interval,
    quadratic_stability_margin,
)
from uautopilot.thesis.cases.hammerstein import HammersteinUModel, thesis_design
from uautopilot.thesis.report import ReportRow
from uautopilot.validate import finite_array

SECTION = "ch3 robust margin"

#: the y(t-1) coefficient the U-model (3.30) assumes for the plant (3.29): 0.5
A_MODEL = HammersteinUModel().a

#: thesis eq. (3.36): case I alpha boxes (alpha1, alpha2)
CASE_I_ALPHA = ((0.6883, 1.7580), (0.4336, 1.4700))
#: thesis eq. (3.39): case II alpha boxes (alpha1, alpha2)
CASE_II_ALPHA = ((0.0752, 0.4229), (0.8926, 1.9010))
#: thesis eq. (3.34): case I, a in [0.1, 0.8]
CASE_I_A = (0.1, 0.8)
#: thesis eq. (3.37): case II, a in [0.5, 1.3]
CASE_II_A = (0.5, 1.3)

#: range searched for the pointwise stability interval of a
POINTWISE_SEARCH = (-10.0, 10.0)


def mismatch_closed_loop(r, s, delta: float) -> np.ndarray:
    """Characteristic polynomial (q - delta) R(q) + q S(q) of the loop under plant mismatch.

    ``delta`` = a - 0.5, the error of the plant's y(t-1) coefficient (eq. (3.29)) against the
    U-model (3.30). Descending powers of q; monic of degree deg R + 1.
    """
    rr = finite_array(r, "r", shape=(None,))
    ss = finite_array(s, "s", shape=(None,))
    d = float(finite_array(delta, "delta", shape=()))
    if ss.size >= rr.size:
        raise InvalidInputError(
            f"s: degree {ss.size - 1} given with deg R = {rr.size - 1}; need deg S < deg R"
        )
    loop = np.convolve(rr, [1.0, -d])  # (q - delta) R
    q_s = np.concatenate([ss, [0.0]])  # q S
    loop[loop.size - q_s.size :] += q_s
    return loop


def mismatch_family(r, s) -> tuple[np.ndarray, np.ndarray]:
    """(A0, A1) with companion((q - delta) R + q S) = A0 + delta A1 exactly.

    The polynomial is affine in delta and the companion matrix affine in the coefficients.
    """
    a0 = companion(mismatch_closed_loop(r, s, 0.0))
    a1 = companion(mismatch_closed_loop(r, s, 1.0)) - a0
    return a0, a1


def mismatch_state_space(r, s, delta: float) -> np.ndarray:
    """The loop's own state-space matrix, state [U(t), U(t-1), y(t-1)], for deg R = 2.

    From y(t) = U(t) + delta y(t-1) and the control law (3.28)
    U(t+1) = -r1 U(t) - r2 U(t-1) - s0 y(t) - s1 y(t-1) (+ T w). Unlike the companion form this
    realisation is valid for a time-varying delta(t).
    """
    rr = finite_array(r, "r", shape=(3,))
    ss = finite_array(s, "s", shape=(2,))
    d = float(finite_array(delta, "delta", shape=()))
    r1, r2 = rr[1], rr[2]
    s0, s1 = ss
    return np.array(
        [
            [-r1 - s0, -r2, -s0 * d - s1],
            [1.0, 0.0, 0.0],
            [1.0, 0.0, d],
        ]
    )


def thesis_alpha_margin(alpha1_box, alpha2_box, tol: float = 1e-5) -> MarginResult:
    """Thesis-reproduction mode: continuous test A'P + PA < 0 (eq. (3.7)) on the companion matrix
    of q^2 + alpha1 q + alpha2 over independent boxes of alpha1 and alpha2 (eqs. (3.36), (3.39)).

    Reproduces the printed numbers; not a stability test of the discrete loop (module docstring).
    """
    boxes = finite_array([alpha1_box, alpha2_box], "alpha boxes", shape=(2, 2))
    if np.any(boxes[:, 1] < boxes[:, 0]):
        raise InvalidInputError(f"alpha boxes {boxes.tolist()}: each must be (lower, upper)")
    a0 = companion([1.0, 0.0, 0.0])
    dirs = np.stack([companion([1.0, 1.0, 0.0]) - a0, companion([1.0, 0.0, 1.0]) - a0])
    centre = boxes.mean(axis=1)
    half = 0.5 * (boxes[:, 1] - boxes[:, 0])
    return quadratic_stability_margin(a0, dirs, centre, half, time="continuous", tol=tol)


def sound_margin(a_box, dsg: PolePlacementDesign | None = None, tol: float = 1e-5) -> MarginResult:
    """Sound mode: discrete test A'PA - P < 0 on the exact mismatched loop, for the plant's
    y(t-1) coefficient a in ``a_box`` (theta = 1 is the box itself). ``dsg``: the pole
    placement design, default the thesis's (``hammerstein.thesis_design()``)."""
    box = finite_array(a_box, "a_box", shape=(2,))
    if box[1] < box[0]:
        raise InvalidInputError(f"a_box {box.tolist()}: must be (lower, upper)")
    d = thesis_design() if dsg is None else dsg
    a0, a1 = mismatch_family(d.R, d.S)
    centre = 0.5 * (box[0] + box[1]) - A_MODEL
    half = 0.5 * (box[1] - box[0])
    return quadratic_stability_margin(a0, a1, [centre], [half], time="discrete", tol=tol)


def pointwise_interval(dsg: PolePlacementDesign | None = None) -> tuple[float, float]:
    """The interval of a (around the model's 0.5) on which the frozen mismatched loop is stable."""
    d = thesis_design() if dsg is None else dsg

    def loop(a: float) -> np.ndarray:
        return companion(mismatch_closed_loop(d.R, d.S, a - A_MODEL))

    lower, upper = POINTWISE_SEARCH
    return pointwise_stability_interval(loop, A_MODEL, lower, upper, time="discrete")


def report_rows() -> list[ReportRow]:
    """The ch. 3 robust-margin numbers: thesis mode (cases I, II) and sound mode."""
    case_i = thesis_alpha_margin(CASE_I_ALPHA[0], CASE_I_ALPHA[1])
    case_ii = thesis_alpha_margin(CASE_II_ALPHA[0], CASE_II_ALPHA[1])
    sound_i = sound_margin(CASE_I_A)
    sound_ii = sound_margin(CASE_II_A)
    lo, hi = pointwise_interval()
    sound = "n/a (sound mode)"
    return [
        ReportRow(
            SECTION,
            "case I margin, thesis mode (alpha box (3.36), A'P+PA<0)",
            "1.1239",
            1.1164,
            case_i.theta,
            0.011164,
            "continuous test on the companion of q^2+a1 q+a2, 4 vertices; printed 1.1239",
        ),
        ReportRow(
            SECTION,
            "case II margin, thesis mode (alpha box (3.39), A'P+PA<0)",
            "0.4139",
            0.4139,
            case_ii.theta,
            1e-3,
            "continuous test on the companion of q^2+a1 q+a2, 4 vertices",
        ),
        ReportRow(
            SECTION,
            "case I margin, sound mode (a in [0.1, 0.8], A'PA-P<0)",
            sound,
            1.5777,
            sound_i.theta,
            1e-3,
            "exact loop (q-delta)R+qS, delta=a-0.5, discrete test",
        ),
        ReportRow(
            SECTION,
            "case II margin, sound mode (a in [0.5, 1.3], A'PA-P<0)",
            sound,
            0.3768,
            sound_ii.theta,
            1e-3,
            "exact loop (q-delta)R+qS, delta=a-0.5, discrete test",
        ),
        ReportRow(
            SECTION,
            "pointwise stable a, lower end",
            sound,
            -0.9756,
            lo,
            1e-3,
            "frozen a: a root reaches z = -1",
        ),
        ReportRow(
            SECTION,
            "pointwise stable a, upper end",
            sound,
            1.0700,
            hi,
            1e-3,
            "frozen a: a complex pair reaches the unit circle",
        ),
    ]
