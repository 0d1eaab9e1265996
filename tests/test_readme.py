"""The README's "Your own plant" snippets run as printed and do what they say."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from tests.support.common import README

SECTION = "## Your own plant"


def section_snippets() -> list[str]:
    """The ```python blocks between the section heading and the next '## ' heading."""
    text = README.read_text(encoding="utf-8")
    start = text.index(SECTION) + len(SECTION)
    following = re.search(r"^## ", text[start:], flags=re.MULTILINE)
    body = text[start : start + following.start()] if following else text[start:]
    return re.findall(r"^```python\n(.*?)^```", body, flags=re.MULTILINE | re.DOTALL)


def run(source: str) -> dict:
    namespace: dict = {"__name__": "readme_snippet"}
    exec(compile(source, str(README), "exec"), namespace)
    return namespace


def test_section_has_the_two_snippets():
    snippets = section_snippets()
    assert len(snippets) == 2
    assert "UStateSpaceController" in snippets[0] and "lqr(" in snippets[0]
    assert "solve_input" in snippets[1]


def test_pendulum_snippet_reaches_its_set_point(capsys):
    ns = run(section_snippets()[0])
    assert "error" in capsys.readouterr().out
    assert ns["error"] < 1e-6
    # it really moved: from its start x0 (hanging down) to 60 degrees
    assert np.linalg.norm(ns["x"] - ns["x0"]) > 1.0
    assert ns["x"][0] == pytest.approx(math.pi / 3, abs=1e-6)
    # at rest the inversion holds the pendulum with the static torque m g l sin(theta_ref)
    want = ns["m"] * ns["g"] * ns["l"] * math.sin(math.pi / 3)
    assert ns["ctrl"].last.u[0] == pytest.approx(want, rel=1e-6)
    # the design was a real LQR and the desired loop is stable
    assert ns["design"].method == "lqr" and ns["design"].spectral_radius < 1.0


def test_polynomial_snippet_reaches_its_set_point(capsys):
    ns = run(section_snippets()[1])
    assert "error" in capsys.readouterr().out
    assert ns["error"] < 1e-6
    assert abs(ns["y"] - ns["y0"]) > 1.0  # it really moved, from rest to the set point
    assert ns["y"] == pytest.approx(1.5, abs=1e-6)
    # at steady state x(u) = (1 - 0.6) w: the last input is that root
    u = ns["u"]
    assert 0.5 * u + 0.3 * u**2 - 0.1 * u**3 == pytest.approx(0.4 * 1.5, abs=1e-6)
    assert bool(np.all(ns["sol"].exact))
