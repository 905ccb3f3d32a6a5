"""docs/tools.md's result reference is the one the models generate (`python -m faea.contract.reference`)."""

from __future__ import annotations

from pathlib import Path

from faea.contract.reference import BEGIN, END, reference

DOC = Path(__file__).parents[2] / "docs" / "tools.md"


def test_the_documented_results_are_the_models():
    text = DOC.read_text()
    assert BEGIN in text and END in text, "docs/tools.md holds the generated reference between its markers"
    documented = text.split(BEGIN, 1)[1].split(END, 1)[0].strip()
    assert documented == reference().strip(), "regenerate it: python -m faea.contract.reference"
