"""Turn an :class:`~robolab.core.analysis.Analysis` into plot data: nothing here computes
control results, it only arranges what ``analyze()`` (and the saturation simulation) returned.

- :func:`locus_figure`: the root locus as a plotly figure *dict* (poles x, zeros o, branches,
  current closed-loop poles, desired poles, the region meeting the specs shaded) with axis
  ranges chosen around the spec, so stiff electrical poles do not squash the plot.
- :func:`step_plot`, :func:`voltage_plot`, :func:`disturbance_plot`: uPlot series
  (``time=False`` x scale, sorted x; see :data:`SCALES` for why there are no NaN gaps).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
import numpy as np
import viser.uplot as vu

from ..core.analysis import Analysis
from ..core.specs import Spec, ideal_step
from .wire import bend_mask, keep_indices

__all__ = [
    "DISTURBANCE_SERIES",
    "MAX_LOCUS_POINTS",
    "MAX_PLOT_POINTS",
    "PD_TERMS_SERIES",
    "SCALES",
    "STEP_SERIES",
    "VOLTAGE_SERIES",
    "FigureDict",
    "PlotData",
    "Saturated",
    "disturbance_plot",
    "locus_figure",
    "locus_view",
    "pd_terms",
    "pd_terms_plot",
    "region_trace",
    "spec_region",
    "step_plot",
    "thin_indices",
    "voltage_plot",
]

MAX_PLOT_POINTS = 500
"""Samples per uPlot series sent to the browser (each frame resends them)."""
MAX_LOCUS_POINTS = 90
"""Samples per root-locus branch in the plotly figure at most about (plotly resends the whole
JSON; they are kept where the branch bends)."""


# -- styles (issue 15): colours, line widths, markers, axis sizes --------------------------


@dataclass(frozen=True)
class Palette:
    """The colours of the plots' roles (hex, drawn on white)."""

    response: str
    """The response and the locus branches."""
    target: str
    """The ideal second-order response (dashed)."""
    spec: str
    """What meets the spec: the +/-2 % band, the settled marker, the desired poles."""
    limit: str
    """Limits: the overshoot limit, +/-V_max, the peak marker, the closed-loop poles."""
    saturation: str
    """The clipped-amplifier curves and the PD derivative term."""
    joints: tuple[str, ...]
    """The arm chart's series in turn (repeated dashed past the end)."""

    @property
    def roles(self) -> dict[str, str]:
        """The five role colours by name (what a chart shows together)."""
        return {
            "response": self.response,
            "target": self.target,
            "spec": self.spec,
            "limit": self.limit,
            "saturation": self.saturation,
        }


@dataclass(frozen=True)
class Style:
    """How the charts are drawn: the normal studio, or presentation mode (a projector)."""

    present: bool
    """Whether this is presentation mode."""
    line: float
    """Width of the main curves [CSS px]."""
    thin: float
    """Width of reference lines (limits, band, ideal response) [CSS px]."""
    marker: float
    """Diameter of the peak and settled markers [CSS px]."""
    font_px: int
    """Size of the axis tick labels (uPlot and plotly) [CSS px]."""
    palette: Palette
    """The colours."""

    @property
    def axis_font(self) -> str:
        """CSS font of uPlot's axis labels (uPlot's own default family)."""
        return f"{self.font_px}px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif"


NORMAL_PALETTE = Palette(
    response="#1f5fbf",
    target="#000000",
    spec="#00a087",
    limit="#b8002e",
    saturation="#e08a00",
    joints=("#000000", "#e69f00", "#6699cc", "#882255", "#117733", "#7f3fbf"),
)
"""Colours of the normal studio, chosen to stay apart under protanopia, deuteranopia and
tritanopia (tests/app/test_app_layout.py states the smallest CIEDE2000 distance)."""

PRESENT_PALETTE = Palette(
    response="#003f8c",
    target="#000000",
    spec="#00806a",
    limit="#c4003a",
    saturation="#d17a00",
    joints=NORMAL_PALETTE.joints,
)
"""Presentation mode's colours: darker (at least 3:1 against white, most above 4.5:1), still
apart under the three colour-vision deficiencies (the joints keep the normal set: a darker
blue or orange there falls onto the purple under deuteranopia)."""

NORMAL = Style(present=False, line=2.0, thin=1.0, marker=9.0, font_px=12, palette=NORMAL_PALETTE)
"""The normal studio's chart style."""
PRESENT = Style(present=True, line=4.0, thin=2.5, marker=14.0, font_px=17, palette=PRESENT_PALETTE)
"""Presentation mode's chart style: thicker lines, larger markers and type."""


def style_for(present: bool) -> Style:
    """:data:`PRESENT` or :data:`NORMAL`."""
    return PRESENT if present else NORMAL


C_RESPONSE = NORMAL_PALETTE.response
C_TARGET = NORMAL_PALETTE.target
C_SPEC = NORMAL_PALETTE.spec
C_LIMIT = NORMAL_PALETTE.limit
C_SAT = NORMAL_PALETTE.saturation

# Advance widths of the glyphs of a tick label [em], the widest of the sans-serif fonts a
# browser falls back to (DejaVu Sans on Linux: digits 0.636 em, U+2212 minus 0.838 em).
_EM_DIGIT = 0.64
_EM_MINUS = 0.84  # plotly's U+2212
_EM_HYPHEN = 0.40  # uPlot's "-" (Intl.NumberFormat)
_EM_POINT = 0.33  # "." and ","


def _decimals(incr: float) -> int:
    """Decimals of the multiples of ``incr`` (1, 2, 2.5 or 5 times a power of ten)."""
    k = math.floor(math.log10(incr) + 1e-9)
    mant = incr / 10.0**k
    return max(0, -k + (1 if abs(mant - 2.5) < 1e-6 else 0))


def _nice_up(x: float, mantissas: tuple[float, ...]) -> float:
    """The smallest m * 10**k >= x with m in ``mantissas`` (ascending, ending with 10)."""
    k = math.floor(math.log10(x))
    p, floor = 10.0**k, x * (1 - 1e-9)
    for m in mantissas:
        if m * p >= floor:
            return m * p
    return 10.0 ** (k + 1)


