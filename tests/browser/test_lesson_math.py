"""Typeset math in a real browser: the lesson pane and the readouts render MathML, no raw TeX."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

pytestmark = pytest.mark.browser

# Every <math> on the page, and the page's visible text (MathML's own text excluded).
MATH_JS = """() => {
  const maths = [...document.querySelectorAll('math')];
  const clone = document.body.cloneNode(true);
  clone.querySelectorAll('math').forEach(m => m.remove());
  return {
    n: maths.length,
    ns: [...new Set(maths.map(m => m.namespaceURI))],
    zeroSized: maths.filter(m => {
      const r = m.getBoundingClientRect();
      return m.checkVisibility() && (r.width < 1 || r.height < 1);
    }).length,
    text: clone.innerText,
  };
}"""


def test_lesson_pane_and_readouts_show_mathml_not_tex(
    ready_page: Callable[..., tuple[Any, Any]],
) -> None:
    """The PD-zero lesson's first step and the readouts are MathML with size; no $ or \\ left."""
    from robolab.app import Studio

    studio = Studio(host="127.0.0.1", port=0, lesson="pd-zero")
    try:
        page, session = ready_page(studio)
        assert session.pane("lesson").step == 0
        page.wait_for_function(
            "() => document.querySelectorAll('math').length >= 10", timeout=120_000
        )
        got = page.evaluate(MATH_JS)
        assert got["ns"] == ["http://www.w3.org/1998/Math/MathML"]
        assert got["zeroSized"] == 0
        text = got["text"]
        assert "PD control" in text  # the lesson's intro is on the page
        assert "$" not in text and "\\omega" not in text and "\\zeta" not in text
        assert "ζ_d (176.15" not in text  # the spec readout is typeset, not ASCII
    finally:
        studio.stop()
