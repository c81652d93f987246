"""The handout page: each step's title, text (MathML) and hint beside its picture, offline."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from robolab.lessons import load_lesson
from robolab.lessons.handout import handout_html

TEXT = """+++
id = "demo"
title = "Demo <1>"
order = 1
summary = "Math & pictures."
equations = ["176.30"]
+++
The zero sits at $-K_p/K_D$.

## First *step*
Read $\\zeta_d$.

$$
\\frac{a}{b}
$$

## Second
Try this.

Hint: set $K_p = 1$.
"""


def test_handout_has_each_step_beside_its_picture(tmp_path: Path):
    """Titles, bodies with MathML, hints and relative pictures, in step order."""
    p = tmp_path / "01-demo.md"
    p.write_text(TEXT, encoding="utf-8")
    page = handout_html(load_lesson(p), ["step-01.png", "step-02.png"])
    assert page.startswith('<!DOCTYPE html>\n<html lang="en">')
    assert "<title>Demo &lt;1&gt;</title>" in page and "Math &amp; pictures." in page
    assert re.findall(r"<h2>(.*?)</h2>", page) == ["Step 1: First *step*", "Step 2: Second"]
    assert re.findall(r'<img src="([^"]+)"', page) == ["step-01.png", "step-02.png"]
    assert page.count("<math ") == 4 and page.count('display="block"><mrow>') == 1
    assert '<p class="hint"><strong>Hint:</strong> set <math ' in page
    assert "$" not in page
    # offline: the only URL is MathML's namespace name, which is never fetched
    assert set(re.findall(r"https?://[^\"' )]+", page)) == {"http://www.w3.org/1998/Math/MathML"}
    assert "<link" not in page and "<script" not in page


def test_handout_needs_one_picture_per_step(tmp_path: Path):
    """A picture list of the wrong length is a ValueError."""
    p = tmp_path / "01-demo.md"
    p.write_text(TEXT, encoding="utf-8")
    with pytest.raises(ValueError) as info:
        handout_html(load_lesson(p), ["one.png"])
    assert str(info.value) == "2 steps but 1 pictures"
