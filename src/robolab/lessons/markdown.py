"""The Markdown dialect of lesson files, parsed with markdown-it-py (no regular expressions).

One configuration serves the lesson loader (:mod:`robolab.lessons.parser`), the math
renderer (:mod:`robolab.lessons.mathml`) and the handout (:mod:`robolab.lessons.handout`):
CommonMark with raw HTML, GFM tables and strikethrough, a ``+++`` TOML front matter block
on the first line (:func:`front_matter_rule`), and dollar math from mdit-py-plugins:

- ``$...$`` inline math, Pandoc's rule: no space just inside the dollars, no digit right
  after the closing one (so "costs $5 and $10" is text), ``\\$`` is a literal dollar, and a
  span holding a backtick is not math (the code span wins);
- ``$$...$$`` display math, on lines of its own (a block) or inside a paragraph.

A ``$`` inside inline code, a fenced or indented code block, raw HTML or a link destination
is never math. :func:`find_math` returns every math span with its offsets in the source, so
a caller can replace exactly those characters and leave the rest of the Markdown as written.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

from markdown_it import MarkdownIt
from markdown_it.common.utils import MD_TRIM_CHARS
from markdown_it.rules_block import StateBlock
from markdown_it.rules_inline import StateInline
from markdown_it.token import Token
from mdit_py_plugins.dollarmath import dollarmath_plugin
from mdit_py_plugins.dollarmath.index import math_inline_dollar

__all__ = [
    "FRONT_MATTER_MARKER",
    "MathSpan",
    "find_math",
    "front_matter_rule",
    "html_parser",
    "line_starts",
    "normalize",
    "parser",
    "to_html",
    "to_html_inline",
]

FRONT_MATTER_MARKER = "+++"
"""Line that opens and closes a lesson's TOML front matter."""


def normalize(text: str) -> str:
    """``text`` as markdown-it sees it: CRLF and CR become LF, NUL becomes U+FFFD.

    Offsets from :func:`find_math` refer to this form.
    """
    return text.replace("\r\n", "\n").replace("\r", "\n").replace("\0", "\ufffd")


def line_starts(text: str) -> list[int]:
    """Offset of the first character of every line of ``text`` (line 0 first)."""
    out = [0]
    pos = text.find("\n")
    while pos != -1:
        out.append(pos + 1)
        pos = text.find("\n", pos + 1)
    return out


def front_matter_rule(state: StateBlock, start_line: int, end_line: int, silent: bool) -> bool:
    """Block rule: a ``+++`` line at the very start, TOML, and a closing ``+++`` line.

    Emits one ``front_matter`` token (content: the TOML text, map: its lines with both
    markers). mdit-py-plugins' front_matter plugin only knows YAML's ``---``. An unclosed
    block is not front matter (the loader reports it).
    """
    if start_line != 0 or state.tShift[0] != 0:
        return False
    first = state.src[state.bMarks[0] : state.eMarks[0]]
    if first.rstrip() != FRONT_MATTER_MARKER:
        return False
    line = 1
    while line < end_line:
        if state.src[state.bMarks[line] : state.eMarks[line]].rstrip() == FRONT_MATTER_MARKER:
            break
        line += 1
    else:
        return False
    if silent:
        return True
    token = state.push("front_matter", "", 0)
    token.markup = FRONT_MATTER_MARKER
    token.block = True
    token.content = state.src[state.bMarks[1] : state.bMarks[line]] if line > 1 else ""
    token.map = [0, line + 1]
    state.line = line + 1
    return True


def _recording(rule: Callable[[StateInline, bool], bool]) -> Callable[[StateInline, bool], bool]:
    """Wrap the dollar rule: refuse spans holding a backtick, record where a span lies.

    markdown-it gives inline tokens no positions; the wrapper stores the span's
    [start, end) offsets in the inline source, and that source itself, in ``token.meta``
    (an image's alt text is parsed from a copy, which :func:`find_math` then skips).
    """

    def wrapped(state: StateInline, silent: bool) -> bool:
        start = state.pos
        n = len(state.tokens)
        if not rule(state, True):
            return False
        if "`" in state.src[start : state.pos]:
            state.pos = start
            return False
        if silent:
            return True
        state.pos = start
        ok = rule(state, False)
        if ok and len(state.tokens) > n:
            state.tokens[-1].meta = {"start": start, "end": state.pos, "src": state.src}
        return ok

    return wrapped


def _base() -> MarkdownIt:
    md = MarkdownIt("commonmark", {"html": True})
    md.enable(["table", "strikethrough"])
    md.block.ruler.before("table", "front_matter", front_matter_rule)
    return md


@lru_cache(maxsize=1)
def parser() -> MarkdownIt:
    """The lesson dialect: CommonMark + HTML + tables + strikethrough + front matter + math."""
    md = _base()
    dollarmath_plugin(
        md,
        allow_labels=False,
        allow_space=False,
        allow_digits=False,
        allow_blank_lines=False,
        double_inline=True,
    )
    md.inline.ruler.at(
        "math_inline", _recording(math_inline_dollar(False, False, allow_double=True))
    )
    return md


@lru_cache(maxsize=1)
def html_parser() -> MarkdownIt:
    """The dialect without math, to turn already typeset Markdown into HTML."""
    return _base()


def to_html(markdown: str) -> str:
    """HTML of ``markdown`` (math must already be MathML, see ``mathml.render_math``)."""
    return str(html_parser().render(markdown))