def tick_label(value: float, decimals: int, minus: str = "-", group: bool = True) -> str:
    """``value`` written as an axis writes it: ``decimals`` decimals, thousands grouped."""
    text = f"{abs(value):,.{decimals}f}" if group else f"{abs(value):.{decimals}f}"
    return (minus if value < 0 and float(text.replace(",", "")) != 0 else "") + text


@functools.lru_cache(maxsize=1024)
def label_width(text: str, font_px: float) -> float:
    """Width of a tick label ``text`` at ``font_px`` [CSS px] (an upper estimate; memoised:
    the same labels come back frame after frame)."""
    em = 0.0
    for ch in text:
        if ch.isdigit():
            em += _EM_DIGIT
        elif ch == "\u2212":
            em += _EM_MINUS
        elif ch == "-":
            em += _EM_HYPHEN
        elif ch in ".,":
            em += _EM_POINT
        else:
            em += 0.7  # letters of an SI suffix; none is expected
    return em * font_px


UPLOT_TICKS: dict[str, Any] = dict(
    mantissas=(1, 2, 2.5, 5, 10), max_decimals=3, minus="-", group=True
)
"""How uPlot writes its auto ticks (``Intl.NumberFormat``: hyphen minus, grouped thousands,
at most 3 decimals; increments of 1, 2, 2.5 or 5 times a power of ten)."""

PLOTLY_TICKS: dict[str, Any] = dict(
    pad=0.0, max_ticks=10, mantissas=(1, 2, 5, 10), max_decimals=6, minus="\u2212", group=False
)
"""How plotly writes its auto ticks (at most 10 per axis at 1, 2 or 5 times a power of ten,
U+2212 minus, no grouping)."""


def axis_labels(
    lo: float,
    hi: float,
    *,
    pad: float,
    max_ticks: int,
    mantissas: tuple[float, ...],
    max_decimals: int,
    minus: str,
    group: bool,
) -> list[str]:
    """The longest tick labels an axis over data ``[lo, hi]`` can show: its range padded by
    ``pad`` of the span on both sides, at the finest increment that leaves ``max_ticks``
    ticks, written with at most ``max_decimals`` decimals (both ends and the sign)."""
    ends = _tick_ends(lo, hi, pad, max_ticks, mantissas, max_decimals)
    if ends is None:
        return ["0"]
    first, last, d = ends
    return [tick_label(first, d, minus, group), tick_label(last, d, minus, group)]


def _tick_ends(
    lo: float,
    hi: float,
    pad: float,
    max_ticks: int,
    mantissas: tuple[float, ...],
    max_decimals: int,
) -> tuple[float, float, int] | None:
    """(first tick, last tick, decimals) of :func:`axis_labels`; None for non-finite data."""
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return None
    if hi < lo:
        lo, hi = hi, lo
    span = hi - lo
    if span <= 0:
        span = abs(hi) * 0.1 or 1.0
    lo, hi = lo - pad * span, hi + pad * span
    incr = _nice_up((hi - lo) / max(2, max_ticks), mantissas)
    d = min(max_decimals, _decimals(incr))
    # The ticks nearest the ends have the most digits.
    return math.floor(lo / incr) * incr, math.ceil(hi / incr) * incr, d


def _labels_width(
    lo: float, hi: float, font_px: float, pad: float, max_ticks: int, ticks: dict[str, Any]
) -> float:
    """Width [CSS px] of the widest of ``axis_labels(lo, hi, pad=pad, max_ticks=max_ticks,
    **ticks)`` at ``font_px``."""
    ends = _tick_ends(lo, hi, pad, max_ticks, ticks["mantissas"], ticks["max_decimals"])
    if ends is None:
        return label_width("0", font_px)
    return _ends_width(*ends, ticks["minus"], ticks["group"], font_px)


@functools.lru_cache(maxsize=1024)
def _ends_width(
    first: float, last: float, decimals: int, minus: str, group: bool, font_px: float
) -> float:
    # Memoised: while a slider moves, the end ticks stay the same for many frames (the
    # keys are exact: a tick is an int times the increment, never -0.0).
    return max(
        label_width(tick_label(first, decimals, minus, group), font_px),
        label_width(tick_label(last, decimals, minus, group), font_px),
    )


def uplot_y_size(lo: float, hi: float, style: Style) -> int:
    """Width [CSS px] of a uPlot y axis whose data span ``[lo, hi]``: room for its longest
    tick label (uPlot pads an auto range by 10 %, ticks at least 30 px apart on charts up to
    600 px, ``Intl.NumberFormat``: hyphen minus, grouped thousands, at most 3 decimals) plus
    the tick (10 px) and the gap (5 px); a multiple of 4, at least 40."""
    need = _labels_width(lo, hi, style.font_px, 0.1, 20, UPLOT_TICKS) + 10 + 5 + 4
    return max(40, math.ceil(need / 4.0) * 4)


def uplot_right_pad(lo: float, hi: float, style: Style) -> int:
    """Right padding [CSS px] of a uPlot chart whose x data span ``[lo, hi]``: half its
    widest x tick label (centred on the last tick) and a margin; at least viser's 24."""
    widest = _labels_width(lo, hi, style.font_px, 0.0, 12, UPLOT_TICKS)
    return max(24, math.ceil(widest / 2 + 6))


def chart_padding(style: Style, right: int = 24) -> tuple[int, int, int, int]:
    """uPlot padding (top, right, bottom, left) [CSS px]: room above the plot for half of a
    tick label at the top of the y axis, and ``right`` for the last x label."""
    return (math.ceil(style.font_px / 2) + 2, int(right), 0, 0)


def chart_axes(style: Style, y_size: int) -> tuple[vu.Axis, vu.Axis]:
    """uPlot axes of a time chart: x (time) and a y axis ``y_size`` px wide, in the style's
    font (the normal style keeps uPlot's default font)."""
    if style.present:
        font = style.axis_font
        x = vu.Axis(font=font, size=int(12 + 2.2 * style.font_px))
        y = vu.Axis(font=font, size=int(y_size))
        return x, y
    return vu.Axis(), vu.Axis(size=int(y_size))


