"""Headless Chromium for ``robolab shot`` and the browser tests: launch, readiness, screenshots.

One place for what viser-notes.md ("Headless browser and screenshots") says about driving the
studio in Debian's Chromium through Playwright:

- :func:`find_chromium` / :func:`require_chromium`: the system browser (``playwright install``
  downloads a browser build and is blocked offline), with :data:`INSTALL_HINT` when missing.
- :data:`CHROMIUM_ARGS`: WebGL through SwiftShader, no background traffic.
- :func:`new_page`: a deterministic context (viewport, device scale factor 1, light colour
  scheme, reduced motion, fixed locale and time zone) that hides the "Software WebGL rendering
  detected" toast as soon as it appears (:func:`hide_software_toast`).
- :func:`wait_until_ready`: the readiness signal, never a fixed sleep: the studio's status
  element (:data:`robolab.app.format.STATUS_ID`) says "ready", the root locus and the time
  plots hold data, every robot mesh has geometry, and the 3D canvas rendered frames after
  that.
- :func:`robot_pixels`: how many canvas pixels the robot covers (render with and without it).

Playwright (and Pillow, for :func:`robot_pixels` and :func:`compare_images`) are imported
lazily, so ``import robolab.tools.browser`` works without them.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

__all__ = [
    "CHROMIUM_ARGS",
    "DEFAULT_SIZE",
    "INSTALL_HINT",
    "SOFTWARE_TOAST_TITLE",
    "BrowserUnavailable",
    "ImageDiff",
    "Readiness",
    "canvas_box",
    "capture",
    "chromium_browser",
    "compare_images",
    "find_chromium",
    "hide_software_toast",
    "launch_chromium",
    "new_page",
    "open_studio_page",
    "plot_points",
    "require_chromium",
    "robot_pixels",
    "wait_rendered",
    "wait_until_ready",
]

CHROMIUM_ARGS: tuple[str, ...] = (
    "--no-sandbox",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)
"""Launch flags for Debian's Chromium under Playwright (viser-notes.md): WebGL through
SwiftShader, and nothing that reaches the network on its own."""

DEFAULT_SIZE: tuple[int, int] = (1280, 800)
"""Viewport (width, height) [CSS px] of ``robolab shot`` and the visual baselines."""

SOFTWARE_TOAST_TITLE = "Software WebGL rendering detected"
"""Title of viser's notification shown when WebGL runs on a software renderer."""

INSTALL_HINT = (
    "Chromium is not installed. Install Debian's package with: apt-get install chromium "
    "(as root; `playwright install` downloads its own browser and does not work offline)."
)
"""What to tell a user whose machine has no Chromium."""

ROBOT_ROOT = "/robot"
"""Scene node under which the studio draws the robot (``robolab.app.scene.RobotView``)."""

_MESH_MESSAGES = (
    "GlbMessage",
    "MeshMessage",
    "SkinnedMeshMessage",
    "BatchedMeshesMessage",
    "BatchedGlbMessage",
)
"""viser scene messages that carry geometry (a node of one of these must have a mesh)."""


class BrowserUnavailable(RuntimeError):
    """Chromium or Playwright is missing; the message says how to install it."""