def to_html_inline(markdown: str) -> str:
    """HTML of one line of ``markdown`` without a surrounding paragraph (e.g. a hint)."""
    return str(html_parser().renderInline(markdown))


@dataclass(frozen=True)
class MathSpan:
    """One math fragment of a Markdown text, located in :func:`normalize`'s form of it."""

    start: int
    """Offset of its opening ``$`` [characters]."""
    end: int
    """Offset just after its closing ``$`` [characters]."""
    tex: str
    """The TeX between the dollars, as written."""
    display: bool
    """True for ``$$...$$``."""
    block: bool
    """True for a ``$$`` block on lines of its own (it ends at a line end)."""
    line: int
    """1-based line of the opening ``$``."""


class _Placer:
    """Maps offsets in an inline token's content back to offsets in the source text.

    A paragraph's content is its lines with container prefixes (indentation, ``>``) and
    the outer whitespace removed, one content line per source line: each content line is
    the end of its source line. Headings and table cells are found in their line instead,
    left to right (``cursor``), since closing ``#`` or ``|`` may follow them.
    """

    def __init__(
        self, text: str, starts: list[int], token: Token, suffix: bool, cursor: dict[int, int]
    ) -> None:
        self.text = text
        self.starts = starts
        self.first = token.map[0] if token.map else 0
        self.lines = token.content.split("\n")
        self.suffix = suffix
        self.cursor = cursor
        self.bases: dict[int, int | None] = {}

    def _line_text(self, n: int) -> str:
        begin = self.starts[n]
        end = self.starts[n + 1] - 1 if n + 1 < len(self.starts) else len(self.text)
        return self.text[begin:end]

    def _base(self, k: int) -> int | None:
        if k in self.bases:
            return self.bases[k]
        n = self.first + k
        base: int | None = None
        if n < len(self.starts):
            src = self._line_text(n)
            content = self.lines[k]
            if self.suffix:
                cand = src.rstrip(MD_TRIM_CHARS) if k == len(self.lines) - 1 else src
                if cand.endswith(content):
                    base = len(cand) - len(content)
            else:
                at = src.find(content, self.cursor.get(n, 0))
                if at >= 0:
                    base = at
                    self.cursor[n] = at + len(content)
        self.bases[k] = base
        return base

    def absolute(self, offset: int) -> tuple[int, int] | None:
        """(source offset, 0-based source line) of content ``offset``, or None."""
        k = self.lines_before(offset)
        col = offset - (sum(len(s) + 1 for s in self.lines[:k]))
        base = self._base(k)
        if base is None:
            return None
        n = self.first + k
        return self.starts[n] + base + col, n

    def lines_before(self, offset: int) -> int:
        """Index of the content line holding ``offset``."""
        total = 0
        for k, s in enumerate(self.lines):
            if offset <= total + len(s):
                return k
            total += len(s) + 1
        return len(self.lines) - 1


@dataclass(frozen=True)
class MathScan:
    """What :func:`find_math` found."""

    spans: tuple[MathSpan, ...]
    """Math spans in source order."""
    unplaced: tuple[tuple[int, str], ...]
    """(1-based line, TeX) of math found but not located in the source (left as written)."""


def find_math(text: str) -> MathScan:
    """Every math span of ``text`` (already :func:`normalize` d), with source offsets."""
    tokens = parser().parse(text)
    starts = line_starts(text)
    spans: list[MathSpan] = []
    unplaced: list[tuple[int, str]] = []
    cursor: dict[int, int] = {}
    for i, tok in enumerate(tokens):
        if tok.type == "math_block" and tok.map:
            first, last = tok.map[0], tok.map[1] - 1
            line = text[starts[first] : _line_end(text, starts, first)]
            col = line.find("$$")
            end = _line_end(text, starts, last)
            stop = text.rfind("$$", starts[last], end)
            if col < 0 or stop < 0:
                unplaced.append((first + 1, tok.content))
                continue
            spans.append(
                MathSpan(starts[first] + col, stop + 2, tok.content, True, True, first + 1)
            )
        elif tok.type == "inline" and tok.map and tok.children:
            before = tokens[i - 1].type if i else ""
            placer = _Placer(text, starts, tok, before == "paragraph_open", cursor)
            for child in tok.children:
                if child.type not in ("math_inline", "math_inline_double"):
                    continue
                meta = child.meta or {}
                if meta.get("src") is not tok.content:
                    unplaced.append((tok.map[0] + 1, child.content))
                    continue
                a = placer.absolute(meta["start"])
                b = placer.absolute(meta["end"] - 1)
                display = child.type == "math_inline_double"
                if a is None or b is None or not _delimited(text, a[0], b[0] + 1, display):
                    unplaced.append((tok.map[0] + 1, child.content))
                    continue
                spans.append(MathSpan(a[0], b[0] + 1, child.content, display, False, a[1] + 1))
    spans.sort(key=lambda s: s.start)
    kept: list[MathSpan] = []
    for s in spans:  # defensive: never hand out overlapping spans
        if kept and s.start < kept[-1].end:
            unplaced.append((s.line, s.tex))
            continue
        kept.append(s)
    return MathScan(tuple(kept), tuple(unplaced))


def _line_end(text: str, starts: list[int], n: int) -> int:
    return starts[n + 1] - 1 if n + 1 < len(starts) else len(text)


def _delimited(text: str, start: int, end: int, display: bool) -> bool:
    mark = "$$" if display else "$"
    return (
        end - start >= 2 * len(mark) + 1
        and text.startswith(mark, start)
        and text.startswith(mark, end - len(mark))
    )
