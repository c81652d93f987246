"""Load lessons from Markdown files with TOML front matter.

A lesson file looks like::

    +++
    id = "pd-zero"
    title = "The PD zero"
    order = 4
    summary = "Why the PD design overshoots more than its spec."
    equations = ["176.30", "176.32", "176.33"]
    +++
    Intro paragraph(s).

    ## Design PD from the specs
    Try this: ...

    ```set
    controller = "PD"
    ```

    ```check
    controller == "PD" and result.overshoot > 0.12
    ```

    Hint: the zero sits at -K_p/K_D.

Every ``## `` heading starts a step. A ``set`` block is TOML (keys from
:data:`~robolab.lessons.model.SETTABLE`) applied when the step opens, a ``solution`` block
(same form, never shown) the inputs that make the check pass, a ``check`` block one expression of
:mod:`robolab.lessons.checks` over :data:`~robolab.lessons.context.NAMES`, and a paragraph
starting with ``Hint:`` the hint. Problems raise :class:`~robolab.lessons.checks.CheckError`
or :class:`LessonError` naming the file and the step.
"""

from __future__ import annotations

import os
import re
import tomllib
from pathlib import Path
from types import MappingProxyType

from ..errors import RobolabError
from .checks import CheckError, compile_check
from .context import NAMES
from .model import SETTABLE, Lesson, Step

__all__ = ["LessonError", "default_lesson_dir", "find_lesson", "load_lesson", "load_lessons"]

_ID = re.compile(r"^[a-z0-9][a-z0-9-]{0,40}$")
_FENCE = re.compile(r"^```(\w+)[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)


class LessonError(RobolabError):
    """A lesson file is malformed, or a lesson id is unknown."""


def default_lesson_dir() -> Path:
    """The ``lessons/`` folder: $ROBOLAB_LESSONS, else the one beside ``src/`` in the checkout."""
    env = os.environ.get("ROBOLAB_LESSONS")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[3] / "lessons"


def _parse_step(title: str, text: str, where: str) -> Step:
    blocks: dict[str, dict[str, object]] = {"set": {}, "solution": {}}
    check = None
    for m in _FENCE.finditer(text):
        kind, content = m.group(1), m.group(2)
        if kind in blocks:
            try:
                data = tomllib.loads(content)
            except tomllib.TOMLDecodeError as exc:
                raise LessonError(f"{where}: bad {kind} block: {exc}") from None
            for k, v in data.items():
                if k not in SETTABLE:
                    raise LessonError(
                        f"{where}: {kind} block: unknown studio input {k!r}; allowed: "
                        + ", ".join(sorted(SETTABLE))
                    )
                want = SETTABLE[k]
                if not isinstance(v, want) or (want is not bool and isinstance(v, bool)):
                    raise LessonError(f"{where}: {kind} block: {k} has the wrong type ({v!r})")
            blocks[kind].update(data)
        elif kind == "check":
            if check is not None:
                raise LessonError(f"{where}: more than one check block")
            try:
                check = compile_check(" ".join(content.split()), NAMES)
            except CheckError as exc:
                raise LessonError(f"{where}: {exc}") from None
    hidden = ("set", "solution", "check")
    body = _FENCE.sub(lambda m: "" if m.group(1) in hidden else m.group(0), text)
    hint = ""
    paras = [p.strip() for p in re.split(r"\n\s*\n", body)]
    kept = []
    for p in paras:
        if p.startswith("Hint:"):
            hint = " ".join(p[len("Hint:") :].split())
        elif p:
            kept.append(p)
    return Step(
        title=title,
        body="\n\n".join(kept),
        settings=MappingProxyType(blocks["set"]),
        check=check,
        hint=hint,
        solution=MappingProxyType(blocks["solution"]),
    )


def load_lesson(path: Path) -> Lesson:
    """Parse one lesson file."""
    path = Path(path)
    text = path.read_text(encoding="utf-8")
    if not text.startswith("+++"):
        raise LessonError(f"{path.name}: a lesson starts with +++ TOML front matter +++")
    try:
        _, front, body = text.split("+++", 2)
        meta = tomllib.loads(front)
    except (ValueError, tomllib.TOMLDecodeError) as exc:
        raise LessonError(f"{path.name}: bad front matter: {exc}") from None
    for key in ("id", "title", "order", "summary"):
        if key not in meta:
            raise LessonError(f"{path.name}: front matter needs {key!r}")
    lid = str(meta["id"])
    if not _ID.match(lid):
        raise LessonError(
            f"{path.name}: id must be lowercase letters, digits and '-' (got {lid!r})"
        )
    parts = re.split(r"^## +(.+?)\s*$", body, flags=re.M)
    intro, rest = parts[0].strip(), parts[1:]
    steps = tuple(
        _parse_step(rest[i], rest[i + 1], f"{path.name}, step {i // 2 + 1} ({rest[i]})")
        for i in range(0, len(rest), 2)
    )
    if not steps:
        raise LessonError(f"{path.name}: a lesson needs at least one '## ' step")
    return Lesson(
        id=lid,
        title=str(meta["title"]),
        order=int(meta["order"]),
        summary=str(meta["summary"]),
        intro=intro,
        steps=steps,
        equations=tuple(str(e) for e in meta.get("equations", ())),
        source=str(path),
    )


def load_lessons(directory: Path | None = None) -> tuple[Lesson, ...]:
    """All lessons of ``directory`` (default :func:`default_lesson_dir`), sorted by order."""
    d = Path(directory) if directory is not None else default_lesson_dir()
    if not d.is_dir():
        return ()
    lessons = [load_lesson(p) for p in sorted(d.glob("*.md")) if p.name != "README.md"]
    ids = [lesson.id for lesson in lessons]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise LessonError(f"duplicate lesson id(s): {', '.join(dupes)}")
    return tuple(sorted(lessons, key=lambda lesson: (lesson.order, lesson.id)))


def find_lesson(lesson_id: str, lessons: tuple[Lesson, ...] | None = None) -> Lesson:
    """The lesson with ``lesson_id``, or LessonError listing the ids that exist."""
    pool = load_lessons() if lessons is None else lessons
    for lesson in pool:
        if lesson.id == lesson_id:
            return lesson
    known = ", ".join(lesson.id for lesson in pool) or "none"
    raise LessonError(f"no lesson {lesson_id!r}; lessons: {known}")
