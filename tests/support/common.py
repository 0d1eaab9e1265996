"""What many tests share: the repository's paths and the homes they fly from.

Import these (``from tests.support.common import HOME, MISSIONS``); fixtures live in the
``conftest.py`` files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from uautopilot.mission.model import HomePosition

REPO = Path(__file__).resolve().parents[2]
MISSIONS = REPO / "missions"
README = REPO / "README.md"

#: PX4 SITL's default home (Zurich): where the quadrotor tests take off.
HOME = HomePosition(47.397742, 8.545594, 488.0)
#: Edwards AFB: the F-16 tests' home (its start is 10,000 ft above it).
EDWARDS = HomePosition(34.9054, -117.8839, 702.0)


def home_arg(home: HomePosition) -> str:
    """``home`` as the value of ``uautopilot sim`` / ``run``'s ``--home=LAT,LON,ALT`` (pass it
    with ``=``: a negative latitude would be taken for an option)."""
    return f"{home.lat_deg!r},{home.lon_deg!r},{home.alt_amsl_m!r}"


HOME_ARG = home_arg(HOME)


def same_trajectory(local, sitl) -> np.ndarray:
    """The SITL positions equal the in-process ones (to 1e-6 m), both aligned on the first step
    with the motors running (SITL idles before the ground station arms); the SITL states."""
    k0 = int(np.argmax(local.commands.any(axis=1)))
    j0 = int(np.argmax(sitl.sim_record["commands"].any(axis=1)))
    n = len(local.states) - k0
    sim_states = sitl.sim_record["states"][j0 + 1 : j0 + 1 + n]
    assert len(sim_states) == n, "the SITL flight ended at another step than the in-process one"
    np.testing.assert_allclose(sim_states[:, :3], local.states[k0:, :3], rtol=0, atol=1e-6)
    return sim_states
