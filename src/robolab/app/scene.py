"""The 3D part of a session: the robot (an own URDF from ``assets/``) and its animation.

Robots come from :mod:`robolab.arm`'s catalogue (own URDFs in ``assets/``, example-robot-data
models, or a user's ``.urdf``), drawn with ``viser.extras.ViserUrdf`` and posed through the
catalogue's joint mapping by name. The single-link arm's joint angle plays the step response
of the current design: a Play button starts :class:`Player`, which steps the joint through
``(t, angle)`` in slowed-down or real time (and loops). Multi-joint robots are posed every
frame by the session's live simulation (:mod:`robolab.app.arm_runner`) through
:meth:`RobotView.set_theta`, and :class:`ArmScene` draws their goal, gizmo and paths.

Posing is the per-frame cost that matters: ``ViserUrdf.update_cfg`` runs yourdfpy's forward
kinematics on its scene graph (1-4 ms for Panda or UR5 here) and mutates the yourdfpy model
that all sessions share, so it needs a process-wide lock. :class:`_JointPoser` computes each
moving joint's parent-to-child transform from the URDF's joint origin and axis directly
(origin @ rotation about the axis, as yourdfpy does) and sets the same viser frames: no
shared state is written, so sessions pose their robots in parallel.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..arm import R_to_quat
from ..errors import RobotError
from .send import set_wxyz

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = [
    "PLAY_FPS",
    "ArmScene",
    "Player",
    "RobotView",
    "camera_for",
    "load_urdf",
    "playback_rate",
    "resolve_robot",
    "urdf_lock",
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
    robot = load_robot(name)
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


def urdf_lock() -> threading.Lock:
    """The lock every use of a shared yourdfpy model holds (benchmarks driving one directly)."""
    return _URDF_LOCK


def load_urdf(robot: Robot) -> None:
    """Load ``robot``'s yourdfpy model and meshes (once: shared by every view of it)."""
    with _URDF_LOCK:
        robot.urdf  # noqa: B018  (a cached property: the load is the point)


