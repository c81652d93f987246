"""What goes where on a student's screen: panel widths, docking, collapse, chart heights.

Pure functions of the browser window's size (:class:`Viewport`, CSS pixels) and the
presentation flag; :class:`robolab.app.panes.view.ViewPane` applies the result through
viser's panel API. The rules (issue 15, "Every screen in the room"):

- **phone** (window at most :data:`PHONE_MAX_WIDTH` wide, viser's mobile breakpoint): viser
  shows its bottom sheet; the studio's style sheet turns the page into one scrolling column
  (controls, then the Design panel's plots, then the 3D view, :data:`PHONE_CANVAS_VH` of the
  screen high) and the Design section is opened.
- **side**: the controls docked left and the Design panel docked right, their widths
  scaled together (never below :data:`LEFT_MIN` / :data:`RIGHT_MIN`) so that the 3D view
  keeps at least :data:`CANVAS_SHARE` of the window; the locus and the step response are
  sized so that both fit in the window's height (a student dragging a spec slider on the
  left sees both, and the met / not-met table sits under the spec sliders).
- **column**: a window too narrow for both panels beside a third of 3D (under about
  975 px) gets one column on the left, the controls above the Design panel, and the 3D view
  beside it.

Presentation mode (a projector) scales the type by :data:`PRESENT_FONT_SCALE`; the panels'
ideal widths grow with it, within the same rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

__all__ = [
    "CANVAS_SHARE",
    "DEFAULT_VIEWPORT",
    "LEFT_IDEAL",
    "LEFT_MIN",
    "PHONE_CANVAS_VH",
    "PHONE_MAX_WIDTH",
    "PRESENT_FONT_SCALE",
    "REGION_CHROME",
    "RIGHT_IDEAL",
    "RIGHT_MIN",
    "Layout",
    "Mode",
    "Viewport",
    "layout_for",
]

Mode = Literal["phone", "side", "column"]

PHONE_MAX_WIDTH = 576
"""Widest window [CSS px] viser shows as a phone (its mobile bottom sheet): Mantine's ``xs``
breakpoint, the media query ``(max-width: 36em)`` at the browser's 16 px em."""
LEFT_IDEAL = 400
"""Width of the controls panel when the window has room [CSS px]."""
RIGHT_IDEAL = 520
"""Width of the Design panel when the window has room [CSS px]."""
LEFT_MIN = 280
"""Narrowest controls panel [CSS px] (viser's content minimum is about 220)."""
RIGHT_MIN = 340
"""Narrowest Design panel [CSS px] that still reads the root locus."""
CANVAS_SHARE = 1.0 / 3.0
"""Least share of the window's width left to the 3D view beside docked panels [-]."""
REGION_CHROME = 4
"""Width a docked region adds to its panel's width (two 2 px gutters, viser 1.1.1) [CSS px]."""
PRESENT_FONT_SCALE = 1.25
"""Type size of presentation mode relative to the normal studio [-]."""
PHONE_CANVAS_VH = 60
"""Height of the 3D view at the bottom of the phone column [% of the window's height]."""
COLUMN_WIDTH = (320, 440)
"""Least and largest width of the single left column (narrow windows) [CSS px]."""

# Measured in Chromium on the studio (viser 1.1.1, normal type; they scale with the type):
_PANEL_HEADER = 52  # a docked panel's grip and tab strip [CSS px]
_CONTENT_INSET = 22  # panel width minus the width of a chart in it [CSS px]
_CHART_GAP = 12  # between two charts (the GUI's row spacing) [CSS px]
_UPLOT_CHROME = 84  # a uPlot chart's title, legend (two rows) and border, beyond its canvas
_BOTTOM_SLACK = 12  # kept free under the step response [CSS px]


@dataclass(frozen=True)
class Viewport:
    """The browser window as the student's page reports it."""

    width: float
    """Window width [CSS px] (``window.innerWidth``)."""
    height: float
    """Window height [CSS px] (``window.innerHeight``)."""
    dpr: float = 1.0
    """Device pixels per CSS pixel (``window.devicePixelRatio``) [-]."""


