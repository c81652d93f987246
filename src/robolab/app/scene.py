"""The 3D part of a session: the robot (an own URDF from ``assets/``) and its animation.

Robots come from :mod:`robolab.arm`'s catalogue (own URDFs in ``assets/``, example-robot-data
models, or a user's ``.urdf``), drawn with ``viser.extras.ViserUrdf`` and posed through the
catalogue's joint mapping by name. The single-link arm's joint angle plays the step response
of the current design: a Play button starts :class:`Player`, which steps the joint through
``(t, angle)`` in slowed-down or real time (and loops). Multi-joint robots load too; until the
arm controllers arrive only their first joint plays.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import RobotError

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = [
    "PLAY_FPS",
    "Player",
    "RobotView",
    "playback_rate",
    "resolve_robot",
]

PLAY_FPS = 30.0
"""Animation frames per second sent to the browser."""


def resolve_robot(name_or_path: str | Path | None) -> Robot:
    """The robot for ``--robot``: a catalogue name (``robolab.arm.catalogue``, e.g.
    single_link, planar_2r, panda) or a path to a ``.urdf`` file; default single_link.

    Raises :class:`~robolab.errors.RobotError` naming the choices when neither fits. This
    runs once, on the instructor's command line; nothing a browser sends reaches it.
    """
    from ..arm import load_robot

    name = "single_link" if name_or_path in (None, "") else name_or_path
    robot = load_robot(name)  # type: ignore[arg-type]
    if robot.nv < 1:
        raise RobotError(f"robot {robot.name!r} has no joint to move")
    return robot


def playback_rate(t_end: float) -> float:
    """Simulated seconds per wall-clock second, so a response plays in 2 to 6 s.

    A 40 ms transient (the CTMS motor) plays 50x slowed down; a 10 s one plays 1.7x fast.
    """
    if not (t_end > 0 and math.isfinite(t_end)):
        return 1.0
    duration = min(max(t_end, 2.0), 6.0)
    return t_end / duration


_URDF_LOCK = threading.Lock()
# Sessions share each robot's yourdfpy model (loaded once, meshes and all); ViserUrdf
# mutates its configuration in update_cfg() and reads transforms back, so every use of a
# shared model is serialised by this lock (held for microseconds per frame).


class RobotView:
    """The robot drawn in one scene (``client.scene``); its first joint is settable.

    The other joints stay at the robot's home configuration; the arm controllers of issue
    4 drive them all.
    """

    def __init__(self, target: Any, robot: Robot) -> None:
        from viser.extras import ViserUrdf

        self.robot = robot
        """The robot (pinocchio model, URDF, joint mapping by name)."""
        self._target = target
        self._theta = np.array(robot.home, dtype=float)
        with _URDF_LOCK:
            try:
                self._urdf = ViserUrdf(target, robot.urdf, root_node_name="/robot")
            except RobotError:
                raise
            except Exception as exc:  # yourdfpy/trimesh raise many types for a bad file
                raise RobotError(f"cannot draw robot {robot.name!r}: {exc}") from exc
        self.joint_names: tuple[str, ...] = tuple(robot.joint_names)
        """Controlled joints (pinocchio order); the first one plays the response."""
        self._lock = threading.Lock()
        self._target_line = target.scene.add_line_segments(
            "/setpoint",
            np.zeros((1, 2, 3)),
            colors=np.array([[[44, 160, 44], [44, 160, 44]]], dtype=np.uint8),
            thickness=0.006,
        )
        self.set_angle(0.0)

    def set_angle(self, angle: float) -> None:
        """Set the first joint to home + ``angle`` [rad] (the others stay at home)."""
        if not math.isfinite(angle):
            return
        with self._lock:  # the player thread and the worker both move the robot
            theta = self._theta.copy()
            theta[0] = float(self.robot.home[0]) + angle
            cfg = self.robot.display_cfg(theta)
            with _URDF_LOCK, self._target.atomic():
                self._urdf.update_cfg(cfg)

    def show_setpoint(self, angle: float) -> None:
        """Draw the commanded link angle as a green line from the joint axis (single link)."""
        if not math.isfinite(angle) or self.robot.name != "single_link":
            return
        c, s = math.cos(angle), math.sin(angle)
        pts = np.array([[[0.0, 0.0, 0.21], [0.5 * c, 0.5 * s, 0.21]]])
        self._target_line.points = pts

    def remove(self) -> None:
        """Remove the robot from the scene."""
        with _URDF_LOCK:
            self._urdf.remove()
        self._target_line.remove()


class Player:
    """Plays ``(t, angle)`` on a :class:`RobotView` in a thread that lives while playing."""

    def __init__(self, view: RobotView, on_state: Callable[[bool], None] | None = None) -> None:
        self._view = view
        self._on_state = on_state
        self._cond = threading.Condition()
        self._track: tuple[np.ndarray, np.ndarray] | None = None
        self._playing = False
        self._loop = True
        self._closed = False
        self._thread: threading.Thread | None = None
        self.frames = 0
        """Animation frames sent so far."""

    @property
    def playing(self) -> bool:
        """Whether the animation runs."""
        with self._cond:
            return self._playing

    def set_track(self, t: np.ndarray, angle: np.ndarray) -> None:
        """Use a new response; a running animation continues with it."""
        t = np.asarray(t, dtype=float)
        angle = np.asarray(angle, dtype=float)
        if t.size < 2 or t.shape != angle.shape or not np.all(np.isfinite(angle)):
            return
        with self._cond:
            self._track = (t, angle)
            playing = self._playing
        if not playing:
            self._view.set_angle(float(angle[-1]))

    def set_loop(self, loop: bool) -> None:
        """Loop the animation or stop at its end."""
        with self._cond:
            self._loop = bool(loop)

    def toggle(self) -> bool:
        """Play if paused, pause if playing; returns the new state."""
        with self._cond:
            if self._closed or self._track is None:
                return False
            self._playing = not self._playing
            playing = self._playing
            if playing and (self._thread is None or not self._thread.is_alive()):
                self._thread = threading.Thread(
                    target=self._run, name="robolab-player", daemon=True
                )
                self._thread.start()
            self._cond.notify_all()
        if self._on_state is not None:
            self._on_state(playing)
        return playing

    def close(self) -> None:
        """Stop the animation thread."""
        with self._cond:
            self._closed = True
            self._playing = False
            self._cond.notify_all()
            th = self._thread
        if th is not None and th is not threading.current_thread():
            th.join(2.0)

    def _run(self) -> None:
        start = time.monotonic()
        while True:
            with self._cond:
                if self._closed or not self._playing or self._track is None:
                    return
                t, angle = self._track
                loop = self._loop
            t_end = float(t[-1])
            rate = playback_rate(t_end)
            sim_t = (time.monotonic() - start) * rate
            if sim_t > t_end * 1.15:  # hold the final pose briefly before looping
                if not loop:
                    self._view.set_angle(float(angle[-1]))
                    with self._cond:
                        self._playing = False
                    if self._on_state is not None:
                        self._on_state(False)
                    return
                start = time.monotonic()
                sim_t = 0.0
            self._view.set_angle(float(np.interp(sim_t, t, angle)))
            self.frames += 1
            with self._cond:
                self._cond.wait(1.0 / PLAY_FPS)
