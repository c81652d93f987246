"""The 3D arm folder and the robot in the scene.

The single link plays the step response of the current design (Play, Loop, the speed
note); a multi-joint robot is posed by its live simulation (:mod:`.motion`, whose widgets
go in the "Arm motion" sub-folder made here). The robot view is rebuilt on a robot switch.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import viser

from ...errors import RobolabError
from .. import format as fm
from ..model import Frame
from ..scene import Player, RobotView, playback_rate
from . import Context, Host, changed

if TYPE_CHECKING:
    from ...arm import Robot

__all__ = ["Scene3DPane", "ScenePart", "view"]


@dataclass(frozen=True)
class ScenePart:
    """What the 3D folder shows for the single joint."""

    note: str | None
    """The playback note (speed), or the robot's drawing error (None: keep)."""
    track: tuple[np.ndarray, np.ndarray] | None
    """(t [s], link angle [rad]) the Player animates (None: keep)."""
    setpoint: float
    """Commanded link angle [rad] (the green line), NaN for none."""
    arm: bool
    """A multi-joint robot: the single-link Play widgets are hidden."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ScenePart:
    """The link-angle track of a stable design and how fast it plays."""
    arm = ctx.robot is not None and ctx.robot.nv >= 2
    note = track = None
    if not arm and frame.link_angle is not None:
        t, _angle = frame.link_angle
        rate = playback_rate(float(t[-1]))
        note = f"<small>Link angle r θ(t); plays at {fm.speed_text(rate)}.</small>"
        track = frame.link_angle
    elif not arm and ctx.robot_error:
        note = fm.message_md(ctx.robot_error)
    return ScenePart(note, track, frame.setpoint, arm)


class Scene3DPane:
    """The 3D arm folder, the robot view and the step-response player."""

    key = "scene"

    def __init__(self, host: Host) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self.folder = p.add("arm3d_folder", gui.add_folder("3D arm"))
        with self.folder:
            self.motion_folder = p.add("motion_folder", gui.add_folder("Arm motion", visible=False))
            with self.motion_folder:
                self.target_message = p.message(gui, "target")
            self.play = p.add(
                "play", gui.add_button("Play step response", icon=viser.Icon.PLAYER_PLAY)
            )
            self.loop = p.add("loop", gui.add_checkbox("Loop", True))
            self.anim_note = p.add("anim_note", gui.add_markdown(""))
        self.play.on_click(host.safe(lambda _e: self.on_play()))
        self.loop.on_update(host.safe(lambda _e: self.on_loop()))
        self.robot: RobotView | None = None
        """The robot drawn in 3D (None when it could not be drawn)."""
        self.player: Player | None = None
        """The step-response animation (single-joint robots)."""
        self.error = ""
        """Why the robot could not be drawn, or empty."""

    # -- robot ----------------------------------------------------------------------------

    def set_robot(self, robot: Robot | None) -> None:
        """Draw ``robot`` instead of the current one (None: none)."""
        self.clear()
        arm = robot is not None and robot.nv >= 2
        self.motion_folder.visible = arm
        for h in (self.play, self.loop, self.anim_note):
            h.visible = not arm
        if robot is None:
            return
        try:
            self.robot = RobotView(self._host.target, robot)
        except RobolabError as exc:
            self.robot, self.error = None, str(exc)
            return
        if not arm:
            self.player = Player(self.robot, on_state=self._on_play_state)
            return
        cam = getattr(self._host.target, "camera", None)
        if cam is not None:
            from ..scene import camera_for

            with contextlib.suppress(Exception):  # the tab may be gone already
                pos, look = camera_for(robot)
                cam.position = pos
                cam.look_at = look

    def clear(self) -> None:
        """Remove the robot and stop its animation."""
        if self.player is not None:
            self.player.close()
            self.player = None
        if self.robot is not None:
            self.robot.remove()
            self.robot = None
        self.error = ""

    # -- single-link animation --------------------------------------------------------------

    def on_play(self) -> None:
        """Play or pause the single link's step response."""
        if self.player is not None:
            self.player.toggle()

    def on_loop(self) -> None:
        """Loop checkbox changed."""
        if self.player is not None:
            self.player.set_loop(bool(self.loop.value))

    def _on_play_state(self, playing: bool) -> None:
        with contextlib.suppress(Exception):  # the page may be gone
            self.play.label = "Pause" if playing else "Play step response"

    # -- frames ---------------------------------------------------------------------------

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ScenePart:
        return view(frame, inputs, ctx)

    def push(self, part: ScenePart, previous: ScenePart | None) -> None:
        if changed(part, previous, "note"):
            self.anim_note.content = part.note
        if part.arm:
            return
        track = part.track
        if track is not None and changed(part, previous, "track") and self.player is not None:
            t, angle = track
            self.player.set_track(t, angle)
        if self.robot is not None and math.isfinite(part.setpoint):
            self.robot.show_setpoint(part.setpoint)

    def close(self) -> None:
        if self.player is not None:
            self.player.close()
