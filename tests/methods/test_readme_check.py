"""The output of the thesis 4.4 check pasted in the README's "Your own plant" is what the
code prints: the pendulum snippet's report and the refusal of the non-minimum-phase example."""

from __future__ import annotations

import re

import numpy as np
import pytest

from tests.support.common import README
from tests.test_readme import run, section_snippets
from uautopilot.errors import DesignError
from uautopilot.methods.design import companion
from uautopilot.methods.internal_dynamics import OperatingPoint
from uautopilot.methods.ustatespace import UStateSpaceController, UStateSpaceModel


def _text_blocks() -> list[str]:
    text = README.read_text(encoding="utf-8")
    start = text.index("## Your own plant")
    end = text.index("\n## ", start + 1)
    return re.findall(r"^```text\n(.*?)^```", text[start:end], flags=re.MULTILINE | re.DOTALL)


def test_pendulum_snippet_prints_the_pasted_check(capsys):
    run(section_snippets()[0])
    printed = capsys.readouterr().out
    pasted = _text_blocks()[0]
    # the rounding-level error of the first line may differ between machines; the rest not
    error = re.compile(r"error \d\.\de-1\d$", flags=re.MULTILINE)
    assert error.search(pasted) and error.search(printed)
    assert error.sub("error", printed) == error.sub("error", pasted)
    assert "internal dynamics: stable" in pasted and "in theta 1.00" in pasted


def test_pasted_refusal_is_the_real_message():
    G = np.array([[1.5, 1.0], [0.2, 0.5]])
    H = np.array([[0.0], [1.0]])
    model = UStateSpaceModel(2, 1, (1,), lambda x: G[1:2] @ x, lambda x: H[1:2])
    with pytest.raises(DesignError) as info:
        UStateSpaceController(
            model,
            companion([1.0, -0.2, 0.3], dt=1.0),
            form="thesis",
            operating_points=[OperatingPoint("linear plant", G, H)],
        )
    pasted = " ".join(_text_blocks()[1].split())
    assert pasted == f"DesignError: {info.value}"
