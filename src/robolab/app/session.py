"""One student's studio: panels, plots and 3D scene on one browser tab, and its worker.

The path of a slider event (architecture.md): the browser sends the value (at most every
50 ms); viser stores it on the handle and runs our callback on its thread pool; the
callback records the newest value under the session lock and wakes the session's
:class:`~robolab.app.worker.CoalescingWorker`. The worker snapshots the newest values,
runs :func:`robolab.app.model.compute` (pure), and pushes readouts, messages and plots in
one ``atomic()`` block. Wakes that arrive during a computation collapse into one more run
with the newest values, so a drag never queues stale work and its final value is the one
shown. Each session has its own worker thread, so a slow session does not hold up others.

Multi-joint robots (two or more joints) add the arm panels (:mod:`robolab.app.arm_panels`)
and a second thread per session, the :class:`~robolab.app.arm_runner.ArmRunner`: the worker
computes the arm's plan and preview (:func:`robolab.app.arm_model.compute_arm`) and submits
the plan; the runner simulates at 1 kHz and pushes the pose, trail and live chart at ~30 Hz
(:meth:`Session.push_tick`). Two threads because a recomputation (tens to hundreds of ms)
must not stall the animation, and a drag must not queue frames. The single-link robot keeps
the single-joint studio with its step-response :class:`~robolab.app.scene.Player`.
"""

from __future__ import annotations

import contextlib
import html
import logging
import math
import re
import threading
import traceback
from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ParameterError, RobolabError
from ..lessons import SETTABLE, Lesson
from . import arm_model, model
from .arm_model import (
    ARM_INPUTS,
    ArmFrame,
    arm_defaults,
    arm_key,
    canonical,
    is_arm,
    label_of,
    target_key,
)
from .arm_panels import ArmPanels, apply_visibility, build_arm_panels, chart_series
from .lesson_panel import LessonPane
from .model import DEFAULTS, GAIN_MODES, MOTOR_FIELDS, Frame, fmt, inputs_from_preset
from .panels import Echo, Panels, build_panels, status_html
from .presets import MotorPreset, preset_by_name
from .scene import ArmScene, Player, RobotView, camera_for, playback_rate
from .worker import CoalescingWorker

if TYPE_CHECKING:
    from ..arm import Robot
    from .arm_runner import ArmRunner, Tick

__all__ = ["Session"]

_log = logging.getLogger("robolab.app")

_LOG_FIELDS = (*MOTOR_FIELDS, "settling_time", "Kp", "Kd", "Ki", "V_max", "step")
_PLAIN_INPUTS = (
    "full",
    "overshoot_pct",
    "controller",
    "gain_mode",
    "d_ratio",
    "p_match",
    "saturation",
    "anti_windup",
)
_ARM_FIELDS = ("arm_settling_time", "gear_ratio")
_SINGLE_KEYS = tuple(DEFAULTS)
_TARGET = re.compile(r"target_\d+")
LIVE_EVERY = 5
"""Animation frames per update of the live readout (6 per second)."""


