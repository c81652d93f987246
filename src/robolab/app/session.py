"""One student's studio: the panes of one browser tab, its inputs and its worker.

The path of a slider event (ARCHITECTURE.md): the browser sends the value (at most every
50 ms); viser stores it on the handle and runs the pane's callback on its thread pool; the
callback calls :meth:`Session.record`, which stores the value under the session lock,
bumps the version and wakes the session's :class:`~robolab.app.worker.CoalescingWorker`.
The worker snapshots the newest inputs, computes one frame (:class:`~robolab.app.frames.
FrameMaker`, pure), asks every pane for its part of it (pure) and lets each pane push what
changed, all in one ``atomic()`` block. Wakes that arrive during a computation collapse
into one more run with the newest values, so a drag never queues stale work and its final
value is the one shown. Each session has its own worker thread, so a slow session does not
hold up others.

The session composes panes (:mod:`robolab.app.panes`) and knows nothing pane-specific: it
owns the inputs, their version, the robot and the worker.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import traceback
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

import viser

from ..errors import ParameterError
from ..inputs import ARM_INPUTS, INPUTS, check, joint_of, label_of
from ..lessons import SETTABLE, Lesson
from . import callbacks
from . import format as fm
from .arm_plan import arm_defaults, is_arm, remember_robot, robot_by_name
from .frames import FrameMaker
from .layout import DEFAULT_VIEWPORT, layout_for
from .model import DEFAULTS, Frame
from .panes import Context, Pane
from .panes.arm import ArmPane
from .panes.controller import ControllerPane
from .panes.lesson import LessonPane
from .panes.motor import MotorPane
from .panes.plots import PlotsPane
from .panes.result import ResultPane
from .panes.robot import RobotPane
from .panes.scene3d import Scene3DPane
from .panes.share import SharePane, apply_design
from .panes.simulation import SimulationPane
from .panes.specs import SpecsPane
from .panes.status import StatusPane
from .panes.view import ViewPane
from .send import send_at_once
from .widgets import Echo, Panels
from .worker import CoalescingWorker

if TYPE_CHECKING:
    from ..arm import Robot
    from ..classroom import Design
    from .classlink import ClassLink

__all__ = ["Session"]

_log = logging.getLogger("robolab.app")

_FOLDERS = (
    "specs_folder",
    "controller_folder",
    "motor_folder",
    "simulation_folder",
    "arm3d_folder",
)
_ARM_FIRST = ("arm3d_folder", "controller_folder")


class Session:
    """The studio of one browser tab.

    ``target`` is a ``viser.ClientHandle`` in the studio (anything with ``.gui``,
    ``.scene`` and ``.atomic()`` works, e.g. a ``ViserServer`` in tests). Widgets call the
    panes' handlers; tests do the same by assigning the real widgets' values.

    ``robots`` are the names the robot dropdown offers (default: the catalogue, plus
    ``robot`` itself when it is a user URDF); choosing one loads it by catalogue name only.
    ``classroom`` links the session to the class directory (the student's name, Share and
    Open, the dashboard's snapshot), under ``seat`` = (session key, student number) when the
    studio claimed one; ``design`` is a shared design to start from. ``alive`` says whether
    the tab is still connected: a tab closed while its studio is built stops the build
    before the robot's meshes (the expensive part).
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
        classroom: ClassLink | None = None,
        seat: tuple[str, int] | None = None,
        design: Design | None = None,
        alive: Callable[[], bool] | None = None,
    ) -> None:
        self.target = target
        """Where the GUI and scene live (a ``viser.ClientHandle``)."""
        self.name = name or f"session-{id(self):x}"
        """Name used in thread names and log lines."""
        self.echo = Echo()
        """Marks the studio's own widget assignments (their callbacks skip them)."""
        self.panels = Panels()
        """Every widget of the session, by name (the panes register theirs)."""
        self.internal_errors: list[str] = []
        """Tracebacks of unexpected exceptions caught in handlers or the worker (a bug)."""
        self._lock = threading.RLock()  # guards _values/_version; RLock: handlers nest
        self._switch_lock = threading.Lock()  # one robot switch at a time
        self._values: dict[str, Any] = {**DEFAULTS, **(values or {})}
        self._version = 0
        self._frame_cond = threading.Condition()
        self._frames = 0
        self._pushed_version = -1
        self._last_frame: Frame | None = None
        self._last_good: Frame | None = None
        self._parts: dict[str, Any] = {}
        self._repush = False  # a robot switch rebuilt widgets: push every part in full
        self._closed = False
        self._maker = FrameMaker()
        self._user_robot = robot if robot is not None and robot.info.source == "user" else None
        if robot is not None:
            remember_robot(robot)
        if robots is None:
            from ..arm import catalogue

            names = tuple(i.name for i in catalogue())
            robots = names if robot is None or robot.name in names else (*names, robot.name)
        self.robot_names: tuple[str, ...] = tuple(robots or ())
        """Names offered in the robot dropdown."""
        self.robot_model: Robot | None = None
        """The robot of this session (pinocchio model, joint mapping)."""
        if robot is not None:
            self._values["robot"] = robot.name
            if is_arm(robot):
                defaults = arm_defaults(robot)
                self._values.update({k: v for k, v in defaults.items() if k not in (values or {})})
        self._panes: dict[str, Pane] = {}
        self._alive = alive or (lambda: True)
        self._seat = seat
        # Before any widget exists: the inputs' handlers run where their events arrive.
        callbacks.install(getattr(target, "gui", None))
        send_at_once(target)  # a tab's frames leave as soon as they are pushed
        self._build(robot, lessons, lesson, classroom)
        self.worker = CoalescingWorker(self._job, name=f"robolab-{self.name}")
        if not self._alive():
            self.close()
            return
        """The session's recompute thread."""
        if lesson is not None and "lesson" in self._panes:
            self.pane("lesson").open(lesson)
        if design is not None:
            apply_design(self, design)
        self.worker.wake()

    def _build(
        self,
        robot: Robot | None,
        lessons: tuple[Lesson, ...],
        lesson: Lesson | None,
        classroom: ClassLink | None,
    ) -> None:
        # The page, top to bottom: the panes are built in this order on the left panel, then
        # the Design panel on the right.
        gui, v = self.gui, self._values
        self._add(StatusPane(self))
        lesson_folder = gui.add_folder(
            "Lesson", expand_by_default=lesson is not None, visible=False
        )
        self.panels.add("lesson_folder", lesson_folder)
        self._add(RobotPane(self, self.robot_names, str(v.get("robot") or "")))
        self._add(SpecsPane(self, v))
        # Met / not met right under the spec sliders, so the Design panel's height is the
        # root locus's and the step response's (issue 15: both on screen at 1366x768).
        with self.panels.add("result_folder", gui.add_folder("Result")):
            self._add(ResultPane(self))
        self._add(ControllerPane(self, v))
        self._add(MotorPane(self, v))
        self._add(SimulationPane(self, v))
        scene = self._add(Scene3DPane(self))
        view = self._add(ViewPane(self, v))  # the View folder last; its script on top
        view.html.order = self.panels.status.order + 0.001
        panel = gui.add_panel()
        with panel.add_tab("Design", viser.Icon.CHART_DOTS):
            self._add(PlotsPane(self, v))
        self.panels.add("design_panel", panel)
        # Docked for the window a page starts with (robolab shot's); the view pane fits the
        # panels and the charts to the student's window once the page reports it.
        first = layout_for(DEFAULT_VIEWPORT, bool(v.get("present")))
        gui.main_panel.dock_left()
        gui.main_panel.set_width(first.left_width)
        panel.dock_right()
        panel.set_width(first.right_width)
        self.pane("plots").apply_layout(first)
        self._add(ArmPane(self))
        if lessons:
            self._add(LessonPane(self, lesson_folder, lessons))
        if classroom is not None:
            key, number = self._seat or classroom.new_session()
            share = self._add(SharePane(self, classroom, key, number))
            # Right under the status line, above the lesson (folders keep their order).
            share.folder.order = (self.panels.status.order + lesson_folder.order) / 2
        if robot is not None and self._alive():
            self._set_robot(robot)
        else:
            scene.set_robot(None)

    def _add(self, pane: Any) -> Any:
        self._panes[pane.key] = pane
        return pane

    # -- what panes may ask (robolab.app.panes.Host) -----------------------------------------

    @property
    def gui(self) -> viser.GuiApi:
        """The session's GUI (``target.gui``)."""
        return self.target.gui

    def pane(self, key: str) -> Any:
        """The pane named ``key`` ("specs", "arm", "lesson", ...); KeyError when absent."""
        return self._panes[key]

    def safe(self, fn: Callable[..., None], *, inline: bool = False) -> Callable[..., None]:
        """Wrap a handler so no exception reaches viser's log (a bug is kept and shown).

        ``inline``: the handler never blocks (it records a value), so a browser event runs it
        on viser's event loop at once instead of on viser's thread pool
        (:mod:`robolab.app.callbacks`)."""

        def run(*args: Any) -> None:
            if self._closed:
                return
            try:
                fn(*args)
            except Exception as exc:
                self.internal_error("handler", exc)

        return callbacks.inline(run) if inline else run

    def internal_error(self, where: str, exc: BaseException) -> None:
        """Keep the traceback of an unexpected exception and show it in the Result panel."""
        tb = "".join(traceback.format_exception(exc))
        self.internal_errors.append(tb)
        _log.error("robolab %s: internal error in %s: %s", self.name, where, exc)
        try:
            msg = self.panels.messages["result"]
            msg.content = f"⚠ internal error in {where}: {fm.esc(str(exc))} (please report it)"
            msg.visible = True
        except Exception:  # the page may be gone already
            pass

    def record(self, key: str, value: Any) -> None:
        """Record the newest value of input ``key`` and wake the worker (never computes)."""
        if self._closed:
            return
        with self._lock:
            self._values[key] = value
            self._changed()
            self._bump()

    def _changed(self) -> None:
        # Called with self._lock held: panes that show or hide widgets by the inputs do it
        # now, before the frame (a PD choice shows K_D at once).
        values = self._values
        for pane in self._panes.values():
            hook = getattr(pane, "inputs_changed", None)
            if hook is not None:
                hook(values)

    def refresh(self) -> None:
        """Compute and push one more frame from the same inputs (a pane's state changed)."""
        if self._closed:
            return
        with self._lock:
            self._bump()

    def set_quiet(self, key: str, value: Any, *, expect: Any = ...) -> bool:
        """Record ``value`` for ``key`` without a recomputation (what the studio wrote back
        into a widget itself: designed gains, the gizmo's start pose). With ``expect``, only
        while ``key`` still holds ``expect`` (a frame writing back what it computed must not
        overwrite what the student typed since its inputs were read). Whether it was
        recorded."""
        with self._lock:
            if expect is not ... and self._values.get(key) != expect:
                return False
            self._values[key] = value
            return True

    def values(self) -> dict[str, Any]:
        """A copy of the newest recorded inputs."""
        with self._lock:
            return dict(self._values)

    def _bump(self) -> None:
        # Called with self._lock held: record-then-wake, never compute here.
        self._version += 1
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

    def wait_settled(self, timeout: float = 10.0) -> bool:
        """Block until the newest inputs have been computed and pushed; False on timeout.

        For an arm, the plan pushed is also applied by the live simulation.
        """
        with self._frame_cond:
            ok = self._frame_cond.wait_for(
                lambda: self._closed or self._pushed_version >= self._current_version(),
                timeout,
            )
        runner = getattr(self._panes.get("arm"), "runner", None)
        if ok and runner is not None:
            ok = runner.idle(timeout)
        return bool(ok)

    def _current_version(self) -> int:
        with self._lock:
            return self._version

    def close(self) -> None:
        """Stop the worker and every pane's threads (the tab closed). Idempotent."""
        if self._closed:
            return
        self._closed = True
        self.worker.close()
        for pane in self._panes.values():
            with contextlib.suppress(Exception):  # the page may be gone
                pane.close()
        with self._frame_cond:
            self._frame_cond.notify_all()

    # -- robot -----------------------------------------------------------------------------

    def _set_robot(self, robot: Robot) -> None:
        """Show ``robot`` (called with no robot shown)."""
        self.robot_model = robot
        scene = self.pane("scene")
        scene.set_robot(robot)
        self.pane("arm").set_robot(robot, drawn=scene.robot is not None)
        self._arrange(is_arm(robot))

    def _arrange(self, arm: bool) -> None:
        # An arm student works in 3D arm and Controller first; the single-joint design
        # (Specs, Motor, Simulation) follows. Folder order is a viser prop: reassigning it
        # moves the folder in the page without rebuilding anything.
        h = self.panels.handles
        base = h.setdefault("folder_orders", {k: h[k].order for k in _FOLDERS})
        first = min(base.values())
        want = {k: first + 0.01 * i for i, k in enumerate(_ARM_FIRST)} if arm else {}
        for k in _FOLDERS:
            o = want.get(k, base[k] + (1.0 if arm else 0.0))
            if h[k].order != o:
                h[k].order = o

    def _load(self, name: str) -> Robot:
        if self._user_robot is not None and name == self._user_robot.name:
            return self._user_robot
        if name not in self.robot_names:
            raise ParameterError(
                f"robot must be one of {', '.join(self.robot_names)} (got {name!r})", "robot"
            )
        return robot_by_name(name)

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
                self.pane("arm").clear()
                self.pane("scene").clear()
                self._maker.forget_arm()
                self._values["robot"] = robot.name
                if is_arm(robot):
                    for k, v in arm_defaults(robot).items():
                        if joint_of(k) is not None or k not in self._values:
                            self._values[k] = v
                for k in list(self._values):
                    j = joint_of(k)
                    if j is not None and j >= robot.nv:
                        del self._values[k]
                self._values.pop("gizmo_position", None)
                self._values.pop("gizmo_wxyz", None)
                self._set_robot(robot)
                self.pane("robot").show(robot.name)
                self._repush = True
                self._bump()

    # -- inputs from lessons, presets, tools -------------------------------------------------

    def apply(self, settings: Mapping[str, Any]) -> None:
        """Set several inputs at once, as a lesson step or "Show me" does.

        Keys are the session's input names (``robolab.lessons.SETTABLE``); ``robot`` is
        applied first (it rebuilds the arm panels), then ``preset`` (it fills the motor and
        spec), then the other keys. Choices may be given by key or label. Values are checked
        against the input table (:func:`robolab.inputs.check`) first; a refused value raises
        :class:`~robolab.errors.ParameterError` and nothing changes. The widgets show the
        new values and one recomputation follows.
        """
        if self._closed:
            return
        unknown = [k for k in settings if k not in SETTABLE]
        if unknown:
            raise ParameterError(f"unknown studio input(s): {', '.join(map(repr, unknown))}")
        if "robot" in settings:
            self.switch_robot(str(settings["robot"]))
        arm_keys = [k for k in settings if k in ARM_INPUTS]
        if arm_keys and not self.arm:
            raise ParameterError(
                f"arm input(s) {', '.join(map(repr, arm_keys))} need a robot with two or more "
                "joints (set robot first)"
            )
        p = self.panels
        with self._lock:
            todo: dict[str, Any] = {}
            if "preset" in settings:
                preset = check("preset", settings["preset"])
                todo.update(self.pane("motor").fill(preset))
            for key, value in settings.items():
                if key in ("robot", "preset"):
                    continue
                if key not in p.fields and key not in p.inputs:
                    raise ParameterError(f"{key!r} is not an input of this studio's robot", key)
                if key in p.fields:
                    # Text fields keep what was given (the panel explains a bad number);
                    # numbers are written as the studio writes them.
                    todo[key] = value if isinstance(value, str) else fm.fmt(float(value))
                else:
                    todo[key] = check(key, value, robot=self.robot_model)
            for key, value in todo.items():
                self._show_input(key, value)
            self._changed()
            self._bump()

    def _show_input(self, key: str, value: Any) -> None:
        # Called with self._lock held: the widget shows ``value``, the inputs record it.
        p = self.panels
        if key == "preset":  # the Motor pane's fill() has shown it; the inputs keep its key
            self._values[key] = value
            return
        if key in p.fields:
            p.fields[key].set(str(value))
            self._values[key] = str(value)
            return
        handle = p.inputs.get(key)
        if handle is None:  # a preset's value for an input this studio does not show
            self._values[key] = value
            return
        row = INPUTS.get(key)
        if row is not None and row.kind == "choice" and row.choices:
            value = label_of(key, value)
        if key == "target_mode":
            self.pane("arm").target_mode_changed(value)
        with self.echo.suppressed():
            handle.value = value
        self._values[key] = handle.value

    # -- worker ----------------------------------------------------------------------------

    def _early(self, part: Any) -> None:
        for pane in self._panes.values():
            hook = getattr(pane, "early", None)
            if hook is not None:
                hook(part)

    def _job(self) -> None:
        if self._closed:
            return
        with self._lock:
            snap = dict(self._values)
            version = self._version
            robot = self.robot_model
            if self._repush:
                self._repush, self._parts = False, {}
        try:
            frame = self._maker.compute(snap, robot, self._early)
        except Exception as exc:
            self.internal_error("compute", exc)
            frame = Frame(errors={"result": f"internal error: {exc}"})
        if self._closed:
            return
        scene = self.pane("scene")
        ctx = Context(
            frame_no=self.frames + 1,
            robot=robot,
            robot_drawn=scene.robot is not None,
            robot_error=scene.error,
        )
        try:
            parts = {k: pane.view(frame, snap, ctx) for k, pane in self._panes.items()}
            with self.target.atomic():
                for k, pane in self._panes.items():
                    pane.push(parts[k], self._parts.get(k))
            self._parts = parts
        except Exception as exc:
            if not self._closed:
                self.internal_error("push", exc)
        with self._frame_cond:
            self._frames += 1
            self._pushed_version = max(self._pushed_version, version)
            self._last_frame = frame
            if frame.stable and frame.step is not None and not frame.errors:
                self._last_good = frame
            self._frame_cond.notify_all()
