"""The lesson pane: a lesson's steps beside the studio (``robolab serve --lesson ID``).

Opening a step applies its ``set`` block to the session; after every recomputation the
step's check is evaluated on :func:`robolab.lessons.namespace` of the frame (the safe check
language of :mod:`robolab.lessons.checks`, never ``eval``); "Show me" applies the step's
``solution`` block. The lesson content comes from the instructor's ``lessons/`` folder,
never from the browser: a student only picks among the lessons loaded at start-up.
"""

from __future__ import annotations

import html
import threading
from typing import TYPE_CHECKING, Any

import viser

from ..lessons import Lesson, namespace
from ..lessons.checks import CheckError

if TYPE_CHECKING:
    from .model import Frame
    from .session import Session

__all__ = ["NO_LESSON", "LessonPane"]

NO_LESSON = "(none: free design)"
"""Dropdown entry that closes the lesson."""


class LessonPane:
    """Lesson chooser, step text, Back / Next / Show me, and the step's check result."""

    def __init__(
        self,
        session: Session,
        folder: viser.GuiFolderHandle,
        lessons: tuple[Lesson, ...],
        initial: Lesson | None = None,
    ) -> None:
        self._session = session
        self._lessons = {lesson.title: lesson for lesson in lessons}
        self._lock = threading.Lock()  # guards lesson/step against overlapping callbacks
        self.lesson: Lesson | None = None
        """The open lesson."""
        self.step = 0
        """Index of the open step."""
        self.passed = False
        """Whether the open step's check passes on the newest frame."""
        gui = session.target.gui
        folder.visible = True
        if initial is not None:
            folder.expand_by_default = True
        with folder:
            self.choose = gui.add_dropdown(
                "Lesson",
                (NO_LESSON, *self._lessons),
                initial_value=initial.title if initial is not None else NO_LESSON,
            )
            self.heading = gui.add_markdown("")
            self.body = gui.add_markdown("")
            self.state = gui.add_markdown("")
            self.back = gui.add_button("◀ Back")
            self.next = gui.add_button("Next ▶")
            self.show_me = gui.add_button("Show me")
        self.choose.on_update(session._safe(lambda _e: self._on_choose()))
        self.back.on_click(session._safe(lambda _e: self.go(self.step - 1)))
        self.next.on_click(session._safe(lambda _e: self.go(self.step + 1)))
        self.show_me.on_click(session._safe(lambda _e: self.solve()))
        self.open(initial)

    def _on_choose(self) -> None:
        self.open(self._lessons.get(self.choose.value))

    def open(self, lesson: Lesson | None) -> None:
        """Open ``lesson`` at its first step (None: close the lesson)."""
        with self._lock:
            self.lesson = lesson
            self.step = 0
        self._show_step(apply=True)

    def go(self, index: int) -> None:
        """Open step ``index`` (clamped to the lesson) and apply its settings."""
        with self._lock:
            if self.lesson is None:
                return
            self.step = max(0, min(index, len(self.lesson.steps) - 1))
        self._show_step(apply=True)

    def solve(self) -> None:
        """Apply the open step's solution ("Show me")."""
        with self._lock:
            lesson, i = self.lesson, self.step
        if lesson is not None and lesson.steps[i].solution:
            self._session.apply(dict(lesson.steps[i].solution))

    def _show_step(self, *, apply: bool) -> None:
        with self._lock:
            lesson, i = self.lesson, self.step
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
            self._session.apply(dict(step.settings))

    def update(self, frame: Frame, values: dict[str, Any]) -> None:
        """Evaluate the open step's check on ``frame`` (called by the session's worker)."""
        with self._lock:
            lesson, i = self.lesson, self.step
        if lesson is None or lesson.steps[i].check is None:
            self.passed = False
            return
        step = lesson.steps[i]
        arm = frame.arm.names if frame.arm is not None else None
        ns = namespace(values, frame.motor, frame.spec, frame.gains, frame.analysis, arm)
        try:
            ok = step.check.passes(ns)  # type: ignore[union-attr]
        except CheckError as exc:
            self.passed = False
            self.state.content = f"⚠ {html.escape(str(exc))}"
            return
        self.passed = ok
        if ok:
            last = i == len(lesson.steps) - 1
            self.state.content = "✓ **Done.** " + (
                "That was the last step." if last else "Go on with *Next*."
            )
        else:
            hint = f" Hint: {html.escape(step.hint)}" if step.hint else ""
            self.state.content = f"<small>Not yet.{hint}</small>"