def find_chromium() -> str | None:
    """Path of Debian's Chromium found on ``PATH`` (``chromium``, ``chromium-browser``), or None."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def require_chromium() -> str:
    """Like :func:`find_chromium`, but raise :class:`BrowserUnavailable` when it is missing."""
    exe = find_chromium()
    if exe is None:
        raise BrowserUnavailable(INSTALL_HINT)
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError as exc:
        raise BrowserUnavailable(
            "Playwright is not installed: pip install playwright (robolab uses Debian's "
            "Chromium; do not run `playwright install`)."
        ) from exc
    return exe


def launch_chromium(playwright: Any, *, executable: str | None = None) -> Any:
    """Launch headless Chromium with :data:`CHROMIUM_ARGS` from a started Playwright."""
    exe = executable or require_chromium()
    return playwright.chromium.launch(executable_path=exe, args=list(CHROMIUM_ARGS), headless=True)


@contextlib.contextmanager
def chromium_browser() -> Iterator[Any]:
    """Start Playwright and one headless Chromium; close both on exit."""
    exe = require_chromium()
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = launch_chromium(pw, executable=exe)
        try:
            yield browser
        finally:
            browser.close()


# Runs in every page of a context made by new_page, before the page's own scripts. Mantine
# renders notifications into a portal and may re-create the element, so an observer hides
# the software-rendering toast whenever it (re)appears; a CSS rule keyed on our own data
# attribute keeps it hidden whatever inline style Mantine's transitions set.
_TOAST_HIDER_JS = """
(() => {
  const TITLE = __TITLE__;
  const hide = () => {
    let n = 0;
    for (const t of document.querySelectorAll('.mantine-Notification-title')) {
      if ((t.textContent || '').trim() !== TITLE) continue;
      const root = t.closest('.mantine-Notification-root') || t.parentElement;
      if (root && !root.hasAttribute('data-robolab-hidden')) {
        root.setAttribute('data-robolab-hidden', 'software-webgl');
        n++;
      }
    }
    return n;
  };
  window.__robolabHideToast = hide;
  const install = () => {
    const style = document.createElement('style');
    style.textContent = '[data-robolab-hidden] { display: none !important; }';
    document.head.appendChild(style);
    new MutationObserver(hide).observe(document.body, {childList: true, subtree: true});
    hide();
  };
  if (document.body) install();
  else document.addEventListener('DOMContentLoaded', install);
})();
""".replace("__TITLE__", json.dumps(SOFTWARE_TOAST_TITLE))


def new_page(
    browser: Any,
    size: tuple[int, int] = DEFAULT_SIZE,
    *,
    scale: float = 1.0,
    hide_toast: bool = True,
) -> Any:
    """A page in a fresh browser context (one student), set up for repeatable pictures.

    Viewport ``size`` (width, height) [CSS px] at device scale factor ``scale``; light colour
    scheme, reduced motion, en-US locale, UTC. Close it with ``page.context.close()``.
    """
    ctx = browser.new_context(
        viewport={"width": int(size[0]), "height": int(size[1])},
        device_scale_factor=scale,
        color_scheme="light",
        reduced_motion="reduce",
        locale="en-US",
        timezone_id="UTC",
    )
    if hide_toast:
        ctx.add_init_script(_TOAST_HIDER_JS)
    return ctx.new_page()


def hide_software_toast(page: Any) -> int:
    """Hide the "Software WebGL rendering detected" toast now; returns how many were hidden.

    Pages from :func:`new_page` hide it automatically; this covers other pages too.
    """
    if not page.evaluate("() => typeof window.__robolabHideToast === 'function'"):
        page.evaluate(_TOAST_HIDER_JS)
    return int(page.evaluate("() => window.__robolabHideToast()"))


@dataclass(frozen=True)
class Readiness:
    """What :func:`wait_until_ready` saw when the page was ready."""

    state: str
    """The status element's ``data-state`` ("ready" or, when allowed, "error")."""
    frame: int
    """The status element's ``data-frame``: frames the session has pushed."""
    locus_points: int
    """Points in the root-locus figure's traces."""
    time_plot_points: dict[str, int]
    """Points of the first series of each time chart, by chart title."""
    robot_meshes: int
    """Robot meshes with geometry (0 when no robot was waited for)."""
    render_frame: int
    """three.js render counter of the 3D canvas when the page was ready."""
    seconds: float
    """Time spent waiting [s]."""