def data_range(arrays: Sequence[np.ndarray], auto: Sequence[bool]) -> tuple[float, float]:
    """(min, max) of the finite samples of the series with ``auto`` True (those uPlot's auto
    range reads); (0, 1) when there are none."""
    used = [a for a, u in zip(arrays, auto, strict=False) if u]
    if used:
        # All at once when all are finite (the usual case: min and max propagate NaN, and an
        # infinity would be the min or the max).
        v = np.concatenate(used, axis=None, dtype=float) if len(used) > 1 else np.asarray(used[0])
        if v.size:
            lo, hi = float(v.min()), float(v.max())
            if math.isfinite(lo) and math.isfinite(hi):
                return lo, hi
    lo, hi = math.inf, -math.inf
    for a, use in zip(arrays, auto, strict=False):
        if not use:
            continue
        v = np.asarray(a, dtype=float)
        v = v[np.isfinite(v)]
        if v.size:
            lo, hi = min(lo, float(v.min())), max(hi, float(v.max()))
    return (lo, hi) if lo <= hi else (0.0, 1.0)


def series_auto(series: Sequence[vu.Series]) -> tuple[bool, ...]:
    """Whether each y series (after x) counts in the auto range (``auto=False`` does not)."""
    return tuple(s.get("auto", True) is not False for s in series[1:])


class FigureDict(dict):
    """A plotly figure as a plain dict (``data``, ``layout``), assignable to
    ``GuiPlotlyHandle.figure``.

    viser's setter only calls ``figure.to_json()``; building a ``plotly.graph_objects.Figure``
    first costs ~10 ms of validation per frame on this machine for the same JSON, so the
    studio hands viser this dict, which serialises itself once (the text is kept) with
    msgspec's JSON encoder: ~15 us for the root locus against ~125 us for the standard
    library's (the largest single cost of the push with 30 students dragging, issue 11,
    py-spy ``--gil``). Arrays go through ``tolist``; non-finite floats become ``null``, which
    plotly reads as a gap.
    """

    _json: str | None = None

    def to_json(self) -> str:
        """JSON text of the figure (strict JSON: no NaN)."""
        if self._json is None:
            self._json = msgspec.json.encode(self, enc_hook=_plain).decode()
        return self._json


def _plain(obj: Any) -> Any:
    # The encoder asks for what it does not know: numpy arrays and scalars.
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot write {type(obj).__name__} into a figure")


SCALES: dict[str, vu.Scale] = {
    "x": vu.Scale(time=False, auto=True),
    "y": vu.Scale(auto=True),
}
"""uPlot scales of every chart: numeric (not time) x axis, both axes auto-ranged.

Set once at creation: in viser 1.1.1 re-sending ``scales`` with new data leaves the chart
stuck on old data, so ranges come from the data itself. NaN samples would blank an auto
range; series that need gaps (the markers) are excluded from it with ``auto=False``.
"""


@dataclass(frozen=True)
class PlotData:
    """Data for one uPlot chart."""

    data: tuple[np.ndarray, ...]
    """x array followed by one array per series, all float64 and the same length."""
    levels: tuple[float | None, ...] = ()
    """For each array of :attr:`data`, the one number it repeats when it is a constant line
    (a limit, a band edge), else None; empty: none said. The wire form then need not read
    those samples (:func:`robolab.app.wire.chart`'s ``levels``; issue 11)."""


@dataclass(frozen=True)
class Saturated:
    """A simulation with a clipped amplifier, as plotted (per unit of step)."""

    t: np.ndarray
    """Time [s]."""
    theta: np.ndarray
    """Angle divided by the step size [-]."""
    e_m: np.ndarray
    """Motor voltage (clipped to +/- V_max) [V]."""


# -- root locus ------------------------------------------------------------------------------


def spec_region(zeta: float, sigma: float, x_min: float, y_max: float) -> list[tuple[float, float]]:
    """Polygon of the s-plane region meeting the specs, clipped to the view.

    Re(s) <= -sigma (2 % settling, 176.14: sigma = 4/t_s) and damping >= zeta (overshoot,
    176.13), i.e. |Im s| <= -Re(s) tan(acos zeta). Vertices run counter-clockwise.
    """
    if not (x_min < -sigma):
        return []
    k = math.sqrt(max(1.0 - zeta * zeta, 0.0)) / max(zeta, 1e-12)  # tan(acos zeta)
    upper: list[tuple[float, float]] = [(-sigma, min(sigma * k, y_max))]
    if sigma * k < y_max and -x_min * k > y_max:
        upper.append((-y_max / k, y_max))
    upper.append((x_min, min(-x_min * k, y_max)))
    lower = [(x, -y) for x, y in reversed(upper)]
    return upper + lower


def _desired_poles(analysis: Analysis, spec: Spec | None) -> list[complex]:
    """The spec's target poles (176.17), plus the PID's extra pole -d (176.48).

    A P design's ``target_poles`` are where P *can* put the poles (zeta is fixed by 176.23),
    not what the spec asks, so they are not drawn as desired: the closed-loop poles show them.
    """
    return _desired(analysis, spec.poles if spec is not None else None)


def _desired(analysis: Analysis, spec_poles: Sequence[complex] | None) -> list[complex]:
    """:func:`_desired_poles` given the spec's poles (None: no valid spec)."""
    out = list(spec_poles) if spec_poles is not None else []
    if spec_poles is None or analysis.gains.controller == "PID":
        for p in analysis.gains.target_poles:
            if all(abs(p - q) > 1e-9 * max(1.0, abs(q)) for q in out):
                out.append(complex(p))
    return out


def locus_view(
    analysis: Analysis, spec: Spec | None
) -> tuple[tuple[float, float], tuple[float, float], list[complex]]:
    """Axis ranges ``(x_range, y_range)`` and the poles left outside them.

    The scale is set by the desired poles (the spec), the current closed-loop poles, the
    zeros and those open-loop poles within 10x of that scale; poles further out (a stiff
    electrical pole at -1e6 next to a mechanical one at -60) are reported, not shown.
    """
    return _view(analysis, _desired_poles(analysis, spec))[:3]