class Session:
    """The studio of one browser tab.

    ``target`` is a ``viser.ClientHandle`` in the studio (anything with ``.gui``,
    ``.scene`` and ``.atomic()`` works, e.g. a ``ViserServer`` in tests). The handlers
    (:meth:`on_field_text`, :meth:`on_field_slider`, :meth:`on_input`, :meth:`on_preset`,
    :meth:`on_robot`, :meth:`on_arm_input`, :meth:`on_gizmo`, :meth:`on_arm_play`,
    :meth:`on_arm_reset`) are what the widgets call; tests call them the same way, by
    assigning the real widgets' values.

    ``robots`` are the names the robot dropdown offers (default: the catalogue, plus
    ``robot`` itself when it is a user URDF); choosing one loads it by catalogue name only.
    """

    def __init__(
        self,
        target: Any,
        *,
        robot: Robot | None = None,
        values: dict[str, Any] | None = None,
        name: str = "",
        lessons: tuple[Lesson, ...] = (),
        lesson: Lesson | None = None,
        robots: tuple[str, ...] | None = None,
    ) -> None:
        self.target = target
        """Where the GUI and scene live (a ``viser.ClientHandle``)."""
        self.name = name or f"session-{id(self):x}"
        """Name used in thread names and log lines."""
        self.echo = Echo()
        """Marks the studio's own widget assignments (their callbacks skip them)."""
        self.internal_errors: list[str] = []
        """Tracebacks of unexpected exceptions caught in handlers or the worker (a bug)."""
        self._lock = threading.RLock()  # guards _values/_version; RLock: handlers nest
        self._switch_lock = threading.Lock()  # one robot switch at a time
        self._chart_lock = threading.Lock()  # the worker (preview) and runner (live) draw it
        self._values: dict[str, Any] = {**DEFAULTS, **(values or {})}
        self._version = 0
        self._frame_cond = threading.Condition()
        self._frames = 0
        self._pushed_version = -1
        self._last_frame: Frame | None = None
        self._last_good: Frame | None = None
        self._closed = False
        self._user_robot = robot if robot is not None and robot.info.source == "user" else None
        if robot is not None:
            arm_model.remember_robot(robot)
        if robots is None:
            from ..arm import catalogue

            names = tuple(i.name for i in catalogue())
            robots = names if robot is None or robot.name in names else (*names, robot.name)
        self.robot_names: tuple[str, ...] = tuple(robots or ())
        """Names offered in the robot dropdown."""
        if robot is not None:
            self._values["robot"] = robot.name
            if is_arm(robot):
                defaults = arm_defaults(robot)
                self._values.update({k: v for k, v in defaults.items() if k not in (values or {})})
        self.panels: Panels = build_panels(target.gui, self.echo, self._values, self.robot_names)
        self.robot: RobotView | None = None
        """The robot drawn in 3D (None when it could not be drawn)."""
        self.robot_model: Robot | None = None
        """The robot of this session (pinocchio model, joint mapping)."""
        self.player: Player | None = None
        """The step-response animation (single-joint robots)."""
        self.arm_panels: ArmPanels | None = None
        """The arm widgets (multi-joint robots)."""
        self.arm_scene: ArmScene | None = None
        """Goal, gizmo and paths in 3D (multi-joint robots)."""
        self.runner: ArmRunner | None = None
        """The live arm simulation (multi-joint robots)."""
        self._robot_error = ""
        self._arm_frame: ArmFrame | None = None
        self._single_cache: tuple[Any, Frame] | None = None
        self._arm_cache: tuple[Any, ArmFrame] | None = None
        self._live_ticks = 0
        self._live_warnings: list[str] = []
        if robot is not None:
            self._setup_robot(robot)
        self._wire()
        self._apply_visibility()
        self.worker = CoalescingWorker(self._job, name=f"robolab-{self.name}")
        """The session's recompute thread."""
        self.lesson_pane: LessonPane | None = None
        """The lesson pane, when lessons were loaded."""
        if lessons and self.panels.lesson_folder is not None:
            self.lesson_pane = LessonPane(self, self.panels.lesson_folder, lessons, lesson)
        self.worker.wake()

    # -- public state ----------------------------------------------------------------------

    @property
    def frames(self) -> int:
        """Frames pushed to the browser so far (good or not)."""
        with self._frame_cond:
            return self._frames

    @property
    def last_frame(self) -> Frame | None:
        """The frame pushed last."""
        with self._frame_cond:
            return self._last_frame

    @property
    def last_good(self) -> Frame | None:
        """The last frame whose plots were pushed (a stable, fully valid design)."""
        with self._frame_cond:
            return self._last_good

    @property
    def closed(self) -> bool:
        """Whether :meth:`close` ran."""
        return self._closed

    @property
    def arm(self) -> bool:
        """Whether this session shows a multi-joint robot (the arm studio)."""
        return is_arm(self.robot_model)

    @property
    def animation_frames(self) -> int:
        """Arm animation frames pushed by the live simulation so far (0 for one joint)."""
        r = self.runner
        return r.frames if r is not None else 0

    def values(self) -> dict[str, Any]:
        """A copy of the newest recorded inputs."""
        with self._lock:
            return dict(self._values)

    def wait_settled(self, timeout: float = 10.0) -> bool:
        """Block until the newest inputs have been computed and pushed; False on timeout.

        For an arm, the plan pushed is also applied by the live simulation.
        """
        with self._frame_cond:
            ok = self._frame_cond.wait_for(
                lambda: self._closed or self._pushed_version >= self._current_version(),
                timeout,
            )
        r = self.runner
        if ok and r is not None:
            ok = r.idle(timeout)
        return bool(ok)

    def _current_version(self) -> int:
        with self._lock:
            return self._version

    def close(self) -> None:
        """Stop the worker and the animation (the tab closed). Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.worker.close()
        if self.player is not None:
            self.player.close()
        if self.runner is not None:
            self.runner.close()
        with self._frame_cond:
            self._frame_cond.notify_all()

    # -- robot -----------------------------------------------------------------------------

    def _setup_robot(self, robot: Robot) -> None:
        """Draw ``robot`` and build its mode's widgets (called with no robot shown)."""
        from .arm_runner import ArmRunner

        self.robot_model = robot
        self._robot_error = ""
        try:
            self.robot = RobotView(self.target, robot)
        except RobolabError as exc:
            self.robot = None
            self._robot_error = str(exc)
        p = self.panels
        if p.robot_note is not None:
            p.robot_note.content = f"<small>{html.escape(robot.info.description)}</small>"
        if is_arm(robot):
            self.player = None
            self.arm_scene = ArmScene(self.target, robot) if self.robot is not None else None
            labels = self._labels_for(self._values)
            assert p.arm_folder is not None and p.motion_folder is not None
            self.arm_panels = build_arm_panels(
                self.target.gui,
                self.echo,
                self._values,
                robot,
                p.arm_folder,
                p.motion_folder,
                labels,
            )
            self._wire_arm(self.arm_panels)
            for key, h in self.arm_panels.inputs.items():
                p.inputs[key] = h
            for key, f in self.arm_panels.fields.items():
                p.fields[key] = f
            self.runner = ArmRunner(self, name=f"robolab-arm-{self.name}")
            self.runner.on_state = self._on_arm_state
            cam = getattr(self.target, "camera", None)
            if cam is not None:
                with contextlib.suppress(Exception):  # the tab may be gone already
                    pos, look = camera_for(robot)
                    cam.position = pos
                    cam.look_at = look
        elif self.robot is not None:
            self.player = Player(self.robot, on_state=self._on_play_state)

    def _teardown_robot(self) -> None:
        p = self.panels
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        if self.player is not None:
            self.player.close()
            self.player = None
        if self.arm_panels is not None:
            for key in self.arm_panels.inputs:
                p.inputs.pop(key, None)
            for key in self.arm_panels.fields:
                p.fields.pop(key, None)
            self.arm_panels.remove()
            self.arm_panels = None
        if self.arm_scene is not None:
            self.arm_scene.remove()
            self.arm_scene = None
        if self.robot is not None:
            self.robot.remove()
            self.robot = None
        self._arm_frame = None
        self._arm_cache = None
        self._live_warnings = []

    def _load(self, name: str) -> Robot:
        if self._user_robot is not None and name == self._user_robot.name:
            return self._user_robot
        if name not in self.robot_names:
            raise ParameterError(
                f"robot must be one of {', '.join(self.robot_names)} (got {name!r})", "robot"
            )
        return arm_model.robot_by_name(name)

    def switch_robot(self, name: str) -> None:
        """Show robot ``name`` (one of :attr:`robot_names`) instead of the current one.

        The arm's targets start at the new robot's defaults; other settings are kept.
        Raises :class:`~robolab.errors.RobolabError` for a name that is not offered.
        """
        with self._switch_lock:
            if self._closed:
                return
            current = self.robot_model.name if self.robot_model is not None else None
            if name == current:
                return
            robot = self._load(name)  # may take a second (Panda): outside the value lock
            with self._lock:
                self._teardown_robot()
                self._values["robot"] = robot.name
                if is_arm(robot):
                    for k, v in arm_defaults(robot).items():
                        if _TARGET.fullmatch(k) or k not in self._values:
                            self._values[k] = v
                for k in [k for k in self._values if _TARGET.fullmatch(k)]:
                    if int(k.split("_")[1]) > robot.nv:
                        del self._values[k]
                self._values.pop("gizmo_position", None)
                self._values.pop("gizmo_wxyz", None)
                self._setup_robot(robot)
                if self.panels.robot_choice is not None:
                    with self.echo.suppressed():
                        self.panels.robot_choice.value = robot.name
                self._apply_visibility()
                self._bump()

    # -- handlers --------------------------------------------------------------------------

    def _safe(self, fn: Callable[..., None]) -> Callable[..., None]:
        """Wrap a handler so no exception reaches viser's log (a bug is kept and shown)."""

        def run(*args: Any) -> None:
            try:
                fn(*args)
            except Exception as exc:
                self._internal_error("handler", exc)

        return run

    def _internal_error(self, where: str, exc: BaseException) -> None:
        tb = "".join(traceback.format_exception(exc))
        self.internal_errors.append(tb)
        _log.error("robolab %s: internal error in %s: %s", self.name, where, exc)
        try:
            msg = self.panels.messages["result"]
            msg.content = f"⚠ internal error in {where}: {html.escape(str(exc))} (please report it)"
            msg.visible = True
        except Exception:  # the page may be gone already
            pass

    def _bump(self) -> None:
        # Called with self._lock held: record-then-wake, never compute here.
        self._version += 1
        self.worker.wake()

    def on_field_text(self, key: str) -> None:
        """The text box of LogField ``key`` changed: record it, move its slider."""
        self._on_field(key, from_text=True)

    def on_field_slider(self, key: str) -> None:
        """The log slider of LogField ``key`` moved: write 10**position into its box."""
        self._on_field(key, from_text=False)

    def _on_field(self, key: str, from_text: bool) -> None:
        if self.echo.active or self._closed:
            return
        with self._lock:
            fld = self.panels.fields.get(key)
            if fld is None:
                return
            self._values[key] = fld.slider_from_text() if from_text else fld.text_from_slider()
            self._bump()

    def on_input(self, key: str) -> None:
        """A plain input (checkbox, slider, dropdown) changed: record its value."""
        if self.echo.active or self._closed:
            return
        with self._lock:
            self._values[key] = self.panels.inputs[key].value
            if key in ("controller", "gain_mode"):
                self._apply_visibility()
            self._bump()

    def on_preset(self) -> None:
        """A preset was chosen: fill the motor constants and its suggested spec."""
        if self.echo.active or self._closed:
            return
        with self._lock:
            name = self.panels.inputs["preset"].value
            try:
                p = preset_by_name(name)
            except KeyError:
                return  # not one of ours; the dropdown only offers ours
            self._fill_preset(p)
            self._bump()

    def on_robot(self) -> None:
        """The robot dropdown changed: show that robot (a catalogue name, nothing else)."""
        if self.echo.active or self._closed or self.panels.robot_choice is None:
            return
        name = str(self.panels.robot_choice.value)
        try:
            self.switch_robot(name)
        except RobolabError as exc:
            msg = self.panels.messages["robot"]
            msg.content = f"⚠ {html.escape(str(exc), quote=False)}"
            msg.visible = True
            return
        self.panels.messages["robot"].visible = False

    def on_arm_input(self, key: str) -> None:
        """An arm input (dropdown, slider, checkbox, joint target) changed: record it."""
        if self.echo.active or self._closed:
            return
        with self._lock:
            ap = self.arm_panels
            if ap is None or key not in ap.inputs:
                return
            value = ap.inputs[key].value
            if key == "target_mode":
                self._target_mode_changed(value)
            self._values[key] = value
            apply_visibility(ap, self._values)
            self._bump()

    def _target_mode_changed(self, value: Any) -> None:
        # Called with self._lock held. Gizmo mode starts at the current goal; back in joint
        # mode the sliders keep what the gizmo's inverse kinematics put there.
        ap, scene = self.arm_panels, self.arm_scene
        if ap is None:
            return
        try:
            gizmo = canonical("target_mode", value) == "gizmo"
        except KeyError:
            return
        plan = self._arm_frame.plan if self._arm_frame is not None else None
        if gizmo and plan is not None:
            self._values["gizmo_position"] = tuple(float(x) for x in plan.p_goal)
            self._values["gizmo_wxyz"] = arm_model.R_to_quat(plan.R_goal)
            if scene is not None:
                scene.set_gizmo(True, plan.p_goal, plan.R_goal)
        elif not gizmo:
            for j in range(min(ap.robot.nv, arm_model.MAX_JOINTS)):
                k = target_key(j)
                self._values[k] = ap.inputs[k].value
            if scene is not None:
                scene.set_gizmo(False)

    def on_gizmo(self, position: Any, wxyz: Any) -> None:
        """The 3D gizmo moved: record its pose (the worker solves the inverse kinematics)."""
        if self._closed:
            return
        with self._lock:
            if self.arm_panels is None:
                return
            # Recorded as sent; compute_arm checks them (a message, never an exception).
            self._values["gizmo_position"] = tuple(position)
            self._values["gizmo_wxyz"] = tuple(wxyz)
            self._bump()

    def on_design_joint(self) -> None:
        """Load the chosen joint's plant and the arm's spec into the Motor and Specs panels.

        The plant is :func:`robolab.arm.motor_for_joint` at the start configuration with the
        arm's drive (J_l = D_ii(theta), r = 1/N, L = 0), the structure the arm's joint loops
        use and gains from the specs: the Design tab then analyses the loop the
        independent-joint controller runs on that joint (176.4).
        """
        if self.echo.active or self._closed:
            return
        ap = self.arm_panels
        frame = self._arm_frame
        if ap is None:
            return
        name = str(ap.design_joint.value)
        if name not in ap.robot.joint_names:
            return
        plan = frame.plan if frame is not None else None
        if plan is None or plan.robot is not ap.robot:
            msg = self.panels.messages["arm"]
            msg.content = "⚠ fix the arm inputs first: the joint's plant needs its drive"
            msg.visible = True
            return
        from ..arm import motor_for_joint

        j = ap.robot.joint_names.index(name)
        motor = motor_for_joint(ap.robot, j, plan.start, plan.drives[j])
        with self._lock:
            v = dict(self._values)
        settings: dict[str, Any] = {f: fmt(getattr(motor, f)) for f in MOTOR_FIELDS}
        settings["overshoot_pct"] = float(v.get("arm_overshoot_pct", 5.0))
        settings["settling_time"] = str(v.get("arm_settling_time", "0.2"))
        settings["controller"] = str(v.get("ij_structure", "PD")).upper()
        settings["gain_mode"] = GAIN_MODES[0]
        settings["full"] = True
        self.apply(settings)
        self.panels.preset_note.content = (
            f"<small>Joint {html.escape(name)!s} of {html.escape(ap.robot.name)}: its drive "
            f"(N = {plan.drives[j].gear_ratio:g}, J_m, B_m, K_t, K_b, R) with J_l = D_ii(θ) = "
            f"{motor.J_l:.4g} kg m² at home, L = 0 (176.1, 176.5-176.8).</small>"
        )

    def on_arm_play(self) -> None:
        """Play or pause the arm's live simulation."""
        r = self.runner
        if r is None:
            return
        if not r.toggle() and r.failure:
            self._on_arm_state(False, r.failure)

    def on_arm_reset(self) -> None:
        """Put the arm back at home, time 0 (clears a divergence)."""
        r = self.runner
        if r is None:
            return
        self._live_warnings = []
        r.reset()
        # The preview of the current plan is what Play will run again: show it.
        frame = self._arm_frame
        if frame is not None:
            with self.target.atomic():
                self._show_preview(frame)
                self.panels.messages["target"].visible = bool(frame.errors.get("target"))

    def _fill_preset(self, p: MotorPreset) -> None:
        # Called with self._lock held.
        self._values["preset"] = p.key
        values = inputs_from_preset(p.key)
        for f in MOTOR_FIELDS:
            text = values[f]
            self.panels.fields[f].set(text)
            self._values[f] = text
        pct = values["overshoot_pct"]
        ts = values["settling_time"]
        with self.echo.suppressed():
            self.panels.inputs["overshoot_pct"].value = pct
        self.panels.fields["settling_time"].set(ts)
        self._values["overshoot_pct"] = pct
        self._values["settling_time"] = ts
        self.panels.preset_note.content = f"<small>{html.escape(p.source)}</small>"

    def apply(self, settings: Mapping[str, Any]) -> None:
        """Set several inputs at once, as a lesson step or "Show me" does.

        Keys are the session's input names (``robolab.lessons.SETTABLE``); ``robot`` is
        applied first (it rebuilds the arm panels), then ``preset`` (it fills the motor and
        spec), then the other keys. Arm choices may be given by key (``"computed_torque"``)
        or label. The widgets show the new values and one recomputation follows.
        """
        if self._closed:
            return
        unknown = [k for k in settings if k not in SETTABLE]
        if unknown:
            raise ParameterError(f"unknown studio input(s): {', '.join(map(repr, unknown))}")
        if "robot" in settings:
            self.switch_robot(str(settings["robot"]))
        arm_keys = [k for k in settings if k in ARM_INPUTS]
        if arm_keys and self.arm_panels is None:
            raise ParameterError(
                f"arm input(s) {', '.join(map(repr, arm_keys))} need a robot with two or more "
                "joints (set robot first)"
            )
        with self._lock:
            if "preset" in settings:
                p = preset_by_name(str(settings["preset"]))
                with self.echo.suppressed():
                    self.panels.inputs["preset"].value = p.name
                self._fill_preset(p)
            for key, value in settings.items():
                if key in _LOG_FIELDS or key in _ARM_FIELDS:
                    text = value if isinstance(value, str) else fmt(float(value))
                    self.panels.fields[key].set(text)
                    self._values[key] = text
                elif key in _PLAIN_INPUTS:
                    handle = self.panels.inputs[key]
                    with self.echo.suppressed():
                        handle.value = value
                    self._values[key] = handle.value
                elif key in ARM_INPUTS:
                    ap = self.arm_panels
                    assert ap is not None
                    if key not in ap.inputs:
                        raise ParameterError(
                            f"{key!r} is not an input of {ap.robot.name!r} ({ap.robot.nv} joints)",
                            key,
                        )
                    if key in arm_model.CHOICES:
                        try:
                            value = label_of(key, value)
                        except KeyError:
                            raise ParameterError(f"{key} cannot be {value!r}", key) from None
                    if key == "target_mode":
                        self._target_mode_changed(value)
                    with self.echo.suppressed():
                        ap.inputs[key].value = value
                    self._values[key] = value
            if self.arm_panels is not None:
                apply_visibility(self.arm_panels, self._values)
            self._apply_visibility()
            self._bump()

    def on_play(self) -> None:
        """Play or pause the 3D arm."""
        if self.player is not None:
            self.player.toggle()

    def on_loop(self) -> None:
        """Loop checkbox changed."""
        if self.player is not None:
            self.player.set_loop(bool(self.panels.loop.value))

    def _on_play_state(self, playing: bool) -> None:
        with contextlib.suppress(Exception):
            self.panels.play.label = "Pause" if playing else "Play step response"

    def _on_arm_state(self, playing: bool, failure: str) -> None:
        ap = self.arm_panels
        if ap is None:
            return
        with contextlib.suppress(Exception):  # the page may be gone
            ap.play.label = "Pause" if playing else "Play"
            ap.play.icon = viser_icon("pause" if playing else "play")
            ap.play.disabled = bool(failure)

    def _apply_visibility(self) -> None:
        v = self._values
        ctrl = str(v.get("controller"))
        manual = str(v.get("gain_mode")) == GAIN_MODES[1]
        f = self.panels.fields
        f["Kd"].visible = ctrl in ("PD", "PID")
        f["Ki"].visible = ctrl == "PID"
        for k in ("Kp", "Kd", "Ki"):
            f[k].disabled = not manual
        self.panels.inputs["d_ratio"].visible = ctrl == "PID" and not manual
        self.panels.inputs["p_match"].visible = ctrl == "P" and not manual
        arm = self.arm
        p = self.panels
        for h in (p.arm_folder, p.motion_folder, p.single_note):
            if h is not None:
                h.visible = arm
        p.extra["multi_hint"].visible = not arm
        for h in (p.play, p.loop, p.anim_note):
            h.visible = not arm
        self._order_folders(arm)

    def _order_folders(self, arm: bool) -> None:
        # An arm student works in 3D arm and Controller first; the single-joint design
        # (Specs, Motor, Simulation) follows. Folder order is a viser prop: reassigning it
        # moves the folder in the page without rebuilding anything.
        folders = self.panels.extra.get("folders")
        if not folders:
            return
        base = self.panels.extra.setdefault(
            "folder_orders", {k: h.order for k, h in folders.items()}
        )
        first = min(base.values())
        want = {"3d": first, "controller": first + 0.01} if arm else {}
        for k, h in folders.items():
            o = want.get(k, base[k] + (1.0 if arm else 0.0))
            if h.order != o:
                h.order = o

    def _wire(self) -> None:
        p = self.panels
        for key in _LOG_FIELDS:
            fld = p.fields[key]
            fld.text.on_update(self._safe(lambda _e, k=key: self.on_field_text(k)))
            fld.slider.on_update(self._safe(lambda _e, k=key: self.on_field_slider(k)))
        for key in _PLAIN_INPUTS:
            p.inputs[key].on_update(self._safe(lambda _e, k=key: self.on_input(k)))
        p.inputs["preset"].on_update(self._safe(lambda _e: self.on_preset()))
        p.play.on_click(self._safe(lambda _e: self.on_play()))
        p.loop.on_update(self._safe(lambda _e: self.on_loop()))
        if p.robot_choice is not None:
            p.robot_choice.on_update(self._safe(lambda _e: self.on_robot()))

    def _wire_arm(self, ap: ArmPanels) -> None:
        for key, h in ap.inputs.items():
            h.on_update(self._safe(lambda _e, k=key: self.on_arm_input(k)))
        for key, fld in ap.fields.items():
            fld.text.on_update(self._safe(lambda _e, k=key: self.on_field_text(k)))
            fld.slider.on_update(self._safe(lambda _e, k=key: self.on_field_slider(k)))
        ap.design_joint.on_update(self._safe(lambda _e: self.on_design_joint()))
        ap.play.on_click(self._safe(lambda _e: self.on_arm_play()))
        ap.reset.on_click(self._safe(lambda _e: self.on_arm_reset()))
        apply_visibility(ap, self._values)
        scene = self.arm_scene
        if scene is not None:

            def gizmo(event: Any) -> None:
                g = event.target
                self.on_gizmo(g.position, g.wxyz)

            scene.gizmo.on_update(self._safe(gizmo))
            scene.set_gizmo(arm_model.is_gizmo_mode(self._values.get("target_mode")))

    # -- worker ----------------------------------------------------------------------------

    def _job(self) -> None:
        if self._closed:
            return
        with self._lock:
            snap = dict(self._values)
            version = self._version
            robot = self.robot_model
        try:
            frame = self._compute(snap, robot)
        except Exception as exc:
            self._internal_error("compute", exc)
            frame = Frame(errors={"result": f"internal error: {exc}"})
        if self._closed:
            return
        try:
            self._push(frame, snap)
        except Exception as exc:
            if not self._closed:
                self._internal_error("push", exc)
        with self._frame_cond:
            self._frames += 1
            self._pushed_version = max(self._pushed_version, version)
            self._last_frame = frame
            if frame.stable and frame.step is not None and not frame.errors:
                self._last_good = frame
            self._frame_cond.notify_all()

    def _compute(self, snap: dict[str, Any], robot: Robot | None) -> Frame:
        # Each part is recomputed only when its own inputs changed: a drag of the single-joint
        # overshoot does not re-run the arm preview, and a joint target does not re-run the
        # root locus.
        key = tuple((k, repr(snap.get(k))) for k in _SINGLE_KEYS)
        cached = self._single_cache
        if cached is not None and cached[0] == key:
            single = cached[1]
        else:
            single = model.compute_single(snap)
            self._single_cache = (key, single)
        if not is_arm(robot):
            return single
        assert robot is not None
        akey = arm_key(snap, robot)
        acached = self._arm_cache
        if acached is not None and acached[0] == akey:
            armf = acached[1]
        else:
            # The plan first (milliseconds), so the live arm follows at once; then the preview.
            quick = arm_model.compute_arm(snap, robot, preview=False)
            runner = self.runner
            if quick.plan is not None and runner is not None and self.robot_model is robot:
                runner.submit(quick.plan)
            armf = arm_model.preview_arm(quick)
            self._arm_cache = (akey, armf)
        return replace(single, arm=armf)

    def _push(self, frame: Frame, snap: dict[str, Any]) -> None:
        p = self.panels
        with self._lock:
            # Designed gains go into the (disabled) manual boxes, so switching to manual
            # keeps the current numbers. Only while still in "from specs" mode.
            from_specs = str(self._values.get("gain_mode")) == GAIN_MODES[0]
            if frame.gain_text and from_specs:
                for k, text in frame.gain_text.items():
                    self._values[k] = text
                    p.fields[k].set(text)
        with self.target.atomic():
            arm_errors = frame.arm.errors if frame.arm is not None else {}
            for name, handle in p.messages.items():
                msg = frame.errors.get(name, "") or arm_errors.get(name, "")
                if name == "robot" and not msg and self._robot_error:
                    msg = self._robot_error
                if name == "result" and not msg and frame.errors and frame.analysis is None:
                    msg = "fix the input marked ⚠; the plots show the last good design"
                if name == "target" and not msg and self.runner is not None:
                    msg = self.runner.failure
                if name == "target" and not msg and frame.arm is not None and frame.arm.failure:
                    msg = f"the preview of this move: {frame.arm.failure}"
                handle.content = f"⚠ {html.escape(msg, quote=False)}" if msg else ""
                handle.visible = bool(msg)
            if frame.motor_md:
                p.motor_readout.content = frame.motor_md
            if frame.spec_md:
                p.spec_readout.content = frame.spec_md
            if frame.gains_md:
                p.gains_readout.content = frame.gains_md
            if frame.analysis is not None:
                p.result.content = frame.result_md
            if frame.locus is not None:
                p.locus.figure = frame.locus  # type: ignore[assignment]
            for handle, pd in (
                (p.step, frame.step),
                (p.voltage, frame.voltage),
                (p.disturbance, frame.disturbance),
            ):
                if pd is not None:
                    handle.data = pd.data
            if frame.arm is not None:
                self._push_arm(frame.arm, snap)
            elif frame.link_angle is not None:
                t, angle = frame.link_angle
                rate = playback_rate(float(t[-1]))
                p.anim_note.content = (
                    f"<small>Link angle r θ(t); plays at {self._speed_text(rate)}.</small>"
                )
                if self.player is not None:
                    self.player.set_track(t, angle)
                if self.robot is not None:
                    self.robot.show_setpoint(frame.setpoint)
            elif self._robot_error:
                p.anim_note.content = f"⚠ {html.escape(self._robot_error)}"
            diverged = frame.arm is not None and bool(frame.arm.failure)
            bad = bool(frame.errors or arm_errors or diverged)
            state = "error" if bad else "ready"
            note = "" if frame.stable or frame.analysis is None else "unstable design"
            if frame.arm is not None and frame.arm.failure:
                note = "the preview diverged"
            if self.lesson_pane is not None:
                self.lesson_pane.update(frame, snap)
            p.status.content = status_html(state, self.frames + 1, self.robot is not None, note)

    def _push_arm(self, af: ArmFrame, snap: dict[str, Any]) -> None:
        ap = self.arm_panels
        if ap is None or (af.plan is not None and af.plan.robot is not ap.robot):
            return  # computed for the robot shown before a switch
        self._arm_frame = af
        if af.controller_md:
            ap.controller_readout.content = af.controller_md
        if af.inertia_md:
            ap.inertia_readout.content = af.inertia_md
        if af.plan is not None:
            ap.result.content = af.result_md
            scene = self.arm_scene
            gizmo = arm_model.is_gizmo_mode(snap.get("target_mode"))
            if scene is not None:
                scene.show_goal(af.plan.p_goal)
                if gizmo and snap.get("gizmo_position") is None:
                    # Gizmo mode chosen before any plan existed: start it at the goal.
                    with self._lock:
                        self._values.setdefault(
                            "gizmo_position", tuple(float(x) for x in af.plan.p_goal)
                        )
                        self._values.setdefault("gizmo_wxyz", arm_model.R_to_quat(af.plan.R_goal))
                    scene.set_gizmo(True, af.plan.p_goal, af.plan.R_goal)
                elif scene.gizmo.visible != gizmo:
                    scene.set_gizmo(gizmo)
            if gizmo:
                # The sliders show the joint target the inverse kinematics found.
                with self.echo.suppressed():
                    for j in range(min(ap.robot.nv, arm_model.MAX_JOINTS)):
                        _unit, f = arm_model.target_unit(ap.robot, j)
                        h = ap.inputs[target_key(j)]
                        v = float(af.plan.theta_goal[j]) / f
                        h.value = min(max(round(v, 3), h.min), h.max)
            r = self.runner
            if r is not None and r.fresh:
                self._show_preview(af)

    def _show_preview(self, af: ArmFrame) -> None:
        if af.plot is not None:
            self._set_chart(af.plot, af.labels)
        scene = self.arm_scene
        if scene is not None and af.desired_path is not None:
            scene.set_desired(af.desired_path)
            scene.set_trail(np.zeros((0, 3)))
        ap = self.arm_panels
        if ap is not None and af.plan is not None:
            ap.live.content = _live_md(0.0, None, af.names.get("min_manipulability"), False, ap, [])

    def _labels_for(self, values: Mapping[str, Any]) -> tuple[str, ...]:
        robot = self.robot_model
        if robot is None:
            return ()
        from ..arm import Cartesian

        try:
            kind = canonical("arm_controller", values.get("arm_controller"))
        except KeyError:
            kind = "independent_joint"
        labels = Cartesian().task_axes(robot) if kind == "cartesian" else robot.joint_names
        return arm_model.error_labels(kind, labels)

    def _set_chart(self, data: tuple[np.ndarray, ...], labels: tuple[str, ...]) -> None:
        """Show ``data`` in the tracking-error chart, rebuilding it if its series changed."""
        ap = self.arm_panels
        if ap is None or not labels or len(data) != len(labels) + 1:
            return
        with self._chart_lock:
            if labels != ap.chart_labels:
                # uPlot's series are fixed when the chart is made: a new chart in the same
                # place (same folder and order) replaces the old one.
                old = ap.chart
                order = old.order
                with self.panels.motion_folder:  # type: ignore[union-attr]
                    new = self.target.gui.add_uplot(
                        data,
                        chart_series(labels),
                        title=old.title,
                        scales=old.scales,
                        aspect=old.aspect,
                        order=order,
                    )
                old.remove()
                ap.handles[ap.handles.index(old)] = new
                ap.chart = new
                ap.chart_labels = labels
            else:
                ap.chart.data = data

    # -- live arm (runner thread) ----------------------------------------------------------

    def push_tick(self, tick: Tick) -> None:
        """Show one animation frame of the live simulation (called on the runner's thread).

        Never takes the session's value lock: the worker may hold it while it closes this
        runner (robot switch), and ``close`` joins the runner's thread.
        """
        view, scene, ap = self.robot, self.arm_scene, self.arm_panels
        if self._closed or ap is None:
            return
        self._live_ticks += 1
        if tick.warnings:
            # Design notes are in the preview already; the live readout lists run events
            # (saturation, joint limits, singularity).
            known = set(self._arm_frame.warnings) if self._arm_frame is not None else set()
            fresh = [w for w in tick.warnings if w not in known]
            self._live_warnings = [*self._live_warnings, *fresh][-4:]
        with self.target.atomic():
            if view is not None:
                view.set_theta(tick.theta)
            if scene is not None:
                if tick.desired is not None:
                    scene.set_desired(tick.desired)
                if tick.trail is not None:
                    scene.set_trail(tick.trail)
            if tick.chart is not None:
                self._set_chart(tick.chart, tick.labels)
            if tick.effective_inertia is not None:
                ap.inertia_live.content = _inertia_live_md(ap.robot, tick)
            live_due = self._live_ticks % LIVE_EVERY == 0 or not tick.playing or tick.warnings
            if live_due:
                ap.live.content = _live_md(
                    tick.t,
                    tick.error,
                    tick.manipulability,
                    tick.near_singular,
                    ap,
                    self._live_warnings,
                )
            if tick.failure:
                msg = self.panels.messages["target"]
                msg.content = f"⚠ {html.escape(tick.failure, quote=False)} Press Reset."
                msg.visible = True

    @staticmethod
    def _speed_text(rate: float) -> str:
        if abs(rate - 1.0) < 0.05:
            return "real time"
        if rate < 1.0:
            return f"1/{1.0 / rate:.3g} speed (slowed down)"
        return f"{rate:.3g}x speed"