# Returns null until the studio is drawn, then the figures for Readiness.
_READY_JS = """
(o) => {
  const st = document.getElementById(o.statusId);
  if (!st) return null;
  const state = st.dataset.state;
  if (!o.states.includes(state)) return null;
  const frame = Number(st.dataset.frame || 0);
  if (frame < o.minFrame) return null;
  const plotsNeeded = state === 'ready';
  let locus = 0;
  if (o.locus && plotsNeeded) {
    const el = document.querySelector('.js-plotly-plot');
    if (!el || !el.data || !el._fullLayout) return null;
    for (const t of el.data) locus += (t.x || []).length;
    if (locus === 0 || !el.querySelector('.scatterlayer .trace')) return null;
  }
  const times = {};
  if (o.timePlots && plotsNeeded) {
    const ups = Object.values((window.__viserTestpoints || {}).uplots || {});
    if (ups.length === 0) return null;
    for (const u of ups) {
      // Charts the studio keeps hidden get no data until they are shown (nothing is sent
      // for them): only the visible ones must be drawn.
      if (!u.chart.root.isConnected || u.chart.root.offsetParent === null) continue;
      const d = u.chart.data;
      const n = d && d[0] ? d[0].length : 0;
      // Some series are all gaps (null) by design, e.g. the clipped-amplifier curve when no
      // saturation is simulated: the chart is drawn when any series holds numbers.
      const y = d ? d.slice(1).some(
        s => Array.from(s || []).some(v => v !== null && !Number.isNaN(v))) : false;
      if (n <= 2 || !y || !u.chart.ctx) return null;
      const title = (u.chart.root.querySelector('.u-title') || {}).textContent || '?';
      times[title] = n;
    }
  }
  let meshes = 0;
  if (o.robot) {
    if (st.dataset.robot !== '1') return null;
    const tree = window.__viserSceneTree ? window.__viserSceneTree.getState() : null;
    const m = window.__viserMutable;
    if (!tree || !m) return null;
    let geometryNodes = 0;
    for (const [name, node] of Object.entries(tree)) {
      if (name !== o.root && !name.startsWith(o.root + '/')) continue;
      const type = node && node.message ? node.message.type : '';
      if (!o.meshMessages.includes(type)) continue;
      geometryNodes++;
      const obj = m.nodeRefFromName[name];
      if (!obj) return null;
      let found = 0;
      obj.traverse(c => {
        const p = c.isMesh && c.geometry && c.geometry.attributes.position;
        if (p && p.count > 0) found++;
      });
      if (found === 0) return null;
      meshes += found;
    }
    if (geometryNodes === 0) return null;
  }
  if (o.environment) {
    // viser lights the scene with an HDR environment map that loads asynchronously and
    // then fades the canvas in over a few frames: until both are done the robot's shading
    // is not final (darker, half transparent).
    const m = window.__viserMutable;
    if (!m || !m.scene || !m.scene.environment || !m.canvas) return null;
    const op = m.canvas.style.opacity;
    if (op !== '' && Number(op) < 1) return null;
  }
  const info = (window.__viserTestpoints || {}).rendererInfo;
  const renderFrame = info && info.render ? info.render.frame : -1;
  return {state, frame, locus, times, meshes, renderFrame};
}
"""

_CANVAS_INTO_VIEW_JS = """() => {
  // Scroll the 3D canvas into view when it is off screen; remember every scroll position
  // changed (the page's and its scrolling containers') for _SCROLL_BACK_JS. True if moved.
  const c = document.querySelector('canvas');
  if (!c) return false;
  const r = c.getBoundingClientRect();
  if (r.bottom > 0 && r.top < window.innerHeight) return false;
  const saved = [];
  for (let el = c.parentElement; el; el = el.parentElement) {
    if (el.scrollHeight > el.clientHeight) saved.push([el, el.scrollTop, el.scrollLeft]);
  }
  window.__robolabScrollBack = {saved, x: window.scrollX, y: window.scrollY};
  c.scrollIntoView({block: 'center'});
  return true;
}"""