def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    # Rodrigues' formula for a unit axis (what trimesh's rotation_matrix gives yourdfpy).
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    C = 1.0 - c
    return np.array(
        [
            [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
            [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
            [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
        ]
    )


class _JointPoser:
    """Sets the viser frame of every moving URDF joint from a yourdfpy configuration.

    Reads ``ViserUrdf``'s frame handles (one per URDF joint, in ``joint_map`` order, the order
    ``update_cfg`` uses) and the URDF's joints; ``ok`` is False when that layout is not found
    (then the caller falls back to ``update_cfg``). Fixed joints keep the pose ``update_cfg``
    gave them once; a joint whose value did not change is not re-sent.
    """

    def __init__(self, view: Any, urdf: Any) -> None:
        frames = getattr(view, "_joint_frames", None)
        joints = getattr(view, "_joint_map_values", None)
        self.ok = False
        self._items: list[tuple[Any, np.ndarray, np.ndarray, bool, int | None, float, float]] = []
        self._last: list[float] = []
        if not frames or joints is None or len(frames) != len(joints):
            return
        self.ok = True
        index = {n: i for i, n in enumerate(urdf.actuated_joint_names)}
        for joint, frame in zip(joints, frames, strict=True):
            if joint.type not in ("revolute", "continuous", "prismatic"):
                continue
            origin = np.eye(4) if joint.origin is None else np.array(joint.origin, dtype=float)
            axis = np.array(joint.axis if joint.axis is not None else (1.0, 0.0, 0.0), dtype=float)
            axis = axis / np.linalg.norm(axis)
            src: int | None
            if joint.mimic is not None:
                src = index.get(joint.mimic.joint)
                mult, off = float(joint.mimic.multiplier or 1.0), float(joint.mimic.offset or 0.0)
            else:
                src = index.get(joint.name)
                mult, off = 1.0, 0.0
            self._items.append((frame, origin, axis, joint.type == "prismatic", src, mult, off))
        self._last = [math.nan] * len(self._items)

    def pose(self, cfg: np.ndarray) -> int:
        """Send the frames whose joint value changed; returns how many were sent."""
        sent = 0
        for k, (frame, origin, axis, prismatic, src, mult, off) in enumerate(self._items):
            q = (float(cfg[src]) if src is not None else 0.0) * mult + off
            if q == self._last[k]:
                continue
            self._last[k] = q
            # Only what a joint moves is sent: a revolute joint's frame keeps its position
            # (the joint origin), a prismatic one its orientation; update_cfg set both once.
            if prismatic:
                frame.position = origin[:3, 3] + origin[:3, :3] @ (axis * q)
            else:
                set_wxyz(frame, R_to_quat(origin[:3, :3] @ _axis_rotation(axis, q)))
            sent += 1
        return sent


def robot_extent(robot: Robot) -> tuple[np.ndarray, float]:
    """(centre [m], size [m]) of the robot's frames at its home configuration."""
    import pinocchio as pin

    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, robot.to_pinocchio(robot.home))
    pin.updateFramePlacements(robot.model, data)
    pts = np.array([np.array(M.translation) for M in data.oMf] + [[0.0, 0.0, 0.0]])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return 0.5 * (lo + hi), max(float(np.max(hi - lo)), 0.3)


def camera_for(robot: Robot) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """(camera position, look-at point) [m] framing ``robot`` at its home configuration."""
    centre, size = robot_extent(robot)
    eye = centre + size * np.array([1.1, -1.6, 0.8])
    return _xyz(eye), _xyz(centre)


def _xyz(v: np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


_all = np.logical_and.reduce

ANGLE_RESOLUTION = 1e-4
"""Smallest change of the single link's angle that is sent [rad] (0.006 deg: a tenth of a
millimetre at a metre from the joint, far below a pixel of the 3D view)."""


class RobotView:
    """The robot drawn in one scene (``client.scene``).

    Single-joint studio: :meth:`set_angle` moves the first joint (the others stay at home).
    Multi-joint studio: :meth:`set_theta` poses every joint (one value per controlled joint,
    pinocchio order, mapped to the URDF by name).
    """

    def __init__(self, target: Any, robot: Robot) -> None:
        from viser.extras import ViserUrdf

        self.robot = robot
        """The robot (pinocchio model, URDF, joint mapping by name)."""
        self._target = target
        self._theta = np.array(robot.home, dtype=float)
        self._angle = math.nan
        self._setpoint = math.nan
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
        with _URDF_LOCK, target.atomic():
            # One full update places the fixed joints; later frames only move the others.
            self._urdf.update_cfg(robot.display_cfg(self._theta))
        self._poser = _JointPoser(self._urdf, robot.urdf)
        self._target_line = target.scene.add_line_segments(
            "/setpoint",
            np.zeros((1, 2, 3)),
            colors=np.array([[[44, 160, 44], [44, 160, 44]]], dtype=np.uint8),
            thickness=0.006,
        )
        self.set_angle(0.0)

    def set_angle(self, angle: float) -> None:
        """Set the first joint to home + ``angle`` [rad] (the others stay at home)."""
        if not math.isfinite(angle) or abs(angle - self._angle) < ANGLE_RESOLUTION:
            # A paused single link shows the response's last sample, which every spec edit
            # moves by ~3e-5 rad: re-sending the pose for it was 5 % of a studio process's
            # CPU with 30 students dragging (issue 11, py-spy --gil) for no visible change.
            return
        self._angle = angle
        theta = self._theta.copy()
        theta[0] = float(self.robot.home[0]) + angle
        self.set_theta(theta)

    def set_theta(self, theta: np.ndarray) -> None:
        """Pose every joint: theta [rad or m], one value per controlled joint (non-finite
        values are ignored)."""
        theta = np.asarray(theta, dtype=float)
        if theta.shape != (self.robot.nv,) or not np.all(np.isfinite(theta)):
            return
        cfg = self.robot.display_cfg(theta)
        # the player or runner thread and the worker both move the robot
        with self._lock, self._target.atomic():
            if self._poser.ok:
                self._poser.pose(cfg)
            else:
                with _URDF_LOCK:
                    self._urdf.update_cfg(cfg)

    def frame_poses(self) -> np.ndarray:
        """(wxyz, position) of every URDF joint frame as shown, shape (n, 7) (for tests)."""
        frames = getattr(self._urdf, "_joint_frames", [])
        return np.array([[*f.wxyz, *f.position] for f in frames], dtype=float)

    @property
    def fast(self) -> bool:
        """Whether frames are posed without ``update_cfg`` (see :class:`_JointPoser`)."""
        return self._poser.ok

    def show_setpoint(self, angle: float) -> None:
        """Draw the commanded link angle as a green line from the joint axis (single link)."""
        if not math.isfinite(angle) or self.robot.name != "single_link":
            return
        if angle == self._setpoint:
            return  # viser re-sends an equal array (it compares only hashable props)
        self._setpoint = angle
        c, s = math.cos(angle), math.sin(angle)
        pts = np.array([[[0.0, 0.0, 0.21], [0.5 * c, 0.5 * s, 0.21]]])
        self._target_line.points = pts

    def remove(self) -> None:
        """Remove the robot from the scene."""
        import warnings

        with _URDF_LOCK, warnings.catch_warnings():
            # ViserUrdf.remove() removes each frame and then the meshes its frames held.
            warnings.filterwarnings("ignore", "Attempted to remove already removed node")
            self._urdf.remove()
        self._target_line.remove()


_C_GOAL = (214, 39, 40)
_C_DESIRED = (44, 160, 44)
_C_ACTUAL = (31, 95, 191)
TRAIL_POINTS = 240
"""End-effector positions kept in the drawn trail (the last ~7 s at 30 fps)."""


def _polyline(points: np.ndarray) -> np.ndarray:
    p = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    if p.shape[0] < 2:
        p = np.vstack([p, p]) if p.shape[0] else np.zeros((2, 3), np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


class ArmScene:
    """Goal marker, 3D gizmo and the desired / actual end-effector paths of one session."""

    def __init__(self, target: Any, robot: Robot) -> None:
        scene = target.scene
        self.robot = robot
        """The robot the scene shows."""
        self._pos = robot.info.task_axes == ("x", "z")  # planar arm: move in x-z only
        size = 0.3 * robot_extent(robot)[1]
        self.goal = scene.add_icosphere("/arm/goal", radius=0.02, color=_C_GOAL)
        """Red ball at the end-effector goal."""
        self.desired = scene.add_line_segments(
            "/arm/desired", _polyline(np.zeros((2, 3))), colors=_C_DESIRED, thickness=0.012
        )
        """Planned end-effector path (green)."""
        self.actual = scene.add_line_segments(
            "/arm/actual", _polyline(np.zeros((2, 3))), colors=_C_ACTUAL, thickness=0.004
        )
        """Where the end effector went (blue trail)."""
        planar = len(robot.info.task_axes) < 6 or robot.nv < 6
        self.gizmo = scene.add_transform_controls(
            "/arm/gizmo",
            scale=min(max(size, 0.12), 0.35),
            active_axes=(True, not self._pos, True),
            disable_rotations=planar,
            disable_sliders=self._pos,
            visible=False,
        )
        """Transform controls that set the end-effector goal (gizmo target mode)."""

    def show_goal(self, p: np.ndarray) -> None:
        """Move the goal marker to ``p`` [m]."""
        p = np.asarray(p, dtype=float)
        if p.shape == (3,) and np.all(np.isfinite(p)):
            self.goal.position = p

    def set_desired(self, points: np.ndarray | None) -> None:
        """Draw the planned path through ``points`` [m] (None or empty: hide it)."""
        if points is None or len(points) < 2 or not np.all(np.isfinite(points)):
            self.desired.visible = False
            return
        self.desired.points = _polyline(points)
        self.desired.visible = True

    def set_trail(self, points: np.ndarray) -> None:
        """Draw the end effector's trail through ``points`` [m]."""
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) < 2:
            self.actual.visible = False
            return
        self.actual.points = _polyline(pts)
        self.actual.visible = True

    def set_gizmo(self, visible: bool, p: np.ndarray | None = None, R: np.ndarray | None = None):
        """Show or hide the gizmo, optionally placing it at (p [m], R)."""
        if p is not None and np.all(np.isfinite(p)):
            self.gizmo.position = tuple(float(x) for x in p)
        if R is not None and np.all(np.isfinite(R)):
            self.gizmo.wxyz = R_to_quat(np.asarray(R, dtype=float))
        self.gizmo.visible = bool(visible)
        self.goal.visible = not visible

    def remove(self) -> None:
        """Remove everything this scene added."""
        for h in (self.goal, self.desired, self.actual, self.gizmo):
            h.remove()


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
        # (np.logical_and.reduce: np.all's Python-level wrapper costs more than the test; this
        # runs on every frame of every student)
        if t.size < 2 or t.shape != angle.shape or not _all(np.isfinite(angle)):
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