def _view(
    analysis: Analysis, desired: list[complex]
) -> tuple[
    tuple[float, float],
    tuple[float, float],
    list[complex],
    list[complex],
    list[complex],
    list[complex],
]:
    """:func:`locus_view` for the ``desired`` poles, then the closed-loop poles, the zeros
    and the open-loop poles (as Python complex numbers)."""
    closed = list(map(complex, analysis.poles))
    zeros = list(map(complex, analysis.locus.open_loop_zeros))
    open_ = list(map(complex, analysis.locus.open_loop_poles))
    core = [p for p in desired if math.isfinite(abs(p))]
    ref = max(map(abs, core), default=0.0)
    others = closed + zeros + open_
    if ref == 0.0:
        finite = [a for a in map(abs, others) if a > 0 and math.isfinite(a)]
        ref = min(finite) if finite else 1.0
    limit = 10.0 * ref
    shown = [p for p in core + others if abs(p) <= limit]
    hidden = [p for p in others if abs(p) > limit]
    re_min, re_max, im_max = -ref, 0.0, 0.5 * ref
    for p in shown:  # (min and max of the lists with these appended last, as ties go)
        if p.real < re_min:
            re_min = p.real
        if p.real > re_max:
            re_max = p.real
        if abs(p.imag) > im_max:
            im_max = abs(p.imag)
    span = re_max - re_min
    x_range = (re_min - 0.15 * span, re_max + 0.15 * span + 0.05 * ref)
    y_abs = 1.2 * im_max
    return x_range, (-y_abs, y_abs), hidden, closed, zeros, open_


@functools.lru_cache(maxsize=64)
def _thin(n: int, m: int) -> np.ndarray:
    idx = np.arange(n) if n <= m else np.unique(np.linspace(0, n - 1, m).round().astype(int))
    idx.flags.writeable = False
    return idx


def thin_indices(n: int, m: int) -> np.ndarray:
    """At most about ``m`` evenly spread indices of ``n`` samples, first and last included
    (sorted; read-only, shared between calls: grids repeat, so the choice is cached)."""
    return _thin(int(n), int(m))


def _fmt_s(p: complex) -> str:
    if abs(p.imag) < 1e-9 * max(1.0, abs(p.real)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g} {'+' if p.imag >= 0 else '-'} {abs(p.imag):.4g}j"


def _points_trace(
    points: Sequence[complex],
    name: str,
    hover: str,
    symbol: str,
    size: float,
    color: str,
    outline: float | None = None,
) -> dict[str, Any]:
    """A marker-only scatter trace of points in the s-plane, hover text ``"<hover> <s>"``."""
    marker: dict[str, Any] = {"symbol": symbol, "size": size, "color": color}
    if outline is not None:
        marker["line"] = {"width": outline, "color": color}
    return {
        "type": "scatter",
        "x": [p.real for p in points],
        "y": [p.imag for p in points],
        "mode": "markers",
        "marker": marker,
        "name": name,
        "text": [_fmt_s(p) for p in points],
        "hovertemplate": f"{hover} %{{text}}<extra></extra>",
    }


LOCUS_RESOLUTION = 1e-4
"""Branch coordinates are rounded to this fraction of the larger axis span (a ~500 px plot:
far below a pixel), so the figure's JSON carries 5-6 digits instead of 17."""


def _branches(
    roots: np.ndarray, xr: tuple[float, float], yr: tuple[float, float]
) -> list[tuple[np.ndarray, np.ndarray]]:
    """The locus branches as plotted: samples far outside the view become gaps (one per run:
    they would stretch plotly's autorange on zoom-out and cost JSON), about MAX_LOCUS_POINTS
    gains kept where the branches bend (one choice for all branches:
    :func:`robolab.app.wire.keep_indices`), coordinates rounded to :data:`LOCUS_RESOLUTION`
    of the view.

    Runs on every frame (issue 11), where numpy costs per call, not per sample: the branches
    are read as rows of one complex array, the kept samples through a float view (real and
    imaginary parts side by side), and only the branches that leave the view get gap work
    (tests/app/test_app_plots_equivalence.py keeps the straightforward version it equals)."""
    (x0, x1), (y0, y1) = xr, yr
    roots = np.asarray(roots)
    if roots.ndim != 2 or roots.shape[1] == 0:
        return []
    n, nb = roots.shape
    if n == 0:
        return [(np.empty(0), np.empty(0)) for _ in range(nb)]
    # (branches, gains), C order: each branch's samples contiguous, so reductions across the
    # few branches run over whole rows (across a short inner axis they cost ~10x more).
    z = roots.T.astype(np.complex128, order="C")  # a copy
    re, im = z.real, z.imag
    bx0, bx1, by = x0 - 2 * (x1 - x0), x1 + 2 * (x1 - x0), 3 * y1
    if math.isfinite(bx0) and math.isfinite(bx1) and math.isfinite(by):
        # NaN fails every comparison and the bounds are finite: non-finite samples are out.
        inside = (re >= bx0) & (re <= bx1) & (np.abs(im) <= by)
    else:
        with np.errstate(invalid="ignore"):
            inside = ~(
                (re < bx0) | (re > bx1) | (np.abs(im) > by) | ~np.isfinite(re) | ~np.isfinite(im)
            )
    count = inside.sum(axis=1).tolist()  # samples in view, per branch
    rows = [j for j in range(nb) if count[j]]  # the branches shown
    partial = any(c < n for c in count if c)  # some shown branch leaves the view
    if len(rows) < nb:
        # usually one run of branches (the stiff pole's is the first): a view, no copy
        pick = slice(rows[0], rows[-1] + 1) if rows and rows[-1] - rows[0] < len(rows) else rows
        z, inside = z[pick], inside[pick]
    wx, wy = (x1 - x0) or 1.0, (y1 - y0) or 1.0
    if n <= MAX_LOCUS_POINTS or n < 3:
        keep = np.arange(n)
    else:
        # Gaps choose no samples (their branches count as flat there); where a branch leaves
        # or enters the view is kept, so each gap stays where it was.
        curves = np.empty((2, len(rows), n))
        np.divide(z.real, wx, out=curves[0])
        np.divide(z.imag, wy, out=curves[1])
        if partial:
            np.copyto(curves, 0.0, where=~inside)
        curves = curves.reshape(-1, n) if rows else np.zeros((1, n))
        span = float(curves.max() - curves.min())
        if math.isfinite(span):  # all samples finite (max and min propagate NaN)
            mark = bend_mask(curves, 1.0 / (n - 1), MAX_LOCUS_POINTS, span)
        else:  # a view so small that its coordinates overflow: the general path
            mark = np.zeros(n, dtype=bool)
            mark[_keep_generic(curves, ~inside)] = True
        mark[n - 1] = True
        if partial:
            part = [r for r, j in enumerate(rows) if count[j] < n]
            if len(part) == 1:  # the usual case: one branch leaves the view
                row = inside[part[0]]
                edge = row[1:] != row[:-1]
            else:
                edge = (inside[:, 1:] != inside[:, :-1]).any(axis=0)
            mark[:-1] |= edge
            mark[1:] |= edge
        keep = mark.nonzero()[0]
    q = LOCUS_RESOLUTION * max(wx, wy)
    decimals = max(0, int(-math.floor(math.log10(q)))) if q > 0 and math.isfinite(q) else 6
    # [branch, gain, (re, im)]
    pts = z.take(keep, axis=1).view(np.float64).reshape(len(rows), keep.size, 2)
    pts.round(decimals, out=pts)
    result = []
    r = 0
    for j in range(nb):
        if not count[j]:  # all out: one gap
            result.append((_GAP, _GAP))
            continue
        b = pts[r]
        if count[j] < n:  # leaves the view: gaps there, one NaN sample per run
            ins = inside[r].take(keep)
            b[~ins] = np.nan
            ins[1:] |= ins[:-1]  # (numpy buffers overlapping operands: the old values)
            ins[0] = True
            b = b[ins]
        result.append((b[:, 0], b[:, 1]))
        r += 1
    return result