_SCROLL_BACK_JS = """() => {
  const b = window.__robolabScrollBack;
  if (!b) return;
  for (const [el, top, left] of b.saved) { el.scrollTop = top; el.scrollLeft = left; }
  window.scrollTo(b.x, b.y);
  delete window.__robolabScrollBack;
}"""

_RENDER_FRAME_JS = """() => {
  const info = (window.__viserTestpoints || {}).rendererInfo;
  return info && info.render ? info.render.frame : -1;
}"""

_REQUEST_RENDER_JS = """() => {
  const m = window.__viserMutable;
  if (m && m.requestRender) m.requestRender();
}"""


def wait_rendered(page: Any, frames: int = 2, timeout_s: float = 30.0) -> int:
    """Ask the 3D canvas for a render and wait until ``frames`` more have been drawn.

    viser renders on demand (``frameloop="demand"``): the counter only advances when
    something changed or a render was requested. Returns the new render counter.
    """
    start = int(page.evaluate(_RENDER_FRAME_JS))
    page.evaluate(_REQUEST_RENDER_JS)
    handle = page.wait_for_function(
        """([start, n]) => {
          const info = (window.__viserTestpoints || {}).rendererInfo;
          const f = info && info.render ? info.render.frame : -1;
          if (f >= start + n) return f;
          const m = window.__viserMutable;
          if (m && m.requestRender) m.requestRender();
          return null;
        }""",
        arg=[start, frames],
        polling=50,
        timeout=timeout_s * 1000,
    )
    return int(handle.json_value())


def wait_until_ready(
    page: Any,
    *,
    timeout_s: float = 90.0,
    min_frame: int = 1,
    robot: bool = True,
    locus: bool = True,
    time_plots: bool = True,
    environment: bool = True,
    allow_error: bool = False,
) -> Readiness:
    """Wait until the studio in ``page`` has drawn its plots and robot; never a fixed sleep.

    Ready means: the status element (:data:`robolab.app.format.STATUS_ID`) has
    ``data-state="ready"`` (or "error" with ``allow_error``: an invalid input, whose panel
    message is then what is shown, and the plots are not required) and ``data-frame >=
    min_frame``; the root locus has traces drawn (``locus``); every time chart holds more
    than two samples (``time_plots``; an unstable first design leaves them empty); every
    robot mesh under ``/robot`` has geometry (``robot``); the scene's environment map (the
    lighting) has loaded and the canvas has faded in (``environment``; pass False when the
    server disables the map); then the 3D canvas renders two more frames so the picture
    contains all of that. Raises Playwright's ``TimeoutError``
    after ``timeout_s``.
    """
    from ..app.format import STATUS_ID

    t0 = time.monotonic()
    opts = {
        "statusId": STATUS_ID,
        "states": ["ready", "error"] if allow_error else ["ready"],
        "minFrame": int(min_frame),
        "locus": bool(locus),
        "timePlots": bool(time_plots),
        "robot": bool(robot),
        "environment": bool(environment),
        "root": ROBOT_ROOT,
        "meshMessages": list(_MESH_MESSAGES),
    }
    handle = page.wait_for_function(_READY_JS, arg=opts, polling=100, timeout=timeout_s * 1000)
    got = handle.json_value()
    left = max(1.0, timeout_s - (time.monotonic() - t0))
    # viser renders only a canvas on screen: in the phone column the 3D view is below the
    # fold, so bring it into view for its frames, then scroll back for the picture.
    scrolled = page.evaluate(_CANVAS_INTO_VIEW_JS)
    render_frame = wait_rendered(page, 2, timeout_s=left)
    if scrolled:
        page.evaluate(_SCROLL_BACK_JS)
    hide_software_toast(page)
    return Readiness(
        state=str(got["state"]),
        frame=int(got["frame"]),
        locus_points=int(got["locus"]),
        time_plot_points={str(k): int(v) for k, v in got["times"].items()},
        robot_meshes=int(got["meshes"]),
        render_frame=render_frame,
        seconds=time.monotonic() - t0,
    )


