"""The Design panel's plots: root locus, step response, PD terms, voltage and disturbance.

Each chart goes on the wire in its compact form (:mod:`robolab.app.wire`), and only when it
is shown: the voltage and disturbance charts cost nothing until the student ticks "Show
motor voltage and load disturbance", the PD-terms chart (Figure 176.8) until "Show the PD
response's two terms" is ticked for a PD design.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import viser

from .. import plots, wire
from ..layout import Layout
from ..model import Frame
from ..send import rebuild_uplot, set_uplot
from ..widgets import empty_plot
from . import Context, Host, changed
from .fields import add_input

__all__ = ["PlotsPane", "PlotsPart", "view"]

# Series roles of each chart for the wire (see robolab.app.wire.chart).
_STEP = dict(constants=(4, 5, 6), markers=(7, 8), shadows={1: 2})
_VOLTAGE = dict(constants=(3, 4), shadows={1: 2})
_DISTURBANCE = dict(constants=(2,))

# The charts of this pane: name -> (series builder, wire roles). Their series, axes and
# right padding follow the style (presentation mode) and the data's tick labels.
_CHARTS = {
    "step": plots.step_series,
    "terms": plots.pd_terms_series,
    "voltage": plots.voltage_series,
    "disturbance": plots.disturbance_series,
}

_REGISTRY = {
    "step": "step",
    "terms": "pd_terms",
    "voltage": "voltage",
    "disturbance": "disturbance",
}
"""Chart name -> its name in the session's panel registry."""


@dataclass(frozen=True)
class PlotsPart:
    """What the plots show (None: keep what the chart holds)."""

    locus: plots.FigureDict | None
    """Root-locus figure."""
    step: tuple[Any, ...] | None
    """Step-response chart, wire form."""
    terms: tuple[Any, ...] | None
    """PD terms chart (Figure 176.8), wire form, when shown."""
    voltage: tuple[Any, ...] | None
    """Motor-voltage chart, wire form, when shown."""
    disturbance: tuple[Any, ...] | None
    """Load-disturbance chart, wire form, when shown."""
    show_terms: bool
    """Whether the PD terms chart is shown (PD design and the box ticked)."""
    show_voltage: bool
    """Whether the voltage and disturbance charts are shown."""
    present: bool = False
    """Whether the charts are drawn in presentation mode (:data:`robolab.app.plots.PRESENT`)."""
    y_sizes: tuple[tuple[str, int], ...] = ()
    """(chart, width of its y axis [CSS px]) for the charts whose data are in this part: room
    for their own tick labels (:func:`robolab.app.plots.uplot_y_size`)."""
    x_pads: tuple[tuple[str, int], ...] = ()
    """(chart, right padding [CSS px]) that holds its last x tick label."""


def _wire(memo: dict[str, tuple[Any, Any]], name: str, data: plots.PlotData | None, **roles):
    # A frame computed once is viewed again on every push that re-reads it (a lesson step,
    # a robot's animation): the wire form of the same PlotData object is made once.
    if data is None:
        return None
    hit = memo.get(name)
    if hit is not None and hit[0] is data:
        return hit[1]
    out = wire.chart(data.data, levels=data.levels, **roles)
    memo[name] = (data, out)
    return out


_AUTO: dict[tuple[str, int], tuple[plots.Style, tuple[bool, ...]]] = {}
"""(chart, id(style)) -> (the style, which of its series set the auto range): keyed by the
style's id because hashing a Style (a dataclass in a dataclass) costs more than the rest of
a lookup; the style is kept beside it, so an id reused by another style does not match."""


def _auto(name: str, style: plots.Style) -> tuple[bool, ...]:
    # The chart's series are fixed per style: which of them set the auto range.
    hit = _AUTO.get((name, id(style)))
    if hit is not None and hit[0] is style:
        return hit[1]
    auto = tuple(plots.series_auto(_CHARTS[name](style)))
    _AUTO[(name, id(style))] = (style, auto)
    return auto


