"""The Result readout: spec against actual with met / not met, and every warning."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..model import Frame
from . import Context, Host, changed
from .fields import show_message

__all__ = ["ResultPane", "ResultPart", "view"]

KEEP_LAST = "fix the input marked ⚠; the plots show the last good design"
"""The result line while an input is refused."""


@dataclass(frozen=True)
class ResultPart:
    """What the Result readout shows."""

    message: str
    """Why there is no analysis (or which input to fix), or empty."""
    table: str | None
    """Spec vs actual and warnings (None: keep the last one)."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ResultPart:
    """The result table of the analysis; a message when an input or the analysis failed."""
    msg = frame.errors.get("result", "")
    if not msg and frame.errors and frame.analysis is None:
        msg = KEEP_LAST
    return ResultPart(msg, frame.result_md if frame.analysis is not None else None)


class ResultPane:
    """The result message and table (top of the Design panel)."""

    key = "result"

    def __init__(self, host: Host) -> None:
        gui, p = host.gui, host.panels
        self.message = p.message(gui, "result")
        self.table = p.add("result", gui.add_markdown(""))

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ResultPart:
        return view(frame, inputs, ctx)

    def push(self, part: ResultPart, previous: ResultPart | None) -> None:
        show_message(self.message, part.message, previous.message if previous else None)
        if changed(part, previous, "table"):
            self.table.content = part.table

    def close(self) -> None:
        pass