def open_studio_page(
    browser: Any,
    url: str,
    size: tuple[int, int] = DEFAULT_SIZE,
    *,
    timeout_s: float = 90.0,
    **wait: Any,
) -> Any:
    """A new context and page on ``url``, returned once :func:`wait_until_ready` passes."""
    page = new_page(browser, size)
    try:
        page.goto(url, timeout=timeout_s * 1000)
        wait_until_ready(page, timeout_s=timeout_s, **wait)
    except BaseException:
        page.context.close()
        raise
    return page


PLOT_POINTS_JS = """() => {
  const out = {locus: {}, time: {}};
  const el = document.querySelector('.js-plotly-plot');
  if (el && el.data) for (const t of el.data) {
    const k = t.name || '?';
    out.locus[k] = (out.locus[k] || 0) + (t.x || []).length;
  }
  const ups = Object.values((window.__viserTestpoints || {}).uplots || {});
  for (const u of ups) {
    const title = (u.chart.root.querySelector('.u-title') || {}).textContent || '?';
    out.time[title] = u.chart.data.map(
      s => Array.from(s).filter(v => v !== null && !Number.isNaN(v)).length);
  }
  return out;
}"""
"""JS returning ``{"locus": {trace name: points summed over the traces of that name},
"time": {chart title: [finite values per series]}}`` for the plots currently in the page."""


def plot_points(page: Any) -> dict[str, dict[str, Any]]:
    """Points per root-locus trace and finite values per time-chart series (see JS above)."""
    return dict(page.evaluate(PLOT_POINTS_JS))


def canvas_box(page: Any) -> dict[str, float]:
    """The 3D canvas's rectangle in the page (x, y, width, height) [CSS px]."""
    box = page.evaluate(
        """() => {
          const c = window.__viserMutable && window.__viserMutable.canvas;
          if (!c) return null;
          const r = c.getBoundingClientRect();
          return {x: r.x, y: r.y, width: r.width, height: r.height};
        }"""
    )
    if not box or box["width"] <= 0 or box["height"] <= 0:
        raise RuntimeError("the page has no visible 3D canvas")
    return dict(box)


def _set_robot_visible(page: Any, visible: bool) -> int:
    # viser re-applies each scene node's own visibility on every frame, so the node at
    # ROBOT_ROOT cannot be hidden from the page; the meshes inside its GLB assets are ours
    # to toggle (three.js skips invisible meshes). Returns the meshes toggled.
    return int(
        page.evaluate(
            """([root, v]) => {
              const o = window.__viserMutable && window.__viserMutable.nodeRefFromName[root];
              if (!o) return -1;
              let n = 0;
              o.traverse(c => {
                if (!c.isMesh) return;
                if (!v) {
                  if (c.visible) { c.userData.robolabHidden = true; c.visible = false; n++; }
                } else if (c.userData.robolabHidden) {
                  delete c.userData.robolabHidden; c.visible = true; n++;
                }
              });
              return n;
            }""",
            [ROBOT_ROOT, visible],
        )
    )


def capture(page: Any, clip: dict[str, float] | None = None) -> bytes:
    """PNG of the page's current compositor frame (optionally a ``clip`` rectangle [CSS px]).

    Uses CDP ``Page.captureScreenshot`` directly: Playwright's ``page.screenshot`` injects
    a style (caret hiding) that makes viser re-render the 3D scene, and on SwiftShader one
    frame of a meshed robot (UR5: 370k triangles with the shadow pass) costs 1-2 s of CPU.
    """
    import base64

    params: dict[str, Any] = {"format": "png", "captureBeyondViewport": False}
    if clip is not None:
        params["clip"] = {**clip, "scale": 1}
    cdp = page.context.new_cdp_session(page)
    try:
        data = cdp.send("Page.captureScreenshot", params)["data"]
    finally:
        cdp.detach()
    return base64.b64decode(data)


