"""Read one lesson file with markdown-it: front matter, intro, steps, their blocks and hints.

The file format is the one lessons/README.md describes. The parse works on markdown-it's
block tokens (:mod:`robolab.lessons.markdown`), so Markdown decides what is what:

- a ``+++`` TOML front matter block on the first line (id, title, order, summary,
  equations);
- every top-level ATX ``## `` heading starts a step (a ``##`` inside a fence, a list or a
  quote does not);
- a top-level fence whose info string is ``set``, ``solution`` or ``check`` is that block of
  the step (a ```` ```set ```` inside a ``~~~~`` fence is just text of that fence); the same
  fence inside a list or a quote is an error, since it would not be read;
- a top-level paragraph starting with ``Hint:`` is the step's hint;
- everything else of the step, as written, is its body, with ``$...$`` / ``$$...$$`` math
  typeset by :func:`robolab.lessons.mathml.render_math`.

Every error is a :class:`~robolab.lessons.problems.LessonError` located as ``file:line``;
what loads but looks wrong (math shown as code, an unknown front-matter key) is a warning.
"""

from __future__ import annotations

import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from markdown_it.token import Token

from . import model
from .checks import Check, CheckError, compile_check
from .context import NAMES
from .markdown import FRONT_MATTER_MARKER, find_math, normalize, parser
from .mathml import render_math
from .problems import LessonError, LessonProblem

__all__ = [
    "DIRECTIVES",
    "FRONT_MATTER_KEYS",
    "ID_PATTERN",
    "MAX_FILE_BYTES",
    "parse_lesson_file",
    "parse_lesson_text",
]

MAX_FILE_BYTES = 1_000_000
"""Largest lesson file read [bytes]."""

DIRECTIVES = ("set", "solution", "check")
"""Info strings of the fenced blocks the loader reads instead of showing."""

FRONT_MATTER_KEYS = ("id", "title", "order", "summary", "equations")
"""Keys of the front matter (the first four are required)."""

ID_PATTERN = re.compile(r"^[a-z0-9][a-z0-9-]{0,40}$")
"""What a lesson id may look like (``robolab serve --lesson ID``)."""

_TOML_AT = re.compile(r"\s*\(at line (\d+), column (\d+)\)$")
_TOML_EOF = re.compile(r"\s*\(at end of document\)$")


@dataclass
class _Draft:
    """A step while its blocks are collected."""

    title: str
    line: int
    region: tuple[int, int] = (0, 0)
    settings: dict[str, Any] = field(default_factory=dict)
    solution: dict[str, Any] = field(default_factory=dict)
    check: Check | None = None
    hint: str = ""
    lines: dict[str, int] = field(default_factory=dict)


