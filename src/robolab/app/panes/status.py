"""The status line: the readiness element browser tests and ``robolab shot`` wait on."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from .. import format as fm
from ..model import Frame
from . import Context, Host, changed

__all__ = ["StatusPane", "StatusPart", "view"]


@dataclass(frozen=True)
class StatusPart:
    """The status element's HTML."""

    html: str
    """``<div id="robolab-status" data-state=... data-frame=... data-robot=...>``."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> StatusPart:
    """Ready, or "input needs attention" when any panel has a message; the frame number; a
    note for unstable designs and diverged previews."""
    arm = frame.arm
    diverged = arm is not None and bool(arm.failure)
    bad = bool(frame.errors or (arm is not None and arm.errors) or diverged)
    note = "" if frame.stable or frame.analysis is None else "unstable design"
    if diverged:
        note = "the preview diverged"
    state = "error" if bad else "ready"
    return StatusPart(fm.status_html(state, ctx.frame_no, ctx.robot_drawn, note))


class StatusPane:
    """The first line of the page."""

    key = "status"

    def __init__(self, host: Host) -> None:
        self.status = host.panels.add(
            "status", host.gui.add_html(fm.status_html("starting", 0, False))
        )

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> StatusPart:
        return view(frame, inputs, ctx)

    def push(self, part: StatusPart, previous: StatusPart | None) -> None:
        if changed(part, previous, "html"):
            self.status.content = part.html

    def close(self) -> None:
        pass
