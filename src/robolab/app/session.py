"""One student's studio: panels, plots and 3D scene on one browser tab, and its worker.

The path of a slider event (architecture.md): the browser sends the value (at most every
50 ms); viser stores it on the handle and runs our callback on its thread pool; the
callback records the newest value under the session lock and wakes the session's
:class:`~robolab.app.worker.CoalescingWorker`. The worker snapshots the newest values,
runs :func:`robolab.app.model.compute` (pure), and pushes readouts, messages and plots in
one ``atomic()`` block. Wakes that arrive during a computation collapse into one more run
with the newest values, so a drag never queues stale work and its final value is the one
shown. Each session has its own worker thread, so a slow session does not hold up others.
"""

from __future__ import annotations

import contextlib
import html
import logging
import threading
import traceback
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from ..errors import ParameterError, RobolabError
from ..lessons import Lesson
from . import model
from .lesson_panel import LessonPane
from .model import DEFAULTS, GAIN_MODES, MOTOR_FIELDS, Frame, fmt
from .panels import Echo, Panels, build_panels, status_html
from .presets import MotorPreset, preset_by_name
from .scene import Player, RobotView, playback_rate
from .worker import CoalescingWorker

if TYPE_CHECKING:
    from ..arm import Robot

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


class Session:
    """The studio of one browser tab.

    ``target`` is a ``viser.ClientHandle`` in the studio (anything with ``.gui``,
    ``.scene`` and ``.atomic()`` works, e.g. a ``ViserServer`` in tests). The handlers
    (:meth:`on_field_text`, :meth:`on_field_slider`, :meth:`on_input`, :meth:`on_preset`)
    are what the widgets call; tests call them the same way, by assigning the real
    widgets' values.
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
        self._values: dict[str, Any] = {**DEFAULTS, **(values or {})}
        self._version = 0
        self._frame_cond = threading.Condition()
        self._frames = 0
        self._pushed_version = -1
        self._last_frame: Frame | None = None
        self._last_good: Frame | None = None
        self._closed = False
        self.panels: Panels = build_panels(target.gui, self.echo, self._values)
        self.robot: RobotView | None = None
        self.player: Player | None = None
        self._robot_error = ""
        if robot is not None:
            try:
                self.robot = RobotView(target, robot)
                self.player = Player(self.robot, on_state=self._on_play_state)
            except RobolabError as exc:
                self._robot_error = str(exc)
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

    def values(self) -> dict[str, Any]:
        """A copy of the newest recorded inputs."""
        with self._lock:
            return dict(self._values)

    def wait_settled(self, timeout: float = 10.0) -> bool:
        """Block until the newest inputs have been computed and pushed; False on timeout."""
        with self._frame_cond:
            return self._frame_cond.wait_for(
                lambda: self._closed or self._pushed_version >= self._current_version(),
                timeout,
            )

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
        with self._frame_cond:
            self._frame_cond.notify_all()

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
        if self.echo.active or self._closed:
            return
        with self._lock:
            self._values[key] = self.panels.fields[key].slider_from_text()
            self._bump()

    def on_field_slider(self, key: str) -> None:
        """The log slider of LogField ``key`` moved: write 10**position into its box."""
        if self.echo.active or self._closed:
            return
        with self._lock:
            self._values[key] = self.panels.fields[key].text_from_slider()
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

    def _fill_preset(self, p: MotorPreset) -> None:
        # Called with self._lock held.
        self._values["preset"] = p.key
        for f in MOTOR_FIELDS:
            text = fmt(getattr(p, f))
            self.panels.fields[f].set(text)
            self._values[f] = text
        pct = round(100.0 * p.overshoot, 3)
        ts = fmt(p.settling_time)
        with self.echo.suppressed():
            self.panels.inputs["overshoot_pct"].value = pct
        self.panels.fields["settling_time"].set(ts)
        self._values["overshoot_pct"] = pct
        self._values["settling_time"] = ts
        self.panels.preset_note.content = f"<small>{html.escape(p.source)}</small>"

    def apply(self, settings: Mapping[str, Any]) -> None:
        """Set several inputs at once, as a lesson step or "Show me" does.

        Keys are the session's input names (``robolab.lessons.SETTABLE``); ``preset`` is
        applied first (it fills the motor and spec), the other keys override it. The
        widgets show the new values and one recomputation follows.
        """
        if self._closed:
            return
        unknown = [k for k in settings if k != "preset" and k not in _LOG_FIELDS + _PLAIN_INPUTS]
        if unknown:
            raise ParameterError(f"unknown studio input(s): {', '.join(map(repr, unknown))}")
        with self._lock:
            if "preset" in settings:
                p = preset_by_name(str(settings["preset"]))
                with self.echo.suppressed():
                    self.panels.inputs["preset"].value = p.name
                self._fill_preset(p)
            for key, value in settings.items():
                if key in _LOG_FIELDS:
                    text = value if isinstance(value, str) else fmt(float(value))
                    self.panels.fields[key].set(text)
                    self._values[key] = text
                elif key in _PLAIN_INPUTS:
                    handle = self.panels.inputs[key]
                    with self.echo.suppressed():
                        handle.value = value
                    self._values[key] = handle.value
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

    # -- worker ----------------------------------------------------------------------------

    def _job(self) -> None:
        if self._closed:
            return
        with self._lock:
            snap = dict(self._values)
            version = self._version
        try:
            frame = model.compute(snap)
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
            for name, handle in p.messages.items():
                msg = frame.errors.get(name, "")
                if name == "result" and not msg and frame.errors and frame.analysis is None:
                    msg = "fix the input marked ⚠; the plots show the last good design"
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
            if frame.link_angle is not None:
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
            state = "error" if frame.errors else "ready"
            note = "" if frame.stable or frame.analysis is None else "unstable design"
            if self.lesson_pane is not None:
                self.lesson_pane.update(frame, snap)
            p.status.content = status_html(state, self.frames + 1, self.robot is not None, note)

    @staticmethod
    def _speed_text(rate: float) -> str:
        if abs(rate - 1.0) < 0.05:
            return "real time"
        if rate < 1.0:
            return f"1/{1.0 / rate:.3g} speed (slowed down)"
        return f"{rate:.3g}x speed"
