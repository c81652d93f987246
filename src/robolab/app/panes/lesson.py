"""The lesson pane: a lesson's steps beside the studio (``robolab serve --lesson ID``).

Opening a step applies its ``set`` block to the session; after every recomputation the
step's check is evaluated on :func:`robolab.lessons.namespace` of the frame (the safe check
language of :mod:`robolab.lessons.checks`, never ``eval``) in the pane's pure view; "Show
me" applies the step's ``solution`` block. The lesson content comes from the instructor's
``lessons/`` folder, never from the browser: a student only picks among the lessons loaded
at start-up. A check that cannot be evaluated, or a solution that does not fit the robot
shown, is a message in the pane, never an internal error.
"""

from __future__ import annotations

import html
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import viser

from ...errors import RobolabError
from ...lessons import Lesson, namespace
from ..model import Frame
from . import Context, Host, changed

__all__ = ["NO_LESSON", "LessonPane", "LessonPart", "check_state"]

NO_LESSON = "(none: free design)"
"""Dropdown entry that closes the lesson."""


@dataclass(frozen=True)
class LessonPart:
    """The open step's check result."""

    state: str | None
    """The check line ("✓ Done", "Not yet", a message); None: no checked step open."""
    passed: bool
    """Whether the open step's check passes on this frame."""
    step: tuple[str, int, int] = ("", 0, 0)
    """(lesson id, step index, times opened) the state is for: a step just opened always
    shows its state."""


def check_state(
    lesson: Lesson | None, i: int, frame: Frame, inputs: Mapping[str, Any], opened: int = 0
) -> LessonPart:
    """Evaluate step ``i`` of ``lesson`` on ``frame`` (pure); ``opened`` counts how often a
    step was opened (a reopened step shows its state again)."""
    if lesson is None:
        return LessonPart(None, False)
    step = lesson.steps[i]
    check = step.check
    if check is None:
        return LessonPart(None, False)
    key = (lesson.id, i, opened)
    arm = frame.arm.names if frame.arm is not None else None
    try:
        ns = namespace(inputs, frame.motor, frame.spec, frame.gains, frame.analysis, arm)
        ok = check.passes(ns)
    except (RobolabError, ArithmeticError) as exc:
        # A check over values the studio accepts but the maths cannot reach (a spec beyond
        # the analysis' range): the step is not done, and the student reads why.
        return LessonPart(f"⚠ {html.escape(str(exc))}", False, key)
    if ok:
        last = i == len(lesson.steps) - 1
        return LessonPart(
            "✓ **Done.** " + ("That was the last step." if last else "Go on with *Next*."),
            True,
            key,
        )
    hint = f" Hint: {html.escape(step.hint)}" if step.hint else ""
    return LessonPart(f"<small>Not yet.{hint}</small>", False, key)


