"""The Robot folder: which robot the 3D view shows (catalogue names only)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...errors import RobolabError
from ...inputs import INPUTS
from .. import format as fm
from ..model import Frame
from . import Context, Host, changed

__all__ = ["RobotPane", "RobotPart", "view"]


@dataclass(frozen=True)
class RobotPart:
    """The robot folder's message and note."""

    message: str
    """Why the robot cannot be shown or switched, or empty."""
    note: str
    """The robot's description."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> RobotPart:
    """The robot's description; a message when it could not be loaded or drawn."""
    msg = frame.errors.get("robot", "") or ctx.robot_error
    note = f"<small>{fm.esc(ctx.robot.info.description)}</small>" if ctx.robot else ""
    return RobotPart(msg, note)


class RobotPane:
    """Robot dropdown, its note and message (hidden when the studio has no robot)."""

    key = "robot"

    def __init__(self, host: Host, robots: tuple[str, ...], current: str) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self.folder = p.add(
            "robot_folder", gui.add_folder("Robot", expand_by_default=False, visible=bool(robots))
        )
        options = robots or ("(none)",)
        with self.folder:
            self.message = p.message(gui, "robot")
            self.choice = p.add(
                "robot_choice",
                gui.add_dropdown(
                    "Robot",
                    options,
                    initial_value=current if current in options else options[0],
                    hint="The robot in the 3D view: robolab's own single link and planar 2R arm, "
                    "or an example-robot-data arm. Single link: the single-joint studio; two or "
                    "more joints: independent-joint, computed-torque and Cartesian control.",
                ),
            )
            self.note = p.add("robot_note", gui.add_markdown(""))
        self.choice.on_update(host.safe(lambda _e: self.on_choice()))
        assert INPUTS["robot"].panel == self.key

    def on_choice(self) -> None:
        """The dropdown changed: show that robot (a catalogue name, nothing else)."""
        h = self._host
        if h.echo.active:
            return
        try:
            h.switch_robot(str(self.choice.value))
        except RobolabError as exc:
            self.message.content = fm.message_md(str(exc))
            self.message.visible = True
            return
        self.message.visible = False

    def show(self, name: str) -> None:
        """Select ``name`` in the dropdown (a switch made by the studio, not the student)."""
        with self._host.echo.suppressed():
            self.choice.value = name

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> RobotPart:
        return view(frame, inputs, ctx)

    def push(self, part: RobotPart, previous: RobotPart | None) -> None:
        if previous is None or part.message != previous.message:
            self.message.content = fm.message_md(part.message)
            self.message.visible = bool(part.message)
        if changed(part, previous, "note"):
            self.note.content = part.note

    def close(self) -> None:
        pass