def _sizes(
    style: plots.Style, charts: Mapping[str, plots.PlotData | None]
) -> tuple[tuple[tuple[str, int], ...], tuple[tuple[str, int], ...]]:
    """(y-axis widths, right paddings) of the charts with data, for their own tick labels."""
    ys, xs = [], []
    for name, data in charts.items():
        if data is None:
            continue
        arrays = data.data
        lo, hi = plots.data_range(arrays[1:], _auto(name, style))
        ys.append((name, plots.uplot_y_size(lo, hi, style)))
        t0, t1 = plots.data_range(arrays[:1], (True,))
        xs.append((name, plots.uplot_right_pad(t0, t1, style)))
    return tuple(ys), tuple(xs)


def _locus(memo: dict[str, Any], fig: plots.FigureDict | None, style: plots.Style):
    if fig is None or not style.present:
        return fig
    hit = memo.get("locus")
    if hit is not None and hit[0] is fig and hit[1] == style:
        return hit[2]
    out = plots.restyle_locus(fig, style)
    memo["locus"] = (fig, style, out)
    return out


def view(
    frame: Frame, inputs: Mapping[str, Any], ctx: Context, memo: dict | None = None
) -> PlotsPart:
    """The charts of ``frame`` that are shown, in wire form, in the style ``inputs`` ask for
    (``present``), with axes sized for their tick labels."""
    memo = {} if memo is None else memo
    show_terms = bool(inputs.get("pd_terms")) and str(inputs.get("controller")) == "PD"
    show_voltage = bool(inputs.get("voltage_plots"))
    present = bool(inputs.get("present"))
    style = plots.style_for(present)
    shown = {
        "step": frame.step,
        "terms": frame.pd_terms if show_terms else None,
        "voltage": frame.voltage if show_voltage else None,
        "disturbance": frame.disturbance if show_voltage else None,
    }
    key = (style, *(id(v) for v in shown.values()))
    hit = memo.get("sizes")
    if (
        hit is not None
        and hit[0] == key
        and all(a is b for a, b in zip(hit[2], shown.values(), strict=True))
    ):
        y_sizes, x_pads = hit[1]
    else:
        y_sizes, x_pads = _sizes(style, shown)
        memo["sizes"] = (key, (y_sizes, x_pads), tuple(shown.values()))
    return PlotsPart(
        locus=_locus(memo, frame.locus, style),
        step=_wire(memo, "step", frame.step, **_STEP),
        terms=_wire(memo, "terms", frame.pd_terms) if show_terms else None,
        voltage=_wire(memo, "voltage", frame.voltage, **_VOLTAGE) if show_voltage else None,
        disturbance=(
            _wire(memo, "disturbance", frame.disturbance, **_DISTURBANCE) if show_voltage else None
        ),
        show_terms=show_terms,
        show_voltage=show_voltage,
        present=present,
        y_sizes=y_sizes,
        x_pads=x_pads,
    )