_GAP = np.full(1, np.nan)
_GAP.flags.writeable = False  # shared by the figures: the branch of a pole out of view


def _keep_generic(curves: np.ndarray, out: np.ndarray) -> np.ndarray:
    """:func:`robolab.app.wire.keep_indices` of the branch curves (rows) with their gaps
    ``out`` (rows), forced where a branch leaves or enters the view."""
    n = curves.shape[1]
    edges = np.flatnonzero((out[:, 1:] != out[:, :-1]).any(axis=0))
    forced = [*edges.tolist(), *(edges + 1).tolist()]
    return keep_indices(np.arange(n, dtype=float), curves, MAX_LOCUS_POINTS, forced=forced)


@functools.lru_cache(maxsize=64)
def _rgba(hex_colour: str, alpha: float) -> str:
    """CSS ``rgba()`` of a ``#rrggbb`` colour with opacity ``alpha``."""
    h = hex_colour.lstrip("#")
    r, g, b = (int(h[i : i + 2], 16) for i in (0, 2, 4))
    return f"rgba({r},{g},{b},{alpha:g})"


def locus_margins(
    x_range: tuple[float, float], y_range: tuple[float, float], style: Style
) -> dict[str, int]:
    """Plot margins [CSS px] of a root-locus figure over these axis ranges: the left one holds
    the longest y tick label plotly can write (its auto ticks: at most 10 per axis at 1, 2 or
    5 times a power of ten, U+2212 minus) and the axis title; the right one half the widest
    x tick label (centred on a tick at the edge); the top one the title and up to three rows
    of legend; the bottom one the x labels and title."""
    f = style.font_px
    pad, most = PLOTLY_TICKS["pad"], PLOTLY_TICKS["max_ticks"]
    yw = _labels_width(y_range[0], y_range[1], f, pad, most, PLOTLY_TICKS)
    xw = _labels_width(x_range[0], x_range[1], f, pad, most, PLOTLY_TICKS)
    title = 1.35 * (f + 1)
    return dict(
        l=math.ceil(yw + 8 + title + 8),
        r=math.ceil(max(10.0, xw / 2 + 4)),
        # the title, then up to three legend rows above the plot
        t=math.ceil(1.4 * (f + 2) + 10 + 3 * (f + 17)),
        # the x tick labels and the x axis's title
        b=math.ceil(f + 10 + 1.4 * (f + 1) + 14),
    )


def restyle_locus(fig: FigureDict, style: Style) -> FigureDict:
    """``fig`` (a :func:`locus_figure` in the normal style) drawn in ``style``: the same data,
    other colours, widths, marker sizes, fonts and margins. ``fig`` itself when ``style`` is
    the normal one."""
    if not style.present:
        return fig
    src, dst = NORMAL.palette.roles, style.palette.roles
    swap = {src[k]: dst[k] for k in src}
    swap.update({_rgba(src[k], a): _rgba(dst[k], a) for k in src for a in (0.13, 0.6)})
    k = style.marker / NORMAL.marker
    traces = []
    for tr in fig.get("data", ()):
        t = dict(tr)
        if "line" in t:
            line = dict(t["line"])
            line["color"] = swap.get(str(line.get("color")), line.get("color"))
            line["width"] = style.line if line.get("width") == NORMAL.line else style.thin
            t["line"] = line
        if "fillcolor" in t:
            t["fillcolor"] = swap.get(t["fillcolor"], t["fillcolor"])
        if "marker" in t:
            m = dict(t["marker"])
            m["color"] = swap.get(str(m.get("color")), m.get("color"))
            m["size"] = float(m.get("size", 9)) * k
            if "line" in m:
                m["line"] = dict(
                    m["line"],
                    color=swap.get(m["line"].get("color"), m["line"].get("color")),
                    width=float(m["line"].get("width", 1)) - NORMAL.thin + style.thin,
                )
            t["marker"] = m
        traces.append(t)
    lay = dict(fig.get("layout", {}))
    f = style.font_px
    xr, yr = lay["xaxis"]["range"], lay["yaxis"]["range"]
    lay["margin"] = dict(locus_margins(tuple(xr), tuple(yr), style), autoexpand=False)
    lay["font"] = dict(size=f)
    lay["title"] = dict(lay["title"], font=dict(size=f + 2))
    lay["legend"] = dict(lay["legend"], font=dict(size=f - 2))
    for ax in ("xaxis", "yaxis"):
        a = dict(lay[ax])
        a["tickfont"] = dict(size=f)
        if "title" in a:
            a["title"] = dict(a["title"], font=dict(size=f + 1))
        lay[ax] = a
    lay["legend"] = dict(lay["legend"], font=dict(size=f - 2))
    lay["annotations"] = [
        dict(a, font=dict(size=f - 1, color="#222")) for a in lay.get("annotations", [])
    ]
    return FigureDict(data=traces, layout=lay, config=fig.get("config", {}))


