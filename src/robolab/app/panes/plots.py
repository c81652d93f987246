"""The Design panel's plots: root locus, step response, PD terms, voltage and disturbance.

Each chart goes on the wire in its compact form (:mod:`robolab.app.wire`), and only when it
is shown: the voltage and disturbance charts cost nothing until the student ticks "Show
motor voltage and load disturbance", the PD-terms chart (Figure 176.8) until "Show the PD
response's two terms" is ticked for a PD design.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import viser

from .. import plots, wire
from ..model import Frame
from ..send import set_uplot
from ..widgets import empty_plot
from . import Context, Host, changed
from .fields import add_input

__all__ = ["PlotsPane", "PlotsPart", "view"]

# Series roles of each chart for the wire (see robolab.app.wire.chart).
_STEP = dict(constants=(4, 5, 6), markers=(7, 8), shadows={1: 2})
_VOLTAGE = dict(constants=(3, 4), shadows={1: 2})
_DISTURBANCE = dict(constants=(2,))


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


def _wire(memo: dict[str, tuple[Any, Any]], name: str, data: plots.PlotData | None, **roles):
    # A frame computed once is viewed again on every push that re-reads it (a lesson step,
    # a robot's animation): the wire form of the same PlotData object is made once.
    if data is None:
        return None
    hit = memo.get(name)
    if hit is not None and hit[0] is data:
        return hit[1]
    out = wire.chart(data.data, **roles)
    memo[name] = (data, out)
    return out


def view(
    frame: Frame, inputs: Mapping[str, Any], ctx: Context, memo: dict | None = None
) -> PlotsPart:
    """The charts of ``frame`` that are shown, in wire form."""
    memo = {} if memo is None else memo
    show_terms = bool(inputs.get("pd_terms")) and str(inputs.get("controller")) == "PD"
    show_voltage = bool(inputs.get("voltage_plots"))
    return PlotsPart(
        locus=frame.locus,
        step=_wire(memo, "step", frame.step, **_STEP),
        terms=_wire(memo, "terms", frame.pd_terms) if show_terms else None,
        voltage=_wire(memo, "voltage", frame.voltage, **_VOLTAGE) if show_voltage else None,
        disturbance=(
            _wire(memo, "disturbance", frame.disturbance, **_DISTURBANCE) if show_voltage else None
        ),
        show_terms=show_terms,
        show_voltage=show_voltage,
    )


class PlotsPane:
    """Locus, step response, and the charts shown on demand."""

    key = "plots"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self._memo: dict[str, tuple[Any, Any]] = {}
        self.locus = p.add(
            "locus",
            gui.add_plotly(
                plots.FigureDict(  # type: ignore[arg-type]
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
                bands=(viser.uplot.Band(series=(5, 6), fill="rgba(44,160,44,0.12)"),),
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

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> PlotsPart:
        return view(frame, inputs, ctx, self._memo)

    def push(self, part: PlotsPart, previous: PlotsPart | None) -> None:
        if changed(part, previous, "locus"):
            self.locus.figure = part.locus  # type: ignore[assignment]
        for name, handle in (
            ("step", self.step),
            ("terms", self.terms),
            ("voltage", self.voltage),
            ("disturbance", self.disturbance),
        ):
            if changed(part, previous, name):
                set_uplot(handle, getattr(part, name))
        if previous is None or part.show_terms != previous.show_terms:
            self.terms.visible = part.show_terms
        if previous is None or part.show_voltage != previous.show_voltage:
            self.voltage.visible = part.show_voltage
            self.disturbance.visible = part.show_voltage

    def close(self) -> None:
        pass
