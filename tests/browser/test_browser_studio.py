"""The studio in a real browser (Playwright + Debian Chromium): load, plots, sliders, sessions."""

from __future__ import annotations

from typing import Any

import pytest

from robolab.app.format import STATUS_ID

pytestmark = pytest.mark.browser

UPLOT_DATA_JS = """(title) => {
  const ups = Object.values((window.__viserTestpoints || {}).uplots || {});
  const u = ups.find(u => (u.chart.root.querySelector('.u-title') || {}).textContent === title);
  return u ? Array.from(u.chart.data, a => Array.from(a, x => (x === null ? null : x))) : null;
}"""

PLOTLY_TRACES_JS = """() => {
  const el = document.querySelector('.js-plotly-plot');
  return el && el.data ? el.data.map(t => ({name: t.name, n: (t.x || []).length})) : null;
}"""


def frame_no(page: Any) -> int:
    """Frames the page's session has pushed (from the readiness element)."""
    return int(page.get_attribute(f"#{STATUS_ID}", "data-frame"))


def wait_frame_after(page: Any, n: int) -> None:
    """Wait until the session pushed a frame newer than ``n``."""
    page.wait_for_function(
        "([id, n]) => Number(document.getElementById(id)?.dataset.frame) > n",
        arg=[STATUS_ID, n],
        timeout=120_000,
    )


def slider_thumb(page: Any, label: str) -> Any:
    """The thumb of the slider whose label starts with ``label``."""
    lab = page.locator("label", has_text=label).first
    uuid = lab.get_attribute("for")
    return page.locator(f'[id="{uuid}"] [role="slider"]')


def drag_slider(page: Any, label: str, dx: float) -> None:
    """Drag the slider called ``label`` by ``dx`` pixels with the mouse, as a student does."""
    thumb = slider_thumb(page, label)
    thumb.scroll_into_view_if_needed()
    box = thumb.bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, 6):
        page.mouse.move(x + dx * i / 5, y)
    page.mouse.up()


def test_page_loads_with_panels_and_plots(open_studio: Any, studio: Any, artifacts: Any) -> None:
    """The page shows the panels and non-empty plots, fetches nothing off-site, has no share."""
    requests: list[str] = []
    page = open_studio(requests=requests)
    for text in ("Motor", "Specs", "Controller", "overshoot", "2 % settling"):
        assert page.get_by_text(text, exact=False).first.is_visible(), text
    traces = page.wait_for_function(PLOTLY_TRACES_JS, timeout=120_000).json_value()
    by_name = {t["name"]: t["n"] for t in traces}
    assert by_name["locus branches"] > 10
    assert by_name["open-loop poles"] >= 2
    assert by_name["closed-loop poles (now)"] >= 2
    data = page.wait_for_function(UPLOT_DATA_JS, arg="Step response", timeout=120_000).json_value()
    assert len(data) == 9 and len(data[0]) > 50
    assert max(v for v in data[2] if v is not None) > 0.5  # the response rises towards 1
    origin = studio.url.rstrip("/")
    off_site = [
        u for u in requests if not u.startswith((origin, "ws://127.0.0.1", "data:", "blob:"))
    ]
    assert off_site == []
    assert page.locator("svg.tabler-icon-share").count() == 0
    if artifacts is not None:
        page.screenshot(path=str(artifacts / "studio.png"))
    (session,) = studio.wait_sessions(1, 120)
    assert session.internal_errors == []


def test_dragging_a_slider_in_the_page_changes_the_plot(open_studio: Any, studio: Any) -> None:
    """A mouse drag of the overshoot slider reaches the session and changes the step data."""
    page = open_studio()
    before = page.wait_for_function(UPLOT_DATA_JS, arg="Step response").json_value()
    n = frame_no(page)
    drag_slider(page, "Overshoot M", 120)
    wait_frame_after(page, n)
    (session,) = studio.wait_sessions(1, 120)
    assert session.wait_settled(120)
    pct = session.values()["overshoot_pct"]
    assert pct > 5.0
    # Series 4 is the overshoot limit 1 + M_p: the page ends on the drag's final value
    # (intermediate values of the drag may be drawn first).
    want = 1.0 + pct / 100.0
    page.wait_for_function(
        f"([w]) => Math.abs(({UPLOT_DATA_JS})('Step response')[4][0] - w) < 1e-6 * w",
        arg=[want],
        timeout=120_000,
    )
    after = page.evaluate(UPLOT_DATA_JS, "Step response")
    assert after[4][0] == pytest.approx(want, rel=1e-9)
    assert after[4] != before[4]
    assert session.internal_errors == []


def test_two_browser_contexts_are_independent(open_studio: Any, studio: Any) -> None:
    """A slider moved by one student moves nothing in another student's studio."""
    a = open_studio()
    b = open_studio()
    sa, sb = studio.wait_sessions(2, 120)
    assert sa is not sb
    b_before = b.evaluate(UPLOT_DATA_JS, "Step response")
    b_thumb = slider_thumb(b, "Overshoot M").get_attribute("aria-valuenow")
    b_values = sb.values()
    n = frame_no(a)
    drag_slider(a, "Overshoot M", 150)
    wait_frame_after(a, n)
    for s in (sa, sb):
        assert s.wait_settled(120)
    moved = [s for s in (sa, sb) if s.values()["overshoot_pct"] != b_values["overshoot_pct"]]
    assert len(moved) == 1
    assert slider_thumb(b, "Overshoot M").get_attribute("aria-valuenow") == b_thumb
    assert b.evaluate(UPLOT_DATA_JS, "Step response") == b_before
    assert slider_thumb(a, "Overshoot M").get_attribute("aria-valuenow") != b_thumb


def test_closing_a_tab_frees_its_session(open_studio: Any, studio: Any) -> None:
    """Closing the page stops that session's worker and removes it from the studio."""
    page = open_studio()
    (session,) = studio.wait_sessions(1, 120)
    page.context.close()
    assert studio.wait_no_sessions(120)
    assert session.closed
    session.worker.close()  # already closed: returns at once
    assert not session.worker.alive
