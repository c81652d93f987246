"""Every screen in the room (issue 15): the studio at 1366x768, 1024x768, 390x844 and in
presentation mode, checked from the DOM and from pixels, with a visual baseline each.

What each case checks once the View pane has laid the page out for the window:

- 1366x768: the spec slider, the root locus and the step response's plot are all inside the
  window (no scrolling), the locus's branches and the step response's curve are drawn there
  (pixels of their colours), the 3D robot covers pixels;
- 1024x768 (planar_2r, Cartesian control): the 3D canvas keeps at least a third of the width
  and shows the robot; the tracking-error chart's labels (the issue's clipped "-0.005") fit;
- 390x844: one column, controls above the plots above the 3D view, nothing wider than the
  phone, the robot drawn once scrolled to;
- 800x900: one column (controls above the Design panel) left of the 3D view;
- presentation mode (``?present=1``): larger axis type and thicker lines in the page.

And on every chart shown, no tick label is clipped: each uPlot label's text box (measured
with the chart's own font in the page) and each plotly tick label and axis title lie inside
their chart.
"""

from __future__ import annotations

import io
import time
from typing import Any

import numpy as np
import pytest
from PIL import Image
from test_visual import check_against_baseline

from robolab.app import plots
from robolab.app.layout import REGION_CHROME as REGION
from robolab.app.layout import Layout
from robolab.tools import browser as br

# The y and x labels of every visible uPlot chart and every plotly tick label / axis title,
# as boxes [CSS px] with the box of their chart.
_LABELS_JS = """() => {
  const out = [];
  const probe = document.createElement('canvas').getContext('2d');
  for (const u of Object.values((window.__viserTestpoints || {}).uplots || {})) {
    const c = u.chart;
    if (!c.root.isConnected || c.root.offsetParent === null) continue;
    const title = (c.root.querySelector('.u-title') || {}).textContent || '?';
    const canvas = c.ctx.canvas;
    const cr = canvas.getBoundingClientRect();
    const ratio = canvas.width / c.width;
    const plotLeft = c.bbox.left / ratio, plotTop = c.bbox.top / ratio;
    const plotBottom = plotTop + c.bbox.height / ratio;
    c.axes.forEach((ax, i) => {
      if (!ax.show || !ax._values) return;
      probe.font = ax.font[0];
      const size = ax.font[1];
      const tick = ax.ticks && ax.ticks.show !== false ? ax.ticks.size : 0;
      const scale = ax.scale;
      ax._values.forEach((text, k) => {
        const v = ax._splits[k];
        if (text == null || text === '' || v == null) return;
        const w = probe.measureText(String(text)).width;
        let box;
        if (ax.side === 3) {
          const right = plotLeft - tick - ax.gap;
          const y = plotTop + c.valToPos(v, scale);
          box = [right - w, y - size / 2, right, y + size / 2];
        } else if (ax.side === 2) {
          const x = plotLeft + c.valToPos(v, scale);
          const top = plotBottom + tick + ax.gap;
          box = [x - w / 2, top, x + w / 2, top + size];
        } else return;
        out.push({chart: title, kind: 'uplot', axis: i, text: String(text),
                  box: [cr.x + box[0], cr.y + box[1], cr.x + box[2], cr.y + box[3]],
                  frame: [cr.x, cr.y, cr.x + cr.width, cr.y + cr.height]});
      });
    });
  }
  for (const el of document.querySelectorAll('.js-plotly-plot')) {
    const svg = el.querySelector('svg.main-svg');
    if (!svg || el.offsetParent === null) continue;
    const f = svg.getBoundingClientRect();
    const sel = '.xtick text, .ytick text, .g-xtitle text, .g-ytitle text';
    for (const t of el.querySelectorAll(sel)) {
      const r = t.getBoundingClientRect();
      if (r.width === 0) continue;
      out.push({chart: 'root locus', kind: 'plotly', axis: t.closest('.xtick, .g-xtitle') ? 0 : 1,
                text: t.textContent, box: [r.left, r.top, r.right, r.bottom],
                frame: [f.left, f.top, f.right, f.bottom]});
    }
  }
  return out;
}"""

