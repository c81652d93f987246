"""The student's name, "Share" and "Open": a design as a short code or a JSON file.

- The name (default "Student 7") is what the instructor's dashboard shows and what keeps
  a student's progress: typing a name the class directory knows continues the lesson and
  the design where that student left off.
- "Share" stores the complete design (every input, robot, lesson step) in the class
  directory under a short code (``K7F-29Q``) and offers it as a JSON file; "Open" takes a
  code or a file. Bad codes and bad files (truncated, wrong version, hostile values, 10 MB of
  junk) get a message and change nothing (:meth:`robolab.classroom.Design.from_json`).
- Every frame's snapshot (gains, poles, met / not met, lesson step) goes to the dashboard
  through :class:`robolab.app.classlink.ClassLink` (written by its publisher thread, built
  there too: a frame only hands over a closure).
"""

from __future__ import annotations

import contextlib
import html
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ...errors import RobolabError
from ..classlink import design_file_name
from ..model import Frame
from . import Context, Host

if TYPE_CHECKING:
    from ...classroom import Design, Snapshot
    from ..classlink import ClassLink

__all__ = ["SharePane", "SharePart", "apply_design", "snapshot_of"]


@dataclass(frozen=True)
class SharePart:
    """What the dashboard learns of this frame (kept to build the snapshot lazily)."""

    frame: Frame
    """The frame."""
    inputs: Mapping[str, Any]
    """The inputs it was computed from."""


def _met(frame: Frame) -> tuple[bool | None, bool | None]:
    a, spec = frame.analysis, frame.spec
    if a is None or spec is None:
        return None, None
    if not a.stable:
        return False, False
    m = a.metrics
    os_ok = math.isfinite(m.overshoot) and m.overshoot <= spec.overshoot * (1 + 1e-9)
    ts_ok = math.isfinite(m.settling_time) and m.settling_time <= spec.settling_time * (1 + 1e-9)
    return os_ok, ts_ok


def snapshot_of(
    key: str,
    name: str,
    frame: Frame,
    inputs: Mapping[str, Any],
    lesson: tuple[str | None, str, int, int],
    design: str,
) -> Snapshot:
    """The dashboard's row of one frame (pure): gains, poles, marks, lesson state."""
    from ...classroom import Snapshot

    lesson_id, title, step, passed = lesson
    g, a, spec = frame.gains, frame.analysis, frame.spec
    os_ok, ts_ok = _met(frame)
    arm = frame.arm
    controller = str(inputs.get("controller", ""))
    if arm is not None and arm.names.get("controller"):
        controller = str(arm.names["controller"])
    return Snapshot(
        session_key=key,
        name=name,
        lesson_id=lesson_id,
        lesson_title=title,
        step=step,
        checks_passed=passed,
        robot=str(inputs.get("robot")) if inputs.get("robot") else None,
        controller=controller,
        gains=None if g is None else (float(g.Kp), float(g.Kd), float(g.Ki)),
        overshoot_met=os_ok,
        settling_met=ts_ok,
        poles=() if a is None else tuple((float(p.real), float(p.imag)) for p in a.poles),
        spec_region=None if spec is None else (float(spec.zeta), float(spec.sigma)),
        design=design,
    )


def apply_design(host: Host, design: Design) -> None:
    """Show ``design`` in a session: the lesson step first (its settings are not applied
    again), then the robot and every input it shows, so the frame is the one that was shared
    (the same text in every box, the same slider values: the same gains, poles and metrics)."""
    with contextlib.suppress(KeyError):
        host.pane("lesson").resume(design.lesson_id, design.step)
    settings = dict(design.inputs)
    if design.robot is not None:
        host.apply({"robot": design.robot})
    shown = set(host.panels.fields) | set(host.panels.inputs) | {"preset"}
    host.apply({k: v for k, v in settings.items() if k in shown})
    for k in ("gizmo_position", "gizmo_wxyz"):
        v = getattr(design, k)
        if v is not None:
            host.set_quiet(k, v)
    host.refresh()


