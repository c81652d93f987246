"""The lesson pane in a session: steps apply their settings, "Show me" solves the check."""

from __future__ import annotations

import pytest
import viser

from robolab.app.panes.lesson import NO_LESSON
from robolab.app.session import Session
from robolab.inputs import canonical
from robolab.lessons import find_lesson, load_lessons

LESSONS = load_lessons()
CHOICES = ("arm_controller", "ct_mode", "cart_inverse", "position_error", "target_mode", "path")


def test_lessons_exist() -> None:
    """The repository's lessons/ folder loads (the replay test below needs them)."""
    assert len(LESSONS) >= 1


@pytest.mark.parametrize("lesson_id", [lesson.id for lesson in LESSONS])
def test_every_step_solution_passes_its_check(server: viser.ViserServer, lesson_id: str) -> None:
    """Replaying each step's settings then its "Show me" solution makes its check pass."""
    lesson = find_lesson(lesson_id, LESSONS)
    s = Session(server, robot=None, name=lesson_id, lessons=LESSONS, lesson=lesson)
    try:
        pane = s.pane("lesson")
        assert pane is not None and pane.lesson is lesson
        for i, step in enumerate(lesson.steps):
            pane.go(i)
            assert s.wait_settled(60)
            for key, value in step.settings.items():
                got = s.values()[key]
                if key in CHOICES:  # arm choices are stored as the dropdown's label
                    assert canonical(key, got) == canonical(key, value)
                else:
                    assert got == value or float(got) == pytest.approx(value) or key == "preset"
            if step.check is None:
                continue
            if step.solution:
                pane.solve()
                assert s.wait_settled(60)
            assert pane.passed, (lesson_id, i, step.title, s.last_frame.errors)
            assert "Done" in pane.state.content
        assert s.internal_errors == []
    finally:
        s.close()


def test_choosing_no_lesson_closes_the_pane(server: viser.ViserServer) -> None:
    """The dropdown's first entry closes the lesson; picking one opens its first step."""
    s = Session(server, robot=None, lessons=LESSONS)
    try:
        pane = s.pane("lesson")
        assert pane is not None and pane.lesson is None
        pane.choose.value = LESSONS[0].title
        assert pane.lesson is LESSONS[0] and pane.step == 0
        assert LESSONS[0].steps[0].title in pane.heading.content
        pane.choose.value = NO_LESSON
        assert pane.lesson is None and not pane.next.visible
        assert s.wait_settled(60)
        assert s.internal_errors == []
    finally:
        s.close()