# Boxes [CSS px] of what the rules are about.
_BOXES_JS = """() => {
  const box = (el) => { if (!el) return null; const r = el.getBoundingClientRect();
    return [r.left, r.top, r.right, r.bottom]; };
  const charts = {};
  for (const u of Object.values((window.__viserTestpoints || {}).uplots || {})) {
    const c = u.chart;
    if (!c.root.isConnected || c.root.offsetParent === null) continue;
    const title = (c.root.querySelector('.u-title') || {}).textContent || '?';
    charts[title] = {canvas: box(c.ctx.canvas), root: box(c.root), height: c.height,
                     width: c.series.map(s => s.width), font: c.axes[1].font[1]};
  }
  const plot = document.querySelector('.js-plotly-plot');
  const label = [...document.querySelectorAll('label')].find(
    e => /^Overshoot M_p/.test((e.textContent || '').trim()));
  // The slider's row: its label and the control beside it.
  const row = label ? label.closest('p').parentElement.parentElement : null;
  const specs = [...document.querySelectorAll('body *')].find(e => [...e.childNodes].some(
    n => n.nodeType === 3 && n.textContent.trim() === 'Specs'));
  const c = window.__viserMutable && window.__viserMutable.canvas;
  return {charts, locus: box(plot && plot.querySelector('svg.main-svg')),
          locusPlot: box(plot && plot.querySelector('.nsewdrag')),
          overshoot: box(row), specs: box(specs), canvas: box(c),
          scrollWidth: document.documentElement.scrollWidth,
          widest: Math.max(...[...document.querySelectorAll('body *')].map(
            e => e.getBoundingClientRect().right))};
}"""


def _inside(inner: list[float], outer: list[float], tol: float = 0.5) -> bool:
    return (
        inner[0] >= outer[0] - tol
        and inner[1] >= outer[1] - tol
        and inner[2] <= outer[2] + tol
        and inner[3] <= outer[3] + tol
    )


@pytest.fixture
def pages() -> Any:
    """Pages opened by a test, closed after it (their contexts)."""
    opened: list[Any] = []
    yield opened
    for page in opened:
        page.context.close()


def _open(
    opened: list[Any],
    chromium: Any,
    studio: Any,
    size: tuple[int, int],
    mode: str,
    *,
    query: str = "",
    settings: dict[str, Any] | None = None,
    present: bool = False,
    timeout_s: float = 180.0,
) -> tuple[Any, Any, Layout]:
    """A page at ``size`` whose View pane has applied a ``mode`` layout (and ``settings``),
    drawn (the phone's 3D view scrolled to first: viser renders only a visible canvas)."""
    before = set(studio.sessions)
    page = br.new_page(chromium, size)
    opened.append(page)
    page.goto(studio.url + query, timeout=timeout_s * 1000)
    session = studio.wait_new_session(before, timeout=timeout_s)
    assert session is not None, f"the page opened no studio session within {timeout_s:g} s"
    if settings:
        session.apply(settings)
    view = session.pane("view")
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        lay = view.layout
        if lay is not None and lay.mode == mode and lay.font_scale == (1.25 if present else 1.0):
            break
        time.sleep(0.05)  # polling a condition set by another thread, not a fixed wait
    else:
        pytest.fail(f"the View pane laid out no {mode!r} page: {view.layout}, {view.viewport}")
    assert session.wait_settled(timeout_s)
    # The page shows the layout: every visible time chart has the layout's canvas height.
    page.wait_for_function(
        """(h) => { const ups = Object.values((window.__viserTestpoints || {}).uplots || {})
          .filter(u => u.chart.root.isConnected && u.chart.root.offsetParent !== null
                  && (u.chart.root.querySelector('.u-title') || {}).textContent
                     !== 'Tracking error e(t)');
          return ups.length > 0 && ups.every(u => Math.abs(u.chart.height - h) < 1); }""",
        arg=lay.chart_height,
        polling=100,
        timeout=timeout_s * 1000,
    )
    if mode == "phone":
        page.evaluate("() => window.__viserMutable.canvas.scrollIntoView()")
    br.wait_until_ready(page, timeout_s=timeout_s, min_frame=session.frames)
    return page, session, lay


