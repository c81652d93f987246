"""Every uPlot chart's x axis spans its own data, also when the page is slow (a busy machine).

Found by CI's visual test: with the second core busy, the step response's x axis stayed at the
placeholder's [0, 1] while its data ran to 1.112 s, when the chart's first data came in the
same batch of messages as its new axes (viser's client made the chart again from the data it
held before; see :func:`robolab.app.send.rebuild_uplot`).
"""

from __future__ import annotations

from typing import Any

import pytest

from robolab.tools import browser as br

CHARTS_JS = """() => Object.values(window.__viserTestpoints?.uplots ?? {}).map((tp) => {
  const c = tp.chart, x = c.data[0];
  const title = c.root.querySelector(".u-title");
  return {title: title ? title.textContent : "", n: x.length, first: x[0],
          last: x[x.length - 1], min: c.scales.x.min, max: c.scales.x.max};
})"""
"""Every chart in the page: its title, x data (sample count, first, last) and x scale."""

SPANS_JS = """() => {
  const charts = Object.values(window.__viserTestpoints?.uplots ?? {});
  return charts.length > 0 && charts.every((tp) => {
    const c = tp.chart, x = c.data[0], n = x.length;
    const tol = 1e-6 * Math.max(1, Math.abs(x[n - 1]));
    return n > 2 && Math.abs(c.scales.x.min - x[0]) <= tol
      && Math.abs(c.scales.x.max - x[n - 1]) <= tol;
  });
}"""
"""Whether every chart holds computed data (more than the two placeholder samples) and its
x scale is that data's range."""


def _assert_spans(page: Any, when: str) -> None:
    try:
        # A condition, not a sleep: the client sets a chart's scale a moment after its data.
        page.wait_for_function(SPANS_JS, timeout=20_000)
    except Exception as exc:  # Playwright's TimeoutError: show what the charts hold
        raise AssertionError(
            f"{when}: a chart's x axis is not its data's range: {page.evaluate(CHARTS_JS)}"
        ) from exc


@pytest.mark.browser
def test_each_charts_x_axis_spans_its_data_on_a_busy_machine(
    busy_core: None, make_studio: Any, ready_page: Any
) -> None:
    """With a core busy, every chart's x range is its data's, over page loads and edits."""
    for load in range(3):
        # A studio per load: each is a first visit (the race is at a chart's first data).
        page, session = ready_page(make_studio("planar_2r"), settings={"controller": "PID"})
        _assert_spans(page, f"page load {load + 1}")
        for overshoot in (12.0, 2.0):
            session.apply({"overshoot_pct": overshoot})
            assert session.wait_settled(60), "the session did not compute in time"
            br.wait_until_ready(page, timeout_s=60, min_frame=session.frames)
            _assert_spans(page, f"page load {load + 1}, overshoot {overshoot:g} %")
