"""What can be wrong with a lesson file, located as ``file:line``.

:class:`LessonError` is raised for one file that cannot be loaded (or an unknown lesson id);
:class:`LessonProblem` is the same finding as data, so :func:`robolab.lessons.load_lessons_report`
and ``robolab lessons --check`` can collect them all and still serve the good lessons.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from ..errors import RobolabError
from .model import Lesson

__all__ = ["LessonError", "LessonProblem", "LessonReport"]


class LessonError(RobolabError):
    """A lesson file is malformed, or a lesson id is unknown.

    ``path`` and ``line`` (1-based; 0 when not about one line) locate the problem; the
    message reads ``NAME:LINE: detail`` with the file's name.
    """

    def __init__(self, detail: str, path: Path | str | None = None, line: int = 0) -> None:
        self.detail = detail
        """What is wrong, without the location."""
        self.path = Path(path) if path is not None else None
        """File the problem is in, or None."""
        self.line = line
        """1-based line of the problem in ``path`` (0: the whole file)."""
        super().__init__(self.located(None))

    def located(self, shown: str | None) -> str:
        """The message with the file shown as ``shown`` (default: the file's name)."""
        if self.path is None:
            return self.detail
        name = shown if shown is not None else self.path.name
        return f"{name}:{self.line}: {self.detail}" if self.line else f"{name}: {self.detail}"

    def problem(self) -> LessonProblem:
        """This error as a :class:`LessonProblem`."""
        return LessonProblem(self.path or Path(""), self.line, self.detail)


@dataclass(frozen=True)
class LessonProblem:
    """One finding about a lesson file."""

    path: Path
    """The lesson file."""
    line: int
    """1-based line (0: about the whole file)."""
    message: str
    """What is wrong."""

    def format(self, shown: str | None = None) -> str:
        """``file:line: message``, the file shown as ``shown`` (default: its path)."""
        name = shown if shown is not None else str(self.path)
        return f"{name}:{self.line}: {self.message}" if self.line else f"{name}: {self.message}"

    def __str__(self) -> str:
        return self.format(self.path.name)


class LessonReport(NamedTuple):
    """What :func:`robolab.lessons.load_lessons_report` read: unpacks as (lessons, problems)."""

    lessons: tuple[Lesson, ...]
    """The lessons that loaded, sorted by order then id."""
    problems: tuple[LessonProblem, ...]
    """Files that did not load, and why (sorted by file then line)."""