def parse_lesson_file(path: Path | str) -> tuple[model.Lesson, tuple[LessonProblem, ...]]:
    """The lesson in ``path`` and its warnings; :class:`LessonError` if it cannot load."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise LessonError(
                f"a lesson file must be at most {MAX_FILE_BYTES} bytes (got {size})", path
            )
        raw = path.read_bytes()
    except OSError as exc:
        raise LessonError(f"cannot read the file: {exc.strerror or exc}", path) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise LessonError(f"not UTF-8 text (byte {raw[exc.start]:#04x})", path, line) from None
    return parse_lesson_text(text, path)


def parse_lesson_text(
    text: str, path: Path | str = "lesson.md"
) -> tuple[model.Lesson, tuple[LessonProblem, ...]]:
    """Parse lesson ``text`` (named ``path`` in messages); see the module doc."""
    path = Path(path)
    text = normalize(text.removeprefix("\ufeff"))
    lines = text.split("\n")
    warnings: list[LessonProblem] = []

    def fail(detail: str, line: int = 0) -> LessonError:
        return LessonError(detail, path, line)

    if not text.startswith(FRONT_MATTER_MARKER):
        raise fail("a lesson starts with +++ TOML front matter +++", 1)
    if lines[0].rstrip() != FRONT_MATTER_MARKER:
        raise fail(f"the first line must be {FRONT_MATTER_MARKER} alone (got {lines[0]!r})", 1)
    if not any(s.rstrip() == FRONT_MATTER_MARKER for s in lines[1:]):
        raise fail(f"front matter is not closed: no {FRONT_MATTER_MARKER} line after line 1", 1)
    tokens = parser().parse(text)
    front = tokens[0]
    assert front.type == "front_matter" and front.map is not None
    meta = _front_matter(front.content, 2, fail, warnings, path)
    for tok in tokens:
        if tok.type == "fence" and _directive(tok) and tok.level > 0 and tok.map:
            raise fail(
                f"a {tok.markup}{tok.info.strip()} block inside a list or a quote is not read: "
                "put it at the top level of the step",
                tok.map[0] + 1,
            )

    drafts: list[_Draft] = []
    removed: set[int] = set()
    intro_start = front.map[1]
    for block in _top_level(tokens):
        head = block[0]
        if head.type == "front_matter" or head.map is None:
            continue
        first, stop = head.map
        if head.type == "heading_open" and head.tag == "h2" and head.markup == "##":
            title = block[1].content.strip()
            if drafts:
                drafts[-1].region = (drafts[-1].region[0], first)
            drafts.append(_Draft(title=title, line=first + 1, region=(stop, len(lines))))
            if "$" in title and find_math(title).spans:
                warnings.append(
                    LessonProblem(
                        path, first + 1, f"math in a step title is shown as written: {title!r}"
                    )
                )
            continue
        step = drafts[-1] if drafts else None
        if head.type == "fence" and _directive(head):
            kind = head.info.strip()
            if step is None:
                raise fail(
                    f"a {head.markup}{kind} block belongs to a step: put it after a '## ' heading",
                    first + 1,
                )
            _read_directive(step, len(drafts), head, lines, fail)
            removed.update(range(first, stop))
        elif (
            head.type == "paragraph_open"
            and step is not None
            and block[1].content.startswith("Hint:")
        ):
            where = f"step {len(drafts)} ({step.title})"
            if step.hint:
                raise fail(
                    f"{where}: more than one Hint: paragraph (the first is on line "
                    f"{step.lines['hint']})",
                    first + 1,
                )
            step.hint = " ".join(block[1].content[len("Hint:") :].split())
            step.lines["hint"] = first + 1
            removed.update(range(first, stop))
    if not drafts:
        raise fail("a lesson needs at least one '## ' step")

    intro_region = (intro_start, drafts[0].line - 1)
    intro, intro_warn = _prose(lines, intro_region, removed, path, "intro")
    warnings += intro_warn
    steps = []
    for n, d in enumerate(drafts, start=1):
        body, body_warn = _prose(lines, d.region, removed, path, f"step {n} ({d.title})")
        warnings += body_warn
        hint = render_math(d.hint)
        for w in hint.warnings:
            warnings.append(
                LessonProblem(path, d.lines["hint"], f"step {n} ({d.title}): hint: {w.message}")
            )
        steps.append(
            model.Step(
                title=d.title,
                body=body,
                settings=MappingProxyType(d.settings),
                check=d.check,
                hint=d.hint,
                solution=MappingProxyType(d.solution),
                line=d.line,
                lines=MappingProxyType(d.lines),
                hint_markdown=hint.text,
            )
        )
    lesson = model.Lesson(
        id=meta["id"],
        title=meta["title"],
        order=meta["order"],
        summary=meta["summary"],
        intro=intro,
        steps=tuple(steps),
        equations=tuple(meta.get("equations", ())),
        source=str(path),
        warnings=tuple(str(w) for w in warnings),
    )
    return lesson, tuple(warnings)


def _directive(tok: Token) -> bool:
    return tok.info.strip() in DIRECTIVES


def _top_level(tokens: Sequence[Token]) -> list[list[Token]]:
    """The document's top-level blocks, each as its tokens (open ... close, or one token)."""
    out: list[list[Token]] = []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if tok.nesting != 1:
            out.append([tok])
            i += 1
            continue
        depth, j = 0, i
        while j < len(tokens):
            depth += tokens[j].nesting
            if depth == 0:
                break
            j += 1
        out.append(list(tokens[i : j + 1]))
        i = j + 1
    return out


def _toml(content: str, first_line: int, what: str, fail: Any) -> dict[str, Any]:
    """``content`` as TOML; errors name the file line (``first_line`` is content line 1)."""
    try:
        return tomllib.loads(content)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        line = first_line
        m = _TOML_AT.search(msg)
        if m:
            line = first_line + int(m.group(1)) - 1
            msg = msg[: m.start()] + f" (column {m.group(2)})"
        else:
            m = _TOML_EOF.search(msg)
            if m:
                line = first_line + max(content.count("\n") - 1, 0)
                msg = msg[: m.start()] + " (at the end of the block)"
        raise fail(f"{what}: {msg}", line) from None


def _key_line(content: str, key: str, first_line: int) -> int:
    pattern = re.compile(rf"^\s*([\"']?){re.escape(key)}\1\s*=")
    for k, text in enumerate(content.split("\n")):
        if pattern.match(text):
            return first_line + k
    return first_line


