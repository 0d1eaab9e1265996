"""Errors raised by the control core. Each message names what was wrong and what to do."""


class UAutopilotError(Exception):
    """Base class of every error the control core raises on purpose."""


class InvalidInputError(UAutopilotError, ValueError):
    """An argument has the wrong shape, or holds NaN or Inf, or is out of its allowed range."""


class InversionError(UAutopilotError, ArithmeticError):
    """The U-model equation cannot be solved for the input at this state.

    Raised, for example, when lambda1 is zero (thesis ch. 4 case II at x1 = +/- pi/4) or the
    lambda1 matrix of a MIMO plant is singular. ``reason`` is a short machine-readable tag.
    """

    def __init__(self, message: str, reason: str):
        super().__init__(message)
        self.reason = reason


class DesignError(UAutopilotError, ValueError):
    """A linear design step (Diophantine, LQR, pole placement) has no valid solution.

    ``reason`` is a short machine-readable tag, as for InversionError: "not_stabilisable",
    "not_detectable", "uncontrollable", "placement_failed", "no_dc_gain" (design.py);
    "degree", "not_monic", "unstable_a_c", "unstable_r", "poles_not_conjugate", "r_missing"
    (pole_placement.py). It defaults to the generic "design" for callers that give none.
    """

    def __init__(self, message: str, reason: str = "design"):
        super().__init__(message)
        self.reason = reason