@dataclass(frozen=True)
class Layout:
    """Where the studio's panels go and how tall its charts are, for one window."""

    mode: Mode
    """"phone" (one column, viser's bottom sheet), "side" (controls left, Design right) or
    "column" (controls above the Design panel on the left)."""
    left_width: int
    """Width of the controls panel [CSS px] (the column's width in "column" mode; unused on
    a phone)."""
    right_width: int
    """Width of the Design panel [CSS px] ("side" mode; the column's width otherwise)."""
    locus_aspect: float
    """Height / width of the root-locus figure (viser's plotly ``aspect``) [-]."""
    chart_height: int
    """Height of the step response's (and the other time charts') plot canvas [CSS px]."""
    font_scale: float
    """Type size relative to the normal studio [-] (1, or :data:`PRESENT_FONT_SCALE`)."""
    canvas_width: float
    """Width left to the 3D view [CSS px] (the whole window on a phone)."""
    canvas_height: float
    """Height of the 3D view [CSS px]."""
    design_expanded: bool = True
    """Whether the Design panel is opened (the phone's sheet starts it collapsed)."""

    @property
    def chart_width(self) -> float:
        """Width of a chart in the Design panel [CSS px]."""
        return self.design_width - _CONTENT_INSET

    @property
    def design_width(self) -> float:
        """Width of the panel the Design charts are in [CSS px]."""
        return float(self.right_width)

    @property
    def locus_height(self) -> float:
        """Height of the root-locus figure [CSS px]."""
        return self.locus_aspect * self.chart_width


def _positive(name: str, value: float) -> float:
    v = float(value)
    if not math.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a finite number > 0 (got {value!r})")
    return v


def layout_for(viewport: Viewport, present: bool = False) -> Layout:
    """The layout of a ``viewport`` (see the module docstring); ``present`` for a projector.

    Raises ValueError for a non-positive or non-finite window size.
    """
    w = _positive("viewport width", viewport.width)
    h = _positive("viewport height", viewport.height)
    s = PRESENT_FONT_SCALE if present else 1.0
    if w <= PHONE_MAX_WIDTH:
        return _phone(w, h, s)
    left_ideal, right_ideal = LEFT_IDEAL * s, RIGHT_IDEAL * s
    # Panels plus their regions' gutters may use what the 3D view's share leaves.
    room = (1.0 - CANVAS_SHARE) * w - 2 * REGION_CHROME
    scale = min(1.0, room / (left_ideal + right_ideal))
    left, right = math.floor(left_ideal * scale), math.floor(right_ideal * scale)
    if left >= LEFT_MIN and right >= RIGHT_MIN:
        return _side(w, h, s, left, right)
    return _column(w, h, s)


def _heights(chart_w: float, room: float, s: float) -> tuple[float, int]:
    """(locus aspect, step canvas height) sharing ``room`` [CSS px] of height between the
    root locus and the step response (with its title and legend)."""
    chrome = _UPLOT_CHROME * s
    # The locus gets 55 % of the room, between 0.6 and 0.95 of its width; the step
    # response's canvas the rest, between 140 px and 0.75 of the width.
    locus_h = min(max(0.55 * room, 0.6 * chart_w), 0.95 * chart_w)
    step_h = room - locus_h - chrome - _CHART_GAP
    step_h = min(max(step_h, 140.0), 0.75 * chart_w)
    return round(locus_h / chart_w, 3), int(step_h)


def _side(w: float, h: float, s: float, left: int, right: int) -> Layout:
    chart_w = right - _CONTENT_INSET
    room = h - _PANEL_HEADER * s - _BOTTOM_SLACK
    aspect, step_h = _heights(chart_w, room, s)
    canvas = w - left - right - 2 * REGION_CHROME
    return Layout("side", left, right, aspect, step_h, s, canvas, h)


def _column(w: float, h: float, s: float) -> Layout:
    lo, hi = COLUMN_WIDTH
    width = int(min(max(0.5 * w, lo), hi))
    chart_w = width - _CONTENT_INSET
    # The Design panel gets the lower half of the column: the locus and the step response
    # are sized for the window's height and scrolled there.
    aspect, step_h = _heights(chart_w, h - _PANEL_HEADER * s - _BOTTOM_SLACK, s)
    canvas = w - width - REGION_CHROME
    return Layout("column", width, width, aspect, step_h, s, canvas, h)


def _phone(w: float, h: float, s: float) -> Layout:
    width = int(w)
    chart_w = width - _CONTENT_INSET
    # One column: each chart as wide as the phone, the locus about square (its legend
    # wraps to three rows), the step response 2:3.
    aspect = round(min(1.15, max(0.9, h / w * 0.5)), 3)
    step_h = int(max(140.0, chart_w / 1.5))
    canvas_h = h * PHONE_CANVAS_VH / 100.0
    return Layout("phone", width, width, aspect, step_h, s, w, canvas_h)


DEFAULT_VIEWPORT = Viewport(1280, 800)
"""The window assumed until the page reports its own (``robolab shot``'s default size)."""