class LessonPane:
    """Lesson chooser, step text, Back / Next / Show me, and the step's check result."""

    key = "lesson"

    def __init__(
        self, host: Host, folder: viser.GuiFolderHandle, lessons: tuple[Lesson, ...]
    ) -> None:
        self._host = host
        self._lessons = {lesson.title: lesson for lesson in lessons}
        self._lock = threading.Lock()  # guards lesson/step against overlapping callbacks
        self.lesson: Lesson | None = None
        """The open lesson."""
        self.step = 0
        """Index of the open step."""
        self.passed = False
        """Whether the open step's check passes on the newest frame."""
        self._opened = 0
        gui = host.gui
        self.folder = folder
        folder.visible = True
        with folder:
            self.choose = gui.add_dropdown(
                "Lesson", (NO_LESSON, *self._lessons), initial_value=NO_LESSON
            )
            self.heading = gui.add_markdown("")
            self.body = gui.add_markdown("")
            self.state = gui.add_markdown("")
            self.back = gui.add_button("◀ Back")
            self.next = gui.add_button("Next ▶")
            self.show_me = gui.add_button("Show me")
        self.choose.on_update(host.safe(lambda _e: self._on_choose()))
        self.back.on_click(host.safe(lambda _e: self.go(self.step - 1)))
        self.next.on_click(host.safe(lambda _e: self.go(self.step + 1)))
        self.show_me.on_click(host.safe(lambda _e: self.solve()))

    def _on_choose(self) -> None:
        if not self._host.echo.active:
            self.open(self._lessons.get(self.choose.value))

    def open(self, lesson: Lesson | None) -> None:
        """Open ``lesson`` at its first step (None: close the lesson)."""
        with self._lock:
            self.lesson = lesson
            self.step = 0
        if lesson is not None and self.choose.value != lesson.title:
            with self._host.echo.suppressed():
                self.choose.value = lesson.title  # type: ignore[misc]
        self._show_step(apply=True)

    def resume(self, lesson_id: str | None, step: int) -> None:
        """Show lesson ``lesson_id`` at ``step`` without applying its settings (a shared
        design or a returning student brings the inputs); an unknown id closes the lesson."""
        lesson = next((x for x in self._lessons.values() if x.id == lesson_id), None)
        with self._lock:
            self.lesson = lesson
            self.step = 0 if lesson is None else max(0, min(int(step), len(lesson.steps) - 1))
        with self._host.echo.suppressed():
            self.choose.value = lesson.title if lesson is not None else NO_LESSON  # type: ignore[misc]
        self._show_step(apply=False)

    def go(self, index: int) -> None:
        """Open step ``index`` (clamped to the lesson) and apply its settings."""
        with self._lock:
            if self.lesson is None:
                return
            self.step = max(0, min(index, len(self.lesson.steps) - 1))
        self._show_step(apply=True)

    def solve(self) -> None:
        """Apply the open step's solution ("Show me"); a solution that does not fit the
        studio as it is (an arm input with a single-joint robot) says so in the pane."""
        with self._lock:
            lesson, i = self.lesson, self.step
        if lesson is None or not lesson.steps[i].solution:
            return
        try:
            self._host.apply(dict(lesson.steps[i].solution))
        except RobolabError as exc:
            self.state.content = f"⚠ {html.escape(str(exc))}"

    def _show_step(self, *, apply: bool) -> None:
        with self._lock:
            lesson, i = self.lesson, self.step
            self._opened += 1
        visible = lesson is not None
        for h in (self.back, self.next, self.show_me, self.state):
            h.visible = visible
        if lesson is None:
            self.heading.content = "<small>Pick a lesson to be guided through chapter 176.</small>"
            self.body.content = ""
            return
        step = lesson.steps[i]
        intro = f"{lesson.intro}\n\n" if i == 0 and lesson.intro else ""
        self.heading.content = (
            f"**{html.escape(lesson.title)}** · step {i + 1} of {len(lesson.steps)}: "
            f"*{html.escape(step.title)}*"
        )
        self.body.content = intro + step.body
        self.back.disabled = i == 0
        self.next.disabled = i == len(lesson.steps) - 1
        self.show_me.visible = bool(step.solution)
        self.state.content = "" if step.check is not None else "<small>Reading step.</small>"
        if apply and step.settings:
            try:
                self._host.apply(dict(step.settings))
            except RobolabError as exc:
                self.state.content = f"⚠ {html.escape(str(exc))}"
        else:
            # A step without settings still needs a frame: its check is evaluated on it,
            # and the dashboard and the student's saved progress learn the new step.
            self._host.refresh()

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> LessonPart:
        with self._lock:
            lesson, i, opened = self.lesson, self.step, self._opened
        return check_state(lesson, i, frame, inputs, opened)

    def push(self, part: LessonPart, previous: LessonPart | None) -> None:
        self.passed = part.passed
        new_step = previous is None or part.step != previous.step
        if part.state is not None and (new_step or changed(part, previous, "state")):
            self.state.content = part.state

    def close(self) -> None:
        pass