def region_trace(
    zeta: float,
    sigma: float,
    x0: float,
    y1: float,
    *,
    name: str,
    fill: str,
    line: str,
    width: float,
) -> dict[str, Any] | None:
    """The plotly trace shading the spec region ``zeta``, ``sigma`` (:func:`spec_region`)
    within the view's left edge ``x0`` and height ``y1``, dashed outline; None when the region
    is outside the view."""
    poly = spec_region(zeta, sigma, x0, y1)
    if not poly:
        return None
    xs, ys = zip(*poly, strict=True)
    return {
        "type": "scatter",
        "x": [*xs, xs[0]],
        "y": [*ys, ys[0]],
        "fill": "toself",
        "fillcolor": fill,
        "line": {"color": line, "width": width, "dash": "dash"},
        "mode": "lines",
        "name": name,
        "hoverinfo": "skip",
    }


def locus_figure(analysis: Analysis, spec: Spec | None, style: Style = NORMAL) -> FigureDict:
    """Root-locus figure of ``analysis`` with the spec region of ``spec`` shaded, drawn in
    ``style`` (its margins hold the tick labels of its ranges: :func:`locus_margins`).

    Built on every frame (issue 11): the spec's numbers are read once (they are properties
    computed on each read), the dicts are literals (``dict(...)`` costs twice as much)."""
    spec_poles = spec.poles if spec is not None else None
    desired = _desired(analysis, spec_poles)
    (x0, x1), (y0, y1), hidden, cl, ol_z, ol_p = _view(analysis, desired)
    c = style.palette
    traces: list[dict[str, Any]] = []
    if spec is not None:
        zeta, sigma = spec.zeta, spec.sigma
        region = region_trace(
            zeta,
            sigma,
            x0,
            y1,
            name=f"meets specs (ζ ≥ {zeta:.3g}, Re s ≤ {-sigma:.3g})",
            fill=_rgba(c.spec, 0.13),
            line=_rgba(c.spec, 0.6),
            width=style.thin,
        )
        if region is not None:
            traces.append(region)
    roots = np.asarray(analysis.locus.roots)
    for j, (re, im) in enumerate(_branches(roots, (x0, x1), (y0, y1))):
        traces.append(
            {
                "type": "scatter",
                "x": re,
                "y": im,
                "mode": "lines",
                "line": {"color": c.response, "width": style.line},
                "name": "locus branches",
                "legendgroup": "branches",
                "showlegend": j == 0,
                "hoverinfo": "skip",
                "connectgaps": False,
            }
        )
    k = style.marker / NORMAL.marker  # marker scale
    ow = style.thin + 1.5  # outline width of the open markers
    traces.append(_points_trace(ol_p, "open-loop poles", "pole", "x-thin", 12 * k, "black", ow))
    traces.append(_points_trace(ol_z, "zeros", "zero", "circle-open", 11 * k, "black", ow - 0.5))
    traces.append(
        _points_trace(desired, "desired poles", "desired", "diamond-open", 14 * k, c.spec, ow - 0.5)
    )
    traces.append(
        _points_trace(cl, "closed-loop poles (now)", "closed-loop", "circle", 9 * k, c.limit)
    )
    annotations: list[dict[str, Any]] = []
    f = style.font_px
    if hidden:
        far = ", ".join(_fmt_s(p) for p in sorted(hidden, key=lambda p: p.real)[:3])
        annotations.append(
            {
                "xref": "paper",
                "yref": "paper",
                "x": 0.0,
                "y": 1.0,
                "xanchor": "left",
                "yanchor": "top",
                "showarrow": False,
                "align": "left",
                "text": f"off the plot: {far}",
                "font": {"size": f - 1, "color": "#444"},
                "bgcolor": "rgba(255,255,255,0.8)",
            }
        )
    margin = locus_margins((x0, x1), (y0, y1), style)
    margin["autoexpand"] = False
    tickfont = {"size": f}
    layout: dict[str, Any] = {
        # The title at the top of the figure, the legend between it and the plot: a legend in
        # the bottom margin makes plotly draw the x axis's title over its tick labels.
        "title": {
            "text": "Root locus (loop gain × k, k = 1 now)",
            "font": {"size": f + 2},
            "y": 1.0,
            "yref": "container",
            "yanchor": "top",
            "pad": {"t": 6},
        },
        # Fixed margins: plotly's auto-margin schedules an extra asynchronous redraw that
        # races the next figure update (seen as a client error under fast updates). They are
        # sized for this figure's own tick labels instead (locus_margins).
        "margin": margin,
        "font": {"size": f},
        "xaxis": {
            "zeroline": True,
            "zerolinecolor": "#999",
            "tickfont": tickfont,
            "title": {"text": "Re s  [1/s]", "font": {"size": f + 1}},
            "range": [x0, x1],
        },
        "yaxis": {
            "zeroline": True,
            "zerolinecolor": "#999",
            "tickfont": tickfont,
            "title": {"text": "Im s  [rad/s]", "font": {"size": f + 1}},
            "range": [y0, y1],
        },
        "showlegend": True,
        "legend": {
            "orientation": "h",
            "x": 0.0,
            "xanchor": "left",
            "y": 1.0,
            "yanchor": "bottom",
            "itemsizing": "constant",  # rows as tall as the type, not the largest marker
            "font": {"size": f - 2},
        },
        "annotations": annotations,
        "plot_bgcolor": "white",
        "paper_bgcolor": "white",
    }
    return FigureDict(data=traces, layout=layout, config={"displaylogo": False})


# -- time responses --------------------------------------------------------------------------