def _scroll_top(page: Any) -> None:
    page.evaluate(
        """() => { let e = window.__viserMutable.canvas;
          while (e && getComputedStyle(e).overflowY !== 'auto') e = e.parentElement;
          if (e) e.scrollTop = 0; }"""
    )
    # The 3D view is below the fold now (viser stops rendering it): wait for a painted frame.
    page.evaluate("() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")


def _colour_pixels(page: Any, box: list[float], colour: str, tol: int = 40) -> int:
    """Pixels of ``colour`` (within ``tol`` per channel) in ``box`` of the page."""
    clip = {"x": box[0], "y": box[1], "width": box[2] - box[0], "height": box[3] - box[1]}
    img = np.asarray(Image.open(io.BytesIO(br.capture(page, clip))).convert("RGB"), dtype=int)
    h = colour.lstrip("#")
    rgb = np.array([int(h[i : i + 2], 16) for i in (0, 2, 4)])
    return int((np.abs(img - rgb).max(axis=2) <= tol).sum())


def _assert_labels_fit(page: Any, charts: set[str]) -> list[dict[str, Any]]:
    labels = page.evaluate(_LABELS_JS)
    seen = {lab["chart"] for lab in labels}
    assert charts <= seen, f"no tick labels read from {charts - seen}"
    clipped = [lab for lab in labels if not _inside(lab["box"], lab["frame"])]
    assert clipped == [], f"tick labels outside their chart: {clipped[:6]}"
    return labels


@pytest.mark.browser
def test_1366x768_shows_slider_locus_and_step_together(
    chromium: Any, make_studio: Any, failure_dir: Any, pages: list[Any]
) -> None:
    """At 1366x768 the overshoot slider, the locus and the step plot are on one screen."""
    page, session, lay = _open(pages, chromium, make_studio(None), (1366, 768), "side")
    b = page.evaluate(_BOXES_JS)
    screen = [0, 0, 1366, 768]
    step = b["charts"]["Step response"]
    print(f"\n1366x768: layout {lay}; locus {b['locus']}, step canvas {step['canvas']}")
    assert _inside(b["overshoot"], screen)
    assert _inside(b["locus"], screen)
    assert _inside(step["canvas"], screen)
    assert b["canvas"][2] - b["canvas"][0] >= 1366 / 3
    assert _colour_pixels(page, b["locusPlot"], plots.NORMAL_PALETTE.response) > 200
    assert _colour_pixels(page, step["canvas"], plots.NORMAL_PALETTE.response) > 200
    robot, _total = br.robot_pixels(page)
    assert robot > 500
    labels = _assert_labels_fit(page, {"Step response", "root locus"})
    assert any(lab["text"].startswith("\u2212") for lab in labels if lab["kind"] == "plotly")
    check_against_baseline(failure_dir, page, "screen_1366x768")
    assert session.internal_errors == []


@pytest.mark.browser
def test_1024x768_keeps_a_third_for_the_arm_and_its_error_labels_fit(
    chromium: Any, make_studio: Any, failure_dir: Any, pages: list[Any]
) -> None:
    """At 1024x768 the 3D arm keeps a third of the width; the Cartesian error chart's
    negative labels (the issue's '-0.005') are not clipped."""
    page, session, lay = _open(
        pages,
        chromium,
        make_studio("planar_2r"),
        (1024, 768),
        "side",
        settings={"arm_controller": "cartesian"},
    )
    b = page.evaluate(_BOXES_JS)
    width = b["canvas"][2] - b["canvas"][0]
    print(f"\n1024x768: layout {lay}; 3D canvas {width:.0f} px wide")
    assert width >= 1024 / 3
    robot, _total = br.robot_pixels(page)
    assert robot > 300
    labels = _assert_labels_fit(page, {"Tracking error e(t)", "Step response", "root locus"})
    arm = [lab["text"] for lab in labels if lab["chart"] == "Tracking error e(t)" and lab["axis"]]
    assert any(t.startswith("-") for t in arm), arm
    check_against_baseline(failure_dir, page, "screen_1024x768_planar_2r")
    assert session.internal_errors == []


