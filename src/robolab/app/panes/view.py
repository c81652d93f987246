"""The View pane: presentation mode, and a layout that fits the student's window.

The pane owns the ``present`` input (a checkbox in the "View" folder; a lesson, a shared
design, ``robolab serve --present`` or the URL flag ``?present=1`` may set it) and keeps
the page laid out for the browser window (:mod:`robolab.app.layout`): panel widths and
docking, the Design panel opened on a phone, the charts' heights.

How the window's size reaches the server (checked against viser 1.1.1, pinned < 1.2).
viser's camera message carries the 3D canvas's size in device pixels
(``ViewerCameraMessage.image_width/height``), which is the window minus the docked panels
(and the adaptive pixel ratio), so a student dragging a panel edge changes it too. viser has
no public call that reads the window's size or runs a script, so the pane puts one small
``add_html`` element in the page whose ``<img onerror>`` handler (HTML rendered by viser's
``innerHTML``) does two things in the browser:

1. copies the studio's style sheet (:func:`css`: presentation mode's larger type and
   darker text; the phone's one-column page) into ``document.head``, so it stays when the
   element's panel is collapsed;
2. writes ``{w, h, dpr, q, t}`` (``innerWidth``, ``innerHeight``, ``devicePixelRatio``,
   ``location.search``, a time stamp) to ``localStorage`` under a key of this tab's own
   (:attr:`ViewPane.token`), now and on every window resize.

When a camera message reports a new canvas size (a window resize or a panel drag) the pane
reads that key with viser's public ``client.local_storage.get_item`` (a round trip on
viser's thread pool, never on the worker) and lays the page out again only if the *window*
changed: a student's own panel widths and collapsed panels are kept for the tab's life
until the window itself changes size. At connect time it polls the key until the page has
written it (a bounded wait). The browser's text is parsed as JSON numbers and checked
(:func:`parse_viewport`); nothing it sends is evaluated or stored.
"""

from __future__ import annotations

import json
import math
import threading
import uuid
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any
from urllib.parse import parse_qs

from ..layout import PHONE_CANVAS_VH, PRESENT_FONT_SCALE, Layout, Viewport, layout_for
from ..model import Frame
from . import Context, Host
from .fields import add_input

__all__ = [
    "STORAGE_PREFIX",
    "ViewPane",
    "ViewPart",
    "css",
    "page_html",
    "parse_viewport",
    "view",
]

STORAGE_PREFIX = "robolab-view-"
"""Start of the localStorage keys the page writes (viser prefixes ``viser-user:``)."""

POLL_S = 0.25
"""Interval of the connect-time wait for the page's first report [s]."""
POLL_TRIES = 60
"""Reports waited for at connect time before the default layout is kept."""
_MAX_TEXT = 1000  # longest report read [characters]


