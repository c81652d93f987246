"""The Specs folder: overshoot and 2 % settling time, and what they ask of the poles."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..model import Frame
from . import Context, Host, changed
from .fields import add_field, add_input, show_message

__all__ = ["SpecsPane", "SpecsPart", "view"]


@dataclass(frozen=True)
class SpecsPart:
    """What the Specs folder shows."""

    message: str
    """Why the spec is refused, or empty."""
    readout: str | None
    """zeta_d, w_nd, ... (None: keep the last good one)."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> SpecsPart:
    """The spec's message and readouts (176.14-176.16, 176.41)."""
    return SpecsPart(frame.errors.get("specs", ""), frame.spec_md or None)


class SpecsPane:
    """Overshoot slider, settling-time field, readouts."""

    key = "specs"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self.folder = p.add("specs_folder", gui.add_folder("Specs"))
        with self.folder:
            self.message = p.message(gui, "specs")
            add_input(host, "overshoot_pct", values)
            add_field(host, "settling_time", values)
            self.readout = p.add("spec_readout", gui.add_markdown(""))

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> SpecsPart:
        return view(frame, inputs, ctx)

    def push(self, part: SpecsPart, previous: SpecsPart | None) -> None:
        show_message(self.message, part.message, previous.message if previous else None)
        if changed(part, previous, "readout"):
            self.readout.content = part.readout

    def close(self) -> None:
        pass