def robot_pixels(page: Any, *, threshold: int = 24) -> tuple[int, int]:
    """(pixels the robot covers in the 3D canvas, canvas pixels), measured by rendering.

    The canvas is captured with the robot, then with the robot's meshes hidden in three.js
    (and shown again): pixels whose largest channel difference exceeds ``threshold`` (of
    255) are the robot's. Needs Pillow.
    """
    from PIL import Image, ImageChops

    box = canvas_box(page)
    wait_rendered(page)
    with_robot = Image.open(io.BytesIO(capture(page, box))).convert("RGB")
    hidden = _set_robot_visible(page, False)
    if hidden < 0:
        raise RuntimeError(f"the scene has no node {ROBOT_ROOT}")
    try:
        wait_rendered(page)
        without = Image.open(io.BytesIO(capture(page, box))).convert("RGB")
    finally:
        _set_robot_visible(page, True)
        wait_rendered(page)
    diff = ImageChops.difference(with_robot, without).convert("RGB")
    bands = diff.split()
    peak = ImageChops.lighter(ImageChops.lighter(bands[0], bands[1]), bands[2])
    hist = peak.histogram()
    changed = sum(hist[threshold + 1 :])
    return changed, with_robot.width * with_robot.height


@dataclass(frozen=True)
class ImageDiff:
    """Result of :func:`compare_images`."""

    differing: int
    """Pixels (outside the masks) whose largest channel difference exceeds the threshold."""
    compared: int
    """Pixels compared (image area minus masked pixels)."""
    max_delta: int
    """Largest channel difference anywhere outside the masks [0, 255]."""
    size_matches: bool
    """Whether both images have the same size (when not, nothing else is compared)."""
    diff_image: Any
    """A Pillow image: the actual picture dimmed, differing pixels in red, masks in blue."""

    @property
    def fraction(self) -> float:
        """differing / compared (1.0 when the sizes differ)."""
        if not self.size_matches or self.compared == 0:
            return 1.0
        return self.differing / self.compared


def compare_images(
    actual: Any,
    expected: Any,
    *,
    pixel_threshold: int = 16,
    masks: Sequence[tuple[int, int, int, int]] = (),
) -> ImageDiff:
    """Compare two pictures (Pillow images or PNG paths) pixel by pixel.

    A pixel differs when its largest channel difference exceeds ``pixel_threshold`` (of
    255), which absorbs anti-aliasing noise; ``masks`` are (x, y, width, height) rectangles
    [image px] left out (timers, toasts). Needs Pillow.
    """
    from PIL import Image, ImageChops, ImageDraw

    a = actual if isinstance(actual, Image.Image) else Image.open(actual)
    e = expected if isinstance(expected, Image.Image) else Image.open(expected)
    a = a.convert("RGB")
    e = e.convert("RGB")
    if a.size != e.size:
        return ImageDiff(0, 0, 255, False, a.copy())
    mask = Image.new("L", a.size, 0)
    draw = ImageDraw.Draw(mask)
    for x, y, w, h in masks:
        if w > 0 and h > 0:
            draw.rectangle((x, y, x + w - 1, y + h - 1), fill=255)
    bands = ImageChops.difference(a, e).split()
    peak = ImageChops.lighter(ImageChops.lighter(bands[0], bands[1]), bands[2])
    peak = ImageChops.subtract(peak, mask)  # masked pixels -> 0
    hist = peak.histogram()
    differing = sum(hist[pixel_threshold + 1 :])
    max_delta = max((i for i, n in enumerate(hist) if n), default=0)
    masked = mask.histogram()[255]
    bad = peak.point(lambda v: 255 if v > pixel_threshold else 0)
    out = Image.blend(a, Image.new("RGB", a.size, (255, 255, 255)), 0.7)
    out.paste((80, 120, 255), mask=mask)
    out.paste((255, 0, 0), mask=bad)
    return ImageDiff(differing, a.width * a.height - masked, max_delta, True, out)
