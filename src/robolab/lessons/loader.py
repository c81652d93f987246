"""Load the lessons of a folder: every ``NN-name.md`` but ``README.md``.

A lesson file looks like::

    +++
    id = "pd-zero"
    title = "The PD zero"
    order = 4
    summary = "Why the PD design overshoots more than its spec."
    equations = ["176.30", "176.32", "176.33"]
    +++
    Intro paragraph(s), with math such as $K(s) = K_D s + K_p$.

    ## Design PD from the specs
    Try this: ...

    ```set
    controller = "PD"
    ```

    ```check
    controller == "PD" and result.overshoot > 0.12
    ```

    Hint: the zero sits at -K_p/K_D.

:mod:`robolab.lessons.parser` reads one file (Markdown parsed with markdown-it, math typeset
by :mod:`robolab.lessons.mathml`); this module reads a folder. One bad file does not stop the
others: :func:`load_lessons_report` returns the lessons that loaded and a ``file:line``
problem for each file that did not, :func:`load_lessons` the lessons alone. Problems and the
lessons' warnings (``Lesson.warnings``: math shown as code, ...) are also logged on the
``robolab.lessons`` logger.
"""

from __future__ import annotations

import logging
import os
import re
from pathlib import Path

from .model import Lesson
from .parser import parse_lesson_file
from .problems import LessonError, LessonProblem, LessonReport

__all__ = [
    "LessonError",
    "default_lesson_dir",
    "find_lesson",
    "lesson_files",
    "load_lesson",
    "load_lessons",
    "load_lessons_report",
]

log = logging.getLogger("robolab.lessons")

_ID_LINE = re.compile(r"^\s*id\s*=")


def default_lesson_dir() -> Path:
    """The ``lessons/`` folder: $ROBOLAB_LESSONS, else the one beside ``src/`` in the checkout."""
    env = os.environ.get("ROBOLAB_LESSONS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "lessons"


def load_lesson(path: Path | str) -> Lesson:
    """Parse one lesson file; :class:`LessonError` (``file:line: ...``) if it is malformed."""
    return parse_lesson_file(path)[0]


def lesson_files(directory: Path | str) -> list[Path]:
    """The lesson files of ``directory``: ``*.md`` but ``README.md``, sorted by name."""
    d = Path(directory)
    return [p for p in sorted(d.glob("*.md")) if p.name != "README.md" and p.is_file()]


def _id_line(path: Path) -> int:
    try:
        for n, line in enumerate(path.read_text(encoding="utf-8").split("\n"), start=1):
            if _ID_LINE.match(line):
                return n
    except (OSError, UnicodeDecodeError):  # pragma: no cover - it was just read
        pass
    return 0


def load_lessons_report(directory: Path | str | None = None) -> LessonReport:
    """The lessons of ``directory`` (default :func:`default_lesson_dir`) that load, sorted
    by order then id, and a problem per file that does not (a second file with an id
    already seen, in name order, is a problem too). A missing folder gives no lessons."""
    d = Path(directory) if directory is not None else default_lesson_dir()
    if not d.is_dir():
        return LessonReport((), ())
    lessons: list[Lesson] = []
    problems: list[LessonProblem] = []
    seen: dict[str, Path] = {}
    for path in lesson_files(d):
        try:
            lesson = load_lesson(path)
        except LessonError as exc:
            problems.append(exc.problem())
            continue
        if lesson.id in seen:
            problems.append(
                LessonProblem(
                    path,
                    _id_line(path),
                    f"duplicate lesson id {lesson.id!r} (also in {seen[lesson.id].name}); "
                    "this file is not loaded",
                )
            )
            continue
        seen[lesson.id] = path
        lessons.append(lesson)
    for problem in problems:
        log.warning("lesson not loaded: %s", problem)
    for lesson in lessons:
        for warning in lesson.warnings:
            log.warning("lesson warning: %s", warning)
    return LessonReport(
        tuple(sorted(lessons, key=lambda lesson: (lesson.order, lesson.id))), tuple(problems)
    )


def load_lessons(directory: Path | str | None = None) -> tuple[Lesson, ...]:
    """The lessons of ``directory`` that load (see :func:`load_lessons_report`)."""
    return load_lessons_report(directory).lessons


def find_lesson(lesson_id: str, lessons: tuple[Lesson, ...] | None = None) -> Lesson:
    """The lesson with ``lesson_id``, or LessonError listing the ids that exist."""
    pool = load_lessons() if lessons is None else lessons
    for lesson in pool:
        if lesson.id == lesson_id:
            return lesson
    known = ", ".join(lesson.id for lesson in pool) or "none"
    raise LessonError(f"no lesson {lesson_id!r}; lessons: {known}")