@pytest.mark.browser
def test_a_phone_gets_one_readable_column(
    chromium: Any, make_studio: Any, failure_dir: Any, pages: list[Any]
) -> None:
    """At 390x844 controls, plots and the 3D view stack in one column, none wider than it."""
    page, session, lay = _open(pages, chromium, make_studio(None), (390, 844), "phone")
    robot, _total = br.robot_pixels(page)  # the 3D view is scrolled to
    assert robot > 300
    _scroll_top(page)
    b = page.evaluate(_BOXES_JS)
    step = b["charts"]["Step response"]
    print(f"\n390x844: layout {lay}; specs {b['specs']}, locus {b['locus']}, canvas {b['canvas']}")
    assert b["specs"][1] < b["locus"][1] < step["canvas"][1] < b["canvas"][1]
    assert b["widest"] <= 390.5 and b["scrollWidth"] <= 390
    for name in ("locus", "canvas"):
        assert b[name][0] >= -0.5 and b[name][2] <= 390.5, name
    assert b["canvas"][3] - b["canvas"][1] == pytest.approx(lay.canvas_height, abs=2)
    _assert_labels_fit(page, {"Step response", "root locus"})
    check_against_baseline(failure_dir, page, "screen_390x844")
    assert session.internal_errors == []


@pytest.mark.browser
def test_a_narrow_window_gets_one_column_beside_the_3d_view(
    chromium: Any, make_studio: Any, pages: list[Any]
) -> None:
    """At 800x900 (a window too narrow for two panels beside a third of 3D) the controls
    and the Design panel share one column on the left, the 3D view keeps the rest."""
    page, session, lay = _open(pages, chromium, make_studio(None), (800, 900), "column")
    robot, _total = br.robot_pixels(page)
    assert robot > 300
    b = page.evaluate(_BOXES_JS)
    step = b["charts"]["Step response"]
    print(f"\n800x900: layout {lay}; specs {b['specs']}, locus {b['locus']}, canvas {b['canvas']}")
    assert b["scrollWidth"] <= 800
    # one column: the spec controls above the plots, both left of the 3D view
    assert b["specs"][1] < b["locus"][1] < step["canvas"][1]
    column_right = max(b["specs"][2], b["locus"][2], step["canvas"][2])
    assert column_right <= lay.left_width + REGION + 0.5
    assert b["canvas"][0] >= column_right - 0.5
    assert b["canvas"][2] - b["canvas"][0] == pytest.approx(lay.canvas_width, abs=2)
    _assert_labels_fit(page, {"Step response", "root locus"})
    assert session.internal_errors == []


@pytest.mark.browser
def test_presentation_mode_from_the_url_flag(
    chromium: Any, make_studio: Any, failure_dir: Any, pages: list[Any]
) -> None:
    """``?present=1`` ticks presentation mode: larger axis type, thicker lines, same rules."""
    page, session, _lay = _open(
        pages, chromium, make_studio(None), (1366, 768), "side", query="?present=1", present=True
    )
    assert session.values()["present"] is True
    b = page.evaluate(_BOXES_JS)
    step = b["charts"]["Step response"]
    assert step["font"] == plots.PRESENT.font_px
    assert step["width"][2] == plots.PRESENT.line
    assert _inside(b["locus"], [0, 0, 1366, 768]) and _inside(step["canvas"], [0, 0, 1366, 768])
    assert _colour_pixels(page, step["canvas"], plots.PRESENT_PALETTE.response) > 400
    _assert_labels_fit(page, {"Step response", "root locus"})
    check_against_baseline(failure_dir, page, "screen_1366x768_present")
    assert session.internal_errors == []