class SharePane:
    """The Class folder: name, Share, Open (code or file), and the dashboard's snapshot."""

    key = "share"

    def __init__(self, host: Host, link: ClassLink, session_key: str, number: int) -> None:
        from ...classroom import default_name

        gui, p = host.gui, host.panels
        self._host = host
        self._link = link
        self.session_key = session_key
        """This session's key in the class directory."""
        self.name = default_name(number)
        """The student's display name."""
        self.named = False
        """Whether the student typed the name (only then is their progress kept)."""
        self._lesson_state: tuple[Any, ...] | None = None
        self._passed: set[tuple[str, int]] = set()
        self.folder = p.add(
            "class_folder", gui.add_folder("You and the class", expand_by_default=False)
        )
        with self.folder:
            self.message = p.message(gui, "class")
            self.name_box = p.add(
                "name",
                gui.add_text(
                    "Your name",
                    self.name,
                    hint="What the instructor's dashboard shows. Type the name you used "
                    "before to continue where you left off.",
                ),
            )
            self.share = p.add("share", gui.add_button("Share this design"))
            self.code = p.add("share_code", gui.add_markdown(""))
            self.code_box = p.add("open_code", gui.add_text("Open a code", "", hint="e.g. K7F-29Q"))
            self.open_button = p.add("open", gui.add_button("Open"))
            self.upload = p.add(
                "open_file", gui.add_upload_button("Open a design file", mime_type=".json")
            )
        self.name_box.on_update(host.safe(lambda _e: self.on_name()))
        self.share.on_click(host.safe(lambda _e: self.on_share()))
        self.open_button.on_click(host.safe(lambda _e: self.on_open_code()))
        self.upload.on_upload(host.safe(lambda _e: self.on_open_file()))

    # -- messages -------------------------------------------------------------------------

    def _say(self, text: str, *, warning: bool = False) -> None:
        self.message.content = ("⚠ " if warning else "") + html.escape(text, quote=False)
        self.message.visible = bool(text)

    # -- name -----------------------------------------------------------------------------

    def on_name(self) -> None:
        """The student typed a name: use it (sanitised); continue a known student's work."""
        from ...classroom import sanitise_name

        h = self._host
        if h.echo.active:
            return
        try:
            name = sanitise_name(self.name_box.value)
        except RobolabError as exc:
            self._say(str(exc), warning=True)
            return
        self.name = name
        self.named = True
        if name != self.name_box.value:
            with h.echo.suppressed():
                self.name_box.value = name
        progress = self._link.progress(name)
        if progress is not None and (progress.design is not None or progress.lesson_id):
            self._resume(progress)
            self._say(f"Welcome back, {name}: your last design and lesson step are restored.")
        else:
            self._say("")
        h.refresh()  # one more frame: the dashboard gets the new name

    def _resume(self, progress: Any) -> None:
        if progress.design is not None:
            self.load(progress.design)
        elif progress.lesson_id:
            self._resume_lesson(progress.lesson_id, progress.step)

    def _resume_lesson(self, lesson_id: str | None, step: int) -> None:
        with contextlib.suppress(KeyError):
            self._host.pane("lesson").resume(lesson_id, step)

    # -- share / open ---------------------------------------------------------------------

    def design(self) -> Design:
        """This session's design now (its inputs, robot, lesson step)."""
        from ...classroom import design_from_values

        lesson_id, _title, step, _passed = self._lesson()
        return design_from_values(self._host.values(), lesson_id, step)

    def on_share(self) -> None:
        """Store the design under a new code (with a class directory) and offer the file."""
        try:
            design = self.design()
        except RobolabError as exc:
            self._say(f"fix the inputs marked ⚠ before sharing: {exc}", warning=True)
            return
        text = design.to_json()
        if self._link.enabled:
            code = self._link.save_design(design)
            self.code.content = f"Share code: **{html.escape(code)}** (the file is downloading too)"
        else:
            self.code.content = "The design file is downloading (no class directory: no code)."
        target = self._host.target
        send = getattr(target, "send_file_download", None)
        if send is not None:
            send(design_file_name(design.title), text.encode("utf-8"))
        self._say("")

    def on_open_code(self) -> None:
        """Open the design of the typed code."""
        try:
            design = self._link.load_design(str(self.code_box.value))
        except RobolabError as exc:
            self._say(str(exc), warning=True)
            return
        self.load(design)
        self._say(f"Opened design {html.escape(str(self.code_box.value).strip().upper())}.")

    def on_open_file(self) -> None:
        """Open an uploaded design file (checked as hostile data first)."""
        from ...classroom import Design

        f = self.upload.value
        try:
            design = Design.from_json(f.content, robots=getattr(self._host, "robot_names", None))
        except RobolabError as exc:
            self._say(f"cannot open {f.name!r}: {exc}", warning=True)
            return
        self.load(design)
        self._say(f"Opened {f.name!r}.")

    def load(self, design: Design) -> None:
        """Show ``design`` (see :func:`apply_design`)."""
        apply_design(self._host, design)

    # -- frames ---------------------------------------------------------------------------

    def _lesson(self) -> tuple[str | None, str, int, int]:
        try:
            pane = self._host.pane("lesson")
        except KeyError:
            return (None, "", 0, 0)
        lesson = pane.lesson
        if lesson is None:
            return (None, "", 0, 0)
        passed = sum(1 for lid, _i in self._passed if lid == lesson.id)
        return (lesson.id, lesson.title, pane.step, passed)

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> SharePart:
        return SharePart(frame, inputs)

    def push(self, part: SharePart, previous: SharePart | None) -> None:
        link = self._link
        if not link.enabled:
            return
        lesson_id, _title, step, _n = self._lesson()
        try:
            passed = bool(self._host.pane("lesson").passed)
        except KeyError:
            passed = False
        if passed and lesson_id is not None:
            self._passed.add((lesson_id, step))
        lesson = self._lesson()
        state = (lesson_id, step, passed, self.name)
        urgent = state != self._lesson_state
        self._lesson_state = state
        key, name, values = self.session_key, self.name, dict(part.inputs)

        def design() -> Design | None:
            from ...classroom import design_from_values

            try:
                return design_from_values(values, lesson[0], lesson[2])
            except RobolabError:
                return None  # an input the student is still typing: keep the last design

        def snapshot() -> Snapshot:
            d = design()
            text = d.to_json(compact=True) if d else ""
            return snapshot_of(key, name, part.frame, values, lesson, text)

        def progress() -> tuple[str, str | None, int, bool, Design | None]:
            return (name, lesson_id, step, passed, design())

        # Only a name the student gave is kept (a default "Student 7" is nobody's).
        link.publish_lazy(key, snapshot, progress if self.named else None, urgent=urgent)

    def close(self) -> None:
        self._link.leave(self.session_key)
