"""The Simulation folder: the amplifier limit, the step size, saturation and anti-windup."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..model import Frame
from . import Context, Host
from .fields import add_field, add_input, show_message

__all__ = ["SimulationPane", "SimulationPart", "view"]


@dataclass(frozen=True)
class SimulationPart:
    """What the Simulation folder shows."""

    message: str
    """Why V_max or the step is refused, or why the clipped simulation failed."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> SimulationPart:
    """The simulation folder's message."""
    return SimulationPart(frame.errors.get("simulation", ""))


class SimulationPane:
    """V_max, step, saturation, anti-windup (collapsed by default)."""

    key = "simulation"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self.folder = p.add(
            "simulation_folder", gui.add_folder("Simulation", expand_by_default=False)
        )
        with self.folder:
            self.message = p.message(gui, "simulation")
            add_field(host, "V_max", values)
            add_field(host, "step", values)
            add_input(host, "saturation", values)
            add_input(host, "anti_windup", values)

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> SimulationPart:
        return view(frame, inputs, ctx)

    def push(self, part: SimulationPart, previous: SimulationPart | None) -> None:
        show_message(self.message, part.message, previous.message if previous else None)

    def close(self) -> None:
        pass