def step_series(style: Style = NORMAL) -> tuple[vu.Series, ...]:
    """uPlot series of the step-response chart in ``style``, in the order of
    :func:`step_plot`'s arrays."""
    c, w, t = style.palette, style.line, style.thin
    return (
        vu.Series(label="t [s]"),
        # Drawn first, so the response hides it when no saturation is simulated (then it
        # holds a copy of the response: a NaN-filled series would blank uPlot's auto range).
        vu.Series(label="clipped amplifier", stroke=c.saturation, width=w),
        vu.Series(label="response θ/θ_d", stroke=c.response, width=w),
        vu.Series(label="ideal 2nd order (ζ_d, ω_nd)", stroke=c.target, width=t + 0.5, dash=(6, 4)),
        vu.Series(label="overshoot limit", stroke=c.limit, width=t, dash=(3, 3)),
        vu.Series(label="+2 %", stroke=c.spec, width=t),
        vu.Series(label="-2 %", stroke=c.spec, width=t),
        # Markers: NaN except at one sample, so they are left out of the auto range.
        vu.Series(
            label="peak",
            stroke=c.limit,
            width=0,
            auto=False,
            points=vu.Series_Points(show=True, size=style.marker, fill=c.limit, stroke=c.limit),
        ),
        vu.Series(
            label="settled",
            stroke=c.spec,
            width=0,
            auto=False,
            points=vu.Series_Points(show=True, size=style.marker, fill=c.spec, stroke=c.spec),
        ),
    )


def voltage_series(style: Style = NORMAL) -> tuple[vu.Series, ...]:
    """uPlot series of the motor-voltage chart in ``style``."""
    c, w, t = style.palette, style.line, style.thin
    return (
        vu.Series(label="t [s]"),
        vu.Series(label="clipped e_m [V]", stroke=c.saturation, width=w),
        vu.Series(label="e_m(t) [V]", stroke=c.response, width=w),
        vu.Series(label="+V_max", stroke=c.limit, width=t, dash=(4, 4)),
        vu.Series(label="-V_max", stroke=c.limit, width=t, dash=(4, 4)),
    )


def disturbance_series(style: Style = NORMAL) -> tuple[vu.Series, ...]:
    """uPlot series of the load-disturbance chart in ``style``."""
    c, w, t = style.palette, style.line, style.thin
    return (
        vu.Series(label="t [s]"),
        vu.Series(label="θ [rad] per N m", stroke=c.response, width=w),
        vu.Series(label="steady state", stroke=c.target, width=t, dash=(4, 4)),
    )


def pd_terms_series(style: Style = NORMAL) -> tuple[vu.Series, ...]:
    """uPlot series of the PD decomposition chart (Figure 176.8) in ``style``."""
    c, w = style.palette, style.line
    return (
        vu.Series(label="t [s]"),
        vu.Series(label="proportional term r₁(t) (176.39)", stroke=c.target, width=w, dash=(6, 4)),
        vu.Series(label="derivative term (176.42)", stroke=c.saturation, width=w),
        vu.Series(label="total r₂(t) = r₁ + derivative (176.40)", stroke=c.response, width=w),
    )


STEP_SERIES: tuple[vu.Series, ...] = step_series(NORMAL)
"""uPlot series of the step-response chart (normal style)."""
VOLTAGE_SERIES: tuple[vu.Series, ...] = voltage_series(NORMAL)
"""uPlot series of the motor-voltage chart (normal style)."""
DISTURBANCE_SERIES: tuple[vu.Series, ...] = disturbance_series(NORMAL)
"""uPlot series of the load-disturbance chart (normal style)."""


def _pick(t: np.ndarray, keep: Sequence[int] = ()) -> np.ndarray:
    """Indices of at most MAX_PLOT_POINTS samples, always keeping ``keep`` (peak etc.)."""
    idx = thin_indices(t.size, MAX_PLOT_POINTS)
    if idx.size == t.size:  # every sample: ``keep`` is in already
        return idx
    for i in sorted({i for i in keep if 0 <= i < t.size}):
        k = int(np.searchsorted(idx, i))
        if k == idx.size or idx[k] != i:
            idx = np.insert(idx, k, i)
    return idx


_NOT_FINITE = "the response has non-finite samples (values too extreme to draw)"


def _checked(data: tuple[np.ndarray, ...], gaps: tuple[int, ...] = ()) -> PlotData:
    """PlotData of ``data``; ValueError if a series outside ``gaps`` has a non-finite sample
    (it would blank the chart's auto range; the studio then keeps the last good plot)."""
    arrays = tuple(np.asarray(a, dtype=np.float64) for a in data)
    _require_finite([a for i, a in enumerate(arrays) if i not in gaps])
    return PlotData(arrays)


def _require_finite(arrays: Sequence[np.ndarray], values: Sequence[float] = ()) -> None:
    """ValueError (:data:`_NOT_FINITE`) unless every sample of ``arrays`` and every one of
    ``values`` is finite."""
    if not all(math.isfinite(v) for v in values):
        raise ValueError(_NOT_FINITE)
    if arrays:
        # One pass over all: min and max are finite exactly when every sample is (they
        # propagate NaN, and an infinity would be one of them).
        v = np.concatenate(arrays, axis=None) if len(arrays) > 1 else arrays[0]
        if v.size and not (math.isfinite(v.min()) and math.isfinite(v.max())):
            raise ValueError(_NOT_FINITE)


def _full(n: int, value: float) -> np.ndarray:
    """``np.full(n, value)`` without its Python-level wrapper (five of them per frame)."""
    a = np.empty(n)
    a.fill(value)
    return a


def _stretch(t: np.ndarray, y: np.ndarray, t_end: float) -> tuple[np.ndarray, np.ndarray]:
    """Resample ``y(t)`` on an even grid to ``t_end``, holding its last value past t[-1]."""
    grid = np.linspace(0.0, t_end, max(t.size, MAX_PLOT_POINTS))
    return grid, np.interp(grid, t, y)


def _nearest(t: np.ndarray, x: float) -> int:
    if not math.isfinite(x):
        return -1
    d = t - x
    np.abs(d, out=d)
    return int(d.argmin())