@dataclass(frozen=True)
class ViewPart:
    """What the View pane shows."""

    present: bool
    """Whether presentation mode is on."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ViewPart:
    """Presentation mode as the inputs say."""
    return ViewPart(present=bool(inputs.get("present")))


def parse_viewport(text: str | None) -> tuple[Viewport | None, bool | None]:
    """(the window, the URL's ``present`` flag or None) from the page's report; (None,
    None) for a missing or malformed one. Sizes outside 100..20000 CSS px or a pixel ratio
    outside 0.25..8 are refused."""
    if not text or len(text) > _MAX_TEXT:
        return None, None
    try:
        raw = json.loads(text)
    except ValueError:
        return None, None
    if not isinstance(raw, dict):
        return None, None

    def num(key: str, lo: float, hi: float) -> float | None:
        v = raw.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        v = float(v)
        return v if math.isfinite(v) and lo <= v <= hi else None

    w, h, dpr = num("w", 100, 20000), num("h", 100, 20000), num("dpr", 0.25, 8.0)
    if w is None or h is None:
        return None, None
    flag = None
    q = raw.get("q")
    if isinstance(q, str) and len(q) <= 200:
        values = parse_qs(q.lstrip("?"), keep_blank_values=True).get("present")
        if values:
            flag = values[-1].strip().lower() in ("", "1", "true", "yes", "on")
    return Viewport(w, h, dpr if dpr is not None else 1.0), flag


# The page is one scrolling column on a phone (viser's mobile layout, the same media query):
# the bottom sheet (controls, then the Design panel's section) above a 3D view of
# PHONE_CANVAS_VH of the screen. Selectors follow viser 1.1.1's inline styles of the bottom
# sheet (BottomPanel.tsx) and of the canvas box (App.tsx).
_SHEET = '[style*="position: fixed"][style*="max-height: 60%"]'
_PHONE_CSS = f"""
@media (max-width: 36em) {{
  div:has(> {_SHEET}) {{
    flex-direction: column !important; overflow-y: auto !important;
    overflow-x: hidden !important;
  }}
  {_SHEET} {{
    position: static !important; width: 100% !important; max-height: none !important;
    height: auto !important; order: 1; flex: none !important; box-shadow: none !important;
  }}
  {_SHEET} .mantine-ScrollArea-viewport {{
    max-height: none !important; overflow-x: hidden !important;
  }}
  {_SHEET} .mantine-ScrollArea-content {{
    display: block !important; min-width: 0 !important; width: 100% !important;
  }}
  {_SHEET} [style="width: 20em;"] {{ width: 100% !important; overflow-wrap: anywhere; }}
  div:has(> {_SHEET}) > div[style*="flex-grow: 1"][style*="height: 100%"] {{
    order: 2; flex: none !important; height: {PHONE_CANVAS_VH}vh !important;
    min-height: {PHONE_CANVAS_VH}vh;
  }}
}}
"""
_PRESENT_CSS = f"""
html {{ font-size: {100 * PRESENT_FONT_SCALE:g}% !important; }}
body {{ color: #000; }}
:root {{ --mantine-color-dimmed: #333; --mantine-color-text: #000; }}
.uplot .u-title {{ font-size: 1.05em !important; font-weight: 600 !important; }}
.uplot .u-legend {{ font-size: 0.85em !important; }}
"""


def css(present: bool) -> str:
    """The studio's style sheet: the phone column, and presentation mode's type when
    ``present``."""
    return _PHONE_CSS + (_PRESENT_CSS if present else "")


# Runs in the page as the hidden image's onerror handler (``this`` is the image): no double
# quotes or ampersands, so it fits an HTML attribute as it is.
_SCRIPT = """(function (img) {
  var w = window, P = 'viser-user:__PREFIX__', K = P + '__TOKEN__';
  w.__robolabViewKey = K;
  var src = img.previousElementSibling;
  var st = document.getElementById('robolab-view-css');
  if (!st) {
    st = document.createElement('style'); st.id = 'robolab-view-css';
    document.head.appendChild(st);
  }
  st.textContent = src ? src.textContent : '';
  if (!w.__robolabViewPut) {
    w.__robolabViewPut = function () {
      try {
        localStorage.setItem(w.__robolabViewKey, JSON.stringify({w: innerWidth,
          h: innerHeight, dpr: devicePixelRatio, q: location.search.slice(0, 200),
          t: Date.now()}));
      } catch (e) {}
    };
    w.addEventListener('resize', w.__robolabViewPut);
    try {
      for (var i = localStorage.length - 1; i >= 0; i--) {
        var k = localStorage.key(i);
        if (k.indexOf(P) !== 0 || k === K) continue;
        var old = null;
        try { old = JSON.parse(localStorage.getItem(k)); } catch (e) {}
        if (!old || !(Date.now() - old.t < 864e5)) localStorage.removeItem(k);
      }
    } catch (e) {}
  }
  w.__robolabViewPut();
})(this)"""


def page_html(token: str, present: bool) -> str:
    """The View pane's html element: the style sheet (disabled where it stands: the script
    copies it into the page's head) and the script of the module docstring for the tab
    ``token`` (letters and digits)."""
    if not token.isalnum():
        raise ValueError(f"token must be letters and digits (got {token!r})")
    script = " ".join(
        _SCRIPT.replace("__PREFIX__", STORAGE_PREFIX).replace("__TOKEN__", token).split()
    )
    return (
        f'<style media="not all" data-robolab-view>{css(present)}</style>'
        f'<img alt="" src="data:," style="display:none" onerror="{script}">'
    )


class ViewPane:
    """Presentation mode and the layout for the student's window."""

    key = "view"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self.token = uuid.uuid4().hex[:16]
        """This tab's key in the page's localStorage (after :data:`STORAGE_PREFIX`)."""
        self._present = bool(values.get("present"))
        self.html = p.add("view_html", gui.add_html(page_html(self.token, self._present)))
        folder = p.add("view_folder", gui.add_folder("View", expand_by_default=False))
        with folder:
            self.present = add_input(host, "present", values)
        self.viewport: Viewport | None = None
        """The window as the page last reported it (None until it has)."""
        self.layout: Layout | None = None
        """The layout applied last (None: the build's default)."""
        self.url_present: bool | None = None
        """The URL's ``present`` flag (None: the URL has none, or no report yet)."""
        self._lock = threading.Lock()  # the camera callback and the connect-time poll
        self._canvas: tuple[int, int] | None = None
        self._closed = threading.Event()
        self._client = getattr(host.target, "local_storage", None) and host.target
        camera = getattr(host.target, "camera", None)
        if self._client is not None and camera is not None:
            camera.on_update(self._on_camera)
            threading.Thread(
                target=self._first_report, name="robolab-view-poll", daemon=True
            ).start()

    # -- the window (viser's thread pool and the poll thread) ------------------------------

    def _on_camera(self, cam: Any) -> None:
        if self._closed.is_set():
            return
        size = (int(cam.image_width), int(cam.image_height))
        if size == self._canvas:
            return  # an orbit or a zoom: the canvas kept its size
        self._canvas = size
        # The read is a round trip to the page (up to 5 s when it does not answer): off
        # viser's callback pool, which every student's slider events go through.
        threading.Thread(
            target=self._host.safe(self.refresh), name="robolab-view-read", daemon=True
        ).start()

    def _first_report(self) -> None:
        for _ in range(POLL_TRIES):
            if self._closed.is_set() or self.viewport is not None:
                return
            self._host.safe(self.refresh)()
            self._closed.wait(POLL_S)

    def refresh(self) -> None:
        """Read the page's report and lay the page out again if the window changed."""
        client = self._client
        if client is None or self._closed.is_set():
            return
        try:
            text = client.local_storage.get_item(STORAGE_PREFIX + self.token, timeout=5.0)
        except (RuntimeError, TimeoutError):
            return  # the tab is closing, or the browser blocks storage: keep the layout
        vp, flag = parse_viewport(text)
        if vp is None:
            return
        with self._lock:
            first = self.viewport is None
            self.viewport = vp
            if first and flag is not None:
                self.url_present = flag
        if first and flag is not None and flag != self._present:
            self._host.apply({"present": flag})  # the worker's push lays the page out
            return
        self.apply_layout()

    def apply_layout(self) -> None:
        """Apply the layout of the window last reported (nothing before a report), sending
        only what differs from the layout applied last."""
        with self._lock:
            vp = self.viewport
            if vp is None or self._closed.is_set():
                return
            new = layout_for(vp, self._present)
            old = self.layout
            if new == old:
                return
            self.layout = new
            self._place(new, old)
            self._host.pane("plots").apply_layout(new)

    def _place(self, new: Layout, old: Layout | None) -> None:
        # Called with self._lock held. Position commands only when the mode changes (they
        # override what the student arranged); widths when they change.
        gui = self._host.gui
        panel = self._host.panels.handles["design_panel"]
        main = gui.main_panel
        moved = old is None or old.mode != new.mode
        if new.mode == "phone":
            if moved:
                panel.expand()  # the sheet's Design section starts collapsed
            return
        if moved:
            main.dock_left()
            if new.mode == "side":
                panel.dock_right()
            else:
                panel.dock_below(main)
            panel.expand()
        if moved or old is None or old.left_width != new.left_width:
            main.set_width(new.left_width)
        if new.mode == "side" and (moved or old is None or old.right_width != new.right_width):
            panel.set_width(new.right_width)

    # -- the pane --------------------------------------------------------------------------

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ViewPart:
        return view(frame, inputs, ctx)

    def push(self, part: ViewPart, previous: ViewPart | None) -> None:
        if previous is not None and part.present == previous.present:
            return
        from .. import plots

        changed_mode = part.present != self._present
        self._present = part.present
        if changed_mode or previous is None:
            self.html.content = page_html(self.token, part.present)
        arm = self._host.pane("arm")
        widgets = getattr(arm, "widgets", None)
        if widgets is not None:
            widgets.set_style(plots.style_for(part.present))
        if changed_mode:
            self.apply_layout()

    def close(self) -> None:
        self._closed.set()
