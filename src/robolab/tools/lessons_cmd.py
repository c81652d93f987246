"""``robolab lessons``: list, check and create lesson files.

- ``robolab lessons`` lists the lessons of the folder (id, steps, title, chapter equations);
  files that do not load are listed as ``file:line: message`` on stderr (exit 1).
- ``robolab lessons --check [FILE|ID ...]`` validates the files given (default: all of the
  folder): the parse (front matter, steps, blocks), the studio inputs a block sets and their
  types and choices, the check expressions, the math fragments, and the replay (each check
  fails before its solution and passes after it, on the studio's real computation). Every
  problem is one ``file:line: message`` line on stdout; exit 1 if there is any, else 0.
- ``robolab lessons new NAME`` writes a template lesson ``NN-NAME.md`` that passes
  ``--check`` (NN: the next free number), never overwriting a file.

``--dir DIR`` reads another folder (default: the studio's, ``$ROBOLAB_LESSONS`` or
``lessons/``). Exit 2: bad usage (an unknown id, a bad NAME, an existing lesson).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from ..lessons.loader import default_lesson_dir, lesson_files, load_lessons_report
from ..lessons.parser import parse_lesson_file
from ..lessons.problems import LessonError, LessonProblem
from .lesson_replay import check_values, replay_lesson

__all__ = ["add_arguments", "check_files", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab lessons``."""
    parser.description = (
        "List the lessons, check lesson files (parse, settings, checks, math, and a replay: "
        "each check fails before its solution and passes after it), or write a new one."
    )
    parser.add_argument(
        "items",
        nargs="*",
        metavar="FILE|ID",
        help="with --check: lesson files or ids to check (default: every lesson of the "
        "folder); `new NAME` writes a template lesson NN-NAME.md",
    )
    parser.add_argument(
        "--check",
        action="store_true",
        help="validate lesson files; prints file:line: message per problem, exit 1 if any",
    )
    parser.add_argument(
        "--dir",
        type=Path,
        default=None,
        metavar="DIR",
        help="lesson folder (default: $ROBOLAB_LESSONS or the checkout's lessons/)",
    )


def _shown(path: Path) -> str:
    """``path`` relative to the working directory when it is below it."""
    try:
        rel = os.path.relpath(path)
    except ValueError:  # pragma: no cover - another drive (Windows)
        return str(path)
    return str(path) if rel.startswith("..") else rel


def check_files(paths: list[Path]) -> list[LessonProblem]:
    """Every problem of the lesson files ``paths`` (see the module doc), in file order.

    A second file with an id already seen among ``paths`` is a problem too.
    """
    problems: list[LessonProblem] = []
    seen: dict[str, Path] = {}
    for path in paths:
        try:
            lesson, warnings = parse_lesson_file(path)
        except LessonError as exc:
            problems.append(exc.problem())
            continue
        problems += warnings
        if lesson.id in seen:
            problems.append(
                LessonProblem(
                    path, 0, f"duplicate lesson id {lesson.id!r} (also in {seen[lesson.id]})"
                )
            )
        seen.setdefault(lesson.id, path)
        values = check_values(lesson, path)
        problems += values
        if not values:  # a bad choice would make the replay fail for that reason alone
            try:
                problems += replay_lesson(lesson, path)
            except Exception as exc:  # a bug of the studio, not of the file: say so, go on
                problems.append(
                    LessonProblem(
                        path, 0, f"the replay failed inside the studio: {type(exc).__name__}: {exc}"
                    )
                )
    return problems


def _targets(directory: Path, items: list[str]) -> list[Path]:
    if not items:
        return lesson_files(directory)
    by_id = {lesson.id: Path(lesson.source) for lesson in load_lessons_report(directory).lessons}
    by_stem = {p.stem: p for p in lesson_files(directory)} if directory.is_dir() else {}
    out: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_file():
            out.append(p)
        elif item in by_id:
            out.append(by_id[item])
        elif item in by_stem:
            out.append(by_stem[item])
        else:
            known = ", ".join(sorted(by_id)) or "none"
            raise LessonError(f"no lesson file or id {item!r} in {_shown(directory)}; ids: {known}")
    return out


def _check(directory: Path, items: list[str]) -> int:
    paths = _targets(directory, items)
    problems = check_files(paths)
    for problem in problems:
        print(problem.format(_shown(problem.path)))
    files = f"{len(paths)} lesson file{'s' if len(paths) != 1 else ''}"
    if problems:
        n = len(problems)
        print(f"robolab lessons: {files} checked, {n} problem{'s' if n != 1 else ''}")
        return 1
    print(f"robolab lessons: {files} checked, no problems")
    return 0


def _list(directory: Path) -> int:
    report = load_lessons_report(directory)
    rows = [("ID", "STEPS", "TITLE", "EQUATIONS")]
    for lesson in report.lessons:
        rows.append((lesson.id, str(len(lesson.steps)), lesson.title, " ".join(lesson.equations)))
    w_id = max(len(r[0]) for r in rows)
    w_title = max(len(r[2]) for r in rows)
    for r in rows:
        print(f"{r[0]:<{w_id}}  {r[1]:>5}  {r[2]:<{w_title}}  {r[3]}".rstrip())
    print(f"robolab lessons: {len(report.lessons)} lessons in {_shown(directory)}")
    for lesson in report.lessons:
        for warning in lesson.warnings:
            print(f"robolab lessons: warning: {warning}", file=sys.stderr)
    for problem in report.problems:
        print(problem.format(_shown(problem.path)), file=sys.stderr)
    return 1 if report.problems else 0


def run(args: argparse.Namespace) -> int:
    """List, check or create lessons (see the module doc); returns the exit code."""
    directory = Path(args.dir) if args.dir is not None else default_lesson_dir()
    items = list(args.items)
    try:
        if items[:1] == ["new"] and not args.check:
            if len(items) != 2:
                print("robolab lessons: usage: robolab lessons new NAME", file=sys.stderr)
                return 2
            from ..lessons.template import new_lesson

            path = new_lesson(directory, items[1])
            print(
                f"robolab lessons: wrote {_shown(path)} (check it: robolab lessons --check "
                f"{_shown(path)})"
            )
            return 0
        if args.check:
            return _check(directory, items)
        if items:
            print(
                f"robolab lessons: unexpected {' '.join(items)!r}: use --check FILE|ID ... "
                "or new NAME",
                file=sys.stderr,
            )
            return 2
        if args.dir is not None and not directory.is_dir():
            print(f"robolab lessons: no folder {_shown(directory)}", file=sys.stderr)
            return 2
        return _list(directory)
    except LessonError as exc:
        print(f"robolab lessons: {exc}", file=sys.stderr)
        return 2