def viser_icon(name: str) -> Any:
    """The viser icon for the arm's Play button."""
    import viser

    return viser.Icon.PLAYER_PAUSE if name == "pause" else viser.Icon.PLAYER_PLAY


def _live_md(
    t: float,
    error: np.ndarray | None,
    w: float | None,
    near: bool,
    ap: ArmPanels,
    warnings: list[str],
) -> str:
    thr = ap.robot.info.singularity_warning
    err = "–"
    if error is not None and error.size and np.all(np.isfinite(error)):
        err = f"{float(np.max(np.abs(error))):.3g}"
    w_txt = f"{w:.3g}" if w is not None and math.isfinite(w) else "–"
    lines = [f"t = {t:.2f} s · largest |e| = {err} · manipulability w = {w_txt}"]
    if near:
        lines.append(
            f"\n⚠ **singularity ahead**: w = {w_txt} < {thr:g}, the Jacobian is losing rank"
        )
    elif w is not None and math.isfinite(w) and w < 2 * thr:
        lines.append(f"\n⚠ approaching a singularity (w = {w_txt}, warning level {thr:g})")
    for msg in warnings:
        lines.append(f"\n<small>⚠ {html.escape(msg, quote=False)}</small>")
    return "\n".join(lines)


def _inertia_live_md(robot: Robot, tick: Tick) -> str:
    J = tick.effective_inertia
    assert J is not None
    cells = ", ".join(
        f"{html.escape(n)} {v:.4g}" for n, v in zip(robot.joint_names, J, strict=True)
    )
    return f"<small>Now, at t = {tick.t:.2f} s: {cells} kg m²</small>"