def _front_matter(
    content: str, first_line: int, fail: Any, warnings: list[LessonProblem], path: Path
) -> dict[str, Any]:
    meta = _toml(content, first_line, "bad front matter", fail)
    for key in FRONT_MATTER_KEYS[:4]:
        if key not in meta:
            raise fail(f"front matter needs {key!r}", 1)
    for key in meta:
        if key not in FRONT_MATTER_KEYS:
            warnings.append(
                LessonProblem(
                    path,
                    _key_line(content, key, first_line),
                    f"front matter: unknown key {key!r} is ignored; known: "
                    + ", ".join(FRONT_MATTER_KEYS),
                )
            )

    def where(key: str) -> int:
        return _key_line(content, key, first_line)

    for key in ("id", "title", "summary"):
        if not isinstance(meta[key], str) or not meta[key].strip():
            raise fail(
                f"front matter: {key} must be a non-empty string (got {meta[key]!r})", where(key)
            )
    if not ID_PATTERN.match(meta["id"]):
        raise fail(
            f"id must be lowercase letters, digits and '-' (got {meta['id']!r})", where("id")
        )
    if type(meta["order"]) is not int:
        raise fail(
            f"front matter: order must be an integer (got {meta['order']!r})", where("order")
        )
    eqs = meta.get("equations", [])
    if not isinstance(eqs, list) or not all(isinstance(e, str) for e in eqs):
        raise fail(
            f"front matter: equations must be a list of strings (got {eqs!r})", where("equations")
        )
    return meta


def _closed(tok: Token, lines: Sequence[str]) -> bool:
    assert tok.map is not None
    first, stop = tok.map
    if stop - first < 2:
        return False
    last = lines[stop - 1].strip()
    return len(last) >= len(tok.markup) and set(last) == {tok.markup[0]}


def _read_directive(step: _Draft, n: int, tok: Token, lines: Sequence[str], fail: Any) -> None:
    assert tok.map is not None
    kind = tok.info.strip()
    where = f"step {n} ({step.title})"
    line = tok.map[0] + 1
    if not _closed(tok, lines):
        raise fail(f"{where}: {tok.markup}{kind} block is not closed (no {tok.markup} line)", line)
    if kind == "check":
        if step.check is not None:
            raise fail(
                f"{where}: more than one check block (the first is on line {step.lines['check']})",
                line,
            )
        try:
            step.check = compile_check(" ".join(tok.content.split()), NAMES)
        except CheckError as exc:
            raise fail(f"{where}: {exc}", line + 1) from None
        step.lines["check"] = line
        return
    data = _toml(tok.content, line + 1, f"{where}: bad {kind} block", fail)
    _check_settable(data, kind, where, tok.content, line + 1, fail)
    target = step.settings if kind == "set" else step.solution
    target.update(data)
    step.lines.setdefault(kind, line)


def _check_settable(
    data: Mapping[str, Any], kind: str, where: str, content: str, first_line: int, fail: Any
) -> None:
    settable = model.SETTABLE
    for k, v in data.items():
        at = _key_line(content, k, first_line)
        if k not in settable:
            raise fail(
                f"{where}: {kind} block: unknown studio input {k!r}; allowed: "
                + ", ".join(sorted(settable)),
                at,
            )
        want = settable[k]
        if not isinstance(v, want) or (want is not bool and isinstance(v, bool)):
            raise fail(f"{where}: {kind} block: {k} has the wrong type ({v!r})", at)


def _prose(
    lines: Sequence[str],
    region: tuple[int, int],
    removed: set[int],
    path: Path,
    where: str,
) -> tuple[str, list[LessonProblem]]:
    """The region's lines without the removed blocks (and the blank lines after each),
    stripped of blank lines at both ends, with its math typeset; warnings located."""
    kept: list[tuple[int, str]] = []
    after_removed = False
    for n in range(region[0], min(region[1], len(lines))):
        if n in removed:
            after_removed = True
            continue
        if after_removed and not lines[n].strip():
            continue
        after_removed = False
        kept.append((n, lines[n]))
    while kept and not kept[0][1].strip():
        kept.pop(0)
    while kept and not kept[-1][1].strip():
        kept.pop()
    text = "\n".join(s for _, s in kept)
    rendered = render_math(text)
    problems = [
        LessonProblem(path, kept[w.line - 1][0] + 1 if kept else 0, f"{where}: {w.message}")
        for w in rendered.warnings
    ]
    return rendered.text, problems