class PlotsPane:
    """Locus, step response, and the charts shown on demand."""

    key = "plots"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self._memo: dict[str, tuple[Any, Any]] = {}
        # Why a lock: the view pane sets the charts' heights from its camera callback while
        # the worker pushes data and styles here.
        self._lock = threading.Lock()
        self._style = plots.NORMAL
        self._axes: dict[str, tuple[Any, Any]] = {}  # chart -> (axes, padding) sent
        self._sized: dict[str, tuple[Any, int, int]] = {}  # chart -> what they were made for
        self.locus = p.add(
            "locus",
            gui.add_plotly(
                plots.FigureDict(
                    data=[], layout={"margin": {"autoexpand": False}, "showlegend": False}
                ),
                aspect=0.78,
            ),
        )
        self.step = p.add(
            "step",
            gui.add_uplot(
                empty_plot(plots.STEP_SERIES),
                plots.STEP_SERIES,
                title="Step response",
                scales=plots.SCALES,
                bands=(viser.uplot.Band(series=(5, 6), fill="rgba(0,160,135,0.12)"),),
                aspect=1.5,
            ),
        )
        add_input(host, "pd_terms", values)
        self.terms = p.add(
            "pd_terms",
            gui.add_uplot(
                empty_plot(plots.PD_TERMS_SERIES),
                plots.PD_TERMS_SERIES,
                title="PD step response = proportional + derivative term (Figure 176.8)",
                scales=plots.SCALES,
                aspect=1.5,
                visible=False,
            ),
        )
        add_input(host, "voltage_plots", values)
        self.voltage = p.add(
            "voltage",
            gui.add_uplot(
                empty_plot(plots.VOLTAGE_SERIES),
                plots.VOLTAGE_SERIES,
                title="Motor command e_m(t) (176.11)",
                scales=plots.SCALES,
                aspect=1.5,
                visible=False,
            ),
        )
        self.disturbance = p.add(
            "disturbance",
            gui.add_uplot(
                empty_plot(plots.DISTURBANCE_SERIES),
                plots.DISTURBANCE_SERIES,
                title="Step load torque of 1 N m at the motor shaft",
                scales=plots.SCALES,
                aspect=1.5,
                visible=False,
            ),
        )

    def _replace(self, name: str, handle: Any) -> None:
        """Keep the new chart ``handle`` of chart ``name`` here and in the panel registry."""
        setattr(self, name, handle)
        self._host.panels.add(_REGISTRY[name], handle)

    def _charts(self) -> dict[str, Any]:
        return {
            "step": self.step,
            "terms": self.terms,
            "voltage": self.voltage,
            "disturbance": self.disturbance,
        }

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> PlotsPart:
        return view(frame, inputs, ctx, self._memo)

    def push(self, part: PlotsPart, previous: PlotsPart | None) -> None:
        with self._lock:
            self._push(part, previous)

    def _push(self, part: PlotsPart, previous: PlotsPart | None) -> None:
        charts = self._charts()
        style = plots.style_for(part.present)
        rebuild: dict[str, dict[str, Any]] = {}  # chart -> the props its new chart gets
        if style != self._style:
            # uPlot's series are fixed when a chart is made: every chart is made again (the
            # same place), the ones not shown now too.
            self._style = style
            rebuild = {name: {"series": _CHARTS[name](style)} for name in charts}
            self._axes.clear()
            self._sized.clear()
        if changed(part, previous, "locus"):
            self.locus.figure = part.locus
        sizes, pads = dict(part.y_sizes), dict(part.x_pads)
        for name, handle in charts.items():
            if name in sizes and self._sized.get(name) != (style, sizes[name], pads[name]):
                self._sized[name] = (style, sizes[name], pads[name])
                want = (
                    plots.chart_axes(style, sizes[name]),
                    plots.chart_padding(style, pads[name]),
                )
                have = self._axes.get(name)
                # Resize for longer labels at once, for shorter ones only past 8 px (a new
                # axis makes the chart again: no churn while a slider moves).
                if have is None or _needs(have, want):
                    rebuild.setdefault(name, {}).update(axes=want[0], padding=want[1])
                    self._axes[name] = want
            data = getattr(part, name) if changed(part, previous, name) else None
            if name in rebuild:
                # New axes, padding or series make a new chart, never props on the old one
                # in the same push as new data (see robolab.app.send.rebuild_uplot).
                self._replace(name, rebuild_uplot(handle, data or handle.data, **rebuild[name]))
            elif data is not None:
                set_uplot(handle, data)
        if previous is None or part.show_terms != previous.show_terms:
            self.terms.visible = part.show_terms
        if previous is None or part.show_voltage != previous.show_voltage:
            self.voltage.visible = part.show_voltage
            self.disturbance.visible = part.show_voltage

    def apply_layout(self, layout: Layout) -> None:
        """Size the charts for ``layout`` (called by the view pane when the window changes)."""
        with self._lock:
            if self.locus.aspect != layout.locus_aspect:
                self.locus.aspect = layout.locus_aspect
            for handle in self._charts().values():
                if handle.height != layout.chart_height:
                    handle.height = layout.chart_height

    def close(self) -> None:
        pass


def _needs(have: tuple[Any, Any], want: tuple[Any, Any]) -> bool:
    """Whether the axes ``want`` must replace ``have`` (see PlotsPane.push)."""
    (hx, hy), hp = have
    (wx, wy), wp = want
    if hx != wx or {k: v for k, v in hy.items() if k != "size"} != {
        k: v for k, v in wy.items() if k != "size"
    }:
        return True
    grow = wy["size"] > hy["size"] or wp[1] > hp[1]
    shrink = wy["size"] < hy["size"] - 8 or wp[1] < hp[1] - 8
    return grow or shrink