def step_plot(analysis: Analysis, spec: Spec | None, saturated: Saturated | None) -> PlotData:
    """Step response with the ideal target, overshoot limit, 2 % band and markers."""
    t = np.asarray(analysis.t, dtype=float)
    y = np.asarray(analysis.y, dtype=float)
    if saturated is not None and saturated.t[-1] > t[-1]:
        # A clipped motor may take longer: show both on the longer grid (the linear loop
        # has settled at the end of its own grid, so it is held at its last value).
        t, y = _stretch(t, y, float(saturated.t[-1]))
    m = analysis.metrics
    fv = m.final_value if math.isfinite(m.final_value) else 1.0
    i_peak = _nearest(t, m.peak_time)
    i_set = _nearest(t, m.settling_time)
    idx = _pick(t, (i_peak, i_set))
    ts = t[idx]
    n = ts.size
    if spec is not None:
        target = ideal_step(spec.zeta, spec.wn, ts)
        level = fv * (1.0 + spec.overshoot)
    else:  # no valid spec: draw the references on the final value (no NaN, see above)
        target = _full(n, fv)
        level = fv
    limit = _full(n, level)
    peak = _full(n, np.nan)
    sett = _full(n, np.nan)
    if i_peak >= 0:
        peak[ts.searchsorted(t[i_peak])] = y[i_peak]
    if i_set >= 0:
        sett[ts.searchsorted(t[i_set])] = y[i_set]
    ys = y[idx]
    # No saturation simulated: the clipped curve repeats the response (the same array: the
    # wire form tells it by identity, robolab.app.wire.chart's ``shadows``).
    sat = ys
    if saturated is not None:
        sat = np.interp(ts, saturated.t, saturated.theta)
    data = (
        ts,
        sat,
        ys,
        target,
        limit,
        _full(n, fv * 1.02),
        _full(n, fv * 0.98),
        peak,
        sett,
    )
    # The limit and the band repeat one number each: those are checked, not their samples;
    # the markers are gaps but for one sample.
    _require_finite((ts, sat, ys, target), (level, fv * 1.02, fv * 0.98) if n else ())
    target_level = None if spec is not None else fv
    levels = (None, None, None, target_level, level, fv * 1.02, fv * 0.98, None, None)
    return PlotData(data, levels)


def voltage_plot(
    analysis: Analysis, step: float, v_max: float, saturated: Saturated | None
) -> PlotData:
    """Motor command e_m(t) for a step of ``step`` rad (176.11) against +/- ``v_max``."""
    t = np.asarray(analysis.voltage.t, dtype=float)
    e = step * np.asarray(analysis.voltage.e, dtype=float)
    if saturated is not None and saturated.t[-1] > t[-1]:
        t, e = _stretch(t, e, float(saturated.t[-1]))
    idx = _pick(t, (int(np.argmax(np.abs(e))) if e.size else 0,))
    ts = t[idx]
    n = ts.size
    sat = e[idx].copy()
    if saturated is not None:
        sat = np.interp(ts, saturated.t, saturated.e_m)
    data = (ts, sat, e[idx], np.full(n, v_max), np.full(n, -v_max))
    return _checked(data)


def disturbance_plot(analysis: Analysis) -> PlotData:
    """Angle response to a unit step load disturbance."""
    d = analysis.disturbance
    t = np.asarray(d.t, dtype=float)
    y = np.asarray(d.y, dtype=float)
    idx = _pick(t, (int(np.argmax(np.abs(y))) if y.size else 0,))
    ts = t[idx]
    ss = np.full(ts.size, d.steady_state_error)
    data = (ts, y[idx], ss)
    return _checked(data)


PD_TERMS_SERIES: tuple[vu.Series, ...] = pd_terms_series(NORMAL)
"""uPlot series of the PD decomposition chart (Figure 176.8, normal style)."""


def pd_terms(K_m: float, T_m: float, Kp: float, Kd: float, t: np.ndarray) -> tuple[np.ndarray, ...]:
    """The PD step response of the reduced loop split as Figure 176.8 does: (r1, d, r1 + d).

    Closing K_p + K_D s around K_m/(s(T_m s + 1)) (176.8) gives
    Theta/Theta_d = (c s + w_n^2)/(s^2 + 2 zeta w_n s + w_n^2) with w_n^2 = K_m K_p/T_m,
    2 zeta w_n = (1 + K_m K_D)/T_m and c = K_m K_D/T_m: the step response is the proportional
    term r1 (the step response of w_n^2/(...), 176.39) plus c times the impulse response of
    1/(...) (176.42, which the chapter writes for c = 1), their sum being 176.40. Written
    with the two closed-loop poles, so it also holds for real poles (zeta >= 1).
    """
    t = np.asarray(t, dtype=float)
    w2 = K_m * Kp / T_m
    a1 = (1.0 + K_m * Kd) / T_m
    c = K_m * Kd / T_m
    disc = complex(a1 * a1 - 4.0 * w2)
    p1 = (-a1 + np.sqrt(disc)) / 2.0
    p2 = (-a1 - np.sqrt(disc)) / 2.0
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        if abs(p1 - p2) > 1e-9 * max(abs(p1), 1e-300):
            e1, e2 = np.exp(p1 * t), np.exp(p2 * t)
            impulse = ((e1 - e2) / (p1 - p2)).real
            r1 = (1.0 + (p2 * e1 - p1 * e2) / (p1 - p2)).real
        else:  # a double pole p: t e^{pt} and 1 - e^{pt}(1 - p t)
            e = np.exp(p1 * t)
            impulse = (t * e).real
            r1 = (1.0 - e * (1.0 - p1 * t)).real
    d = c * impulse
    return r1, d, r1 + d


def pd_terms_plot(analysis: Analysis, K_m: float, T_m: float) -> PlotData:
    """Figure 176.8 for the current PD design: r1 (176.39), the derivative term (176.42) and
    their sum (176.40), on the reduced model (176.8) and the analysis' time grid."""
    g = analysis.gains
    t = np.asarray(analysis.t, dtype=float)
    idx = thin_indices(t.size, MAX_PLOT_POINTS)
    ts = t[idx]
    r1, d, total = pd_terms(K_m, T_m, g.Kp, g.Kd, ts)
    return _checked((ts, r1, d, total))
