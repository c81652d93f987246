"""Typeset mathematics for viser's markdown: ``$...$`` and ``$$...$$`` become MathML.

viser's ``gui.add_markdown`` renders GitHub Markdown with raw HTML but no LaTeX; Chromium
renders MathML natively. :func:`render_math` finds the math spans of a Markdown text with
markdown-it (:func:`robolab.lessons.markdown.find_math`: a ``$`` in code, a fence or raw HTML
is left alone) and replaces exactly those characters with MathML from latex2mathml
(offline), so the rest of the Markdown reaches the browser as written:

- inline ``$x$`` becomes ``<math display="inline">`` inside its paragraph;
- ``$$x$$`` inside a paragraph becomes ``<math display="block">`` there;
- a ``$$`` block on lines of its own becomes one ``<div>`` HTML block holding a centred
  ``<math display="block">`` that scrolls sideways when the panel is narrower than it
  (:data:`DISPLAY_STYLE`), followed by a blank line so the Markdown after it stays
  Markdown.

A fragment that latex2mathml refuses, or that it would turn into something broken (an
unknown command, unbalanced braces, a fraction or script missing a part, a double
superscript, over :data:`MAX_TEX` characters), is shown as ``<code>`` of its source instead
and reported in :attr:`Rendered.warnings`: never an exception, never a broken page.

Why every ASCII punctuation character of the output's text is an entity: viser parses the
Markdown around the raw HTML, so a ``*`` or ``_`` or ``|`` between two MathML tags would
otherwise start emphasis or split a table cell.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache

from ..errors import RobolabError
from .markdown import find_math, normalize

__all__ = [
    "DISPLAY_STYLE",
    "MAX_TEX",
    "MathError",
    "MathWarning",
    "Rendered",
    "render_math",
    "tex_to_mathml",
]

MAX_TEX = 2000
"""Longest math fragment typeset [characters of TeX]."""

MAX_BRACE_DEPTH = 40
"""Deepest ``{`` nesting accepted in one fragment."""

DISPLAY_STYLE = "margin:0.4em 0;overflow-x:auto;overflow-y:hidden;text-align:center"
"""Inline CSS of the ``<div>`` around a display-math block (viser takes no stylesheet)."""

_MATHML_NS = "{http://www.w3.org/1998/Math/MathML}"
_ARITY = {
    "mfrac": 2,
    "msub": 2,
    "msup": 2,
    "msubsup": 3,
    "mroot": 2,
    "munder": 2,
    "mover": 2,
    "munderover": 3,
}
"""MathML elements with a fixed number of children (latex2mathml leaves parts out when
the TeX misses an argument, e.g. ``\\frac{1}``)."""

_PART = {
    "mfrac": "a fraction",
    "mroot": "a root",
    "msub": "a subscript",
    "msup": "a superscript",
    "msubsup": "a sub/superscript",
    "munder": "an under-script",
    "mover": "an accent or over-script",
    "munderover": "a limit",
}
_ENTITY = re.compile(r"&(?:#[0-9]+|#[xX][0-9a-fA-F]+|[A-Za-z][A-Za-z0-9]*);")
_TEXT = re.compile(r">([^<]+)<")
_PUNCT = frozenset("!\"#$%&'()*+,-./:;<=>?@[\\]^_`{|}~")
_DOUBLE_SCRIPT = re.compile(r"(?<!\\)(\^\s*\^|_\s*_)")


class MathError(RobolabError):
    """A TeX fragment cannot be typeset; the message says why."""


@dataclass(frozen=True)
class MathWarning:
    """A math fragment :func:`render_math` showed as code instead of typesetting it."""

    line: int
    """1-based line of the fragment in the text given to :func:`render_math`."""
    tex: str
    """The fragment as written, with its dollars."""
    message: str
    """What is wrong, quoting the fragment, e.g. "cannot typeset $\\frac{1}$: ..."."""

    def __str__(self) -> str:
        return self.message


@dataclass(frozen=True)
class Rendered:
    """Markdown with its math typeset."""

    text: str
    """The Markdown, every math span replaced by MathML (or by code, see ``warnings``)."""
    warnings: tuple[MathWarning, ...] = ()
    """One entry per fragment that could not be typeset, in source order."""
    spans: int = 0
    """Math spans found (typeset or not)."""


def escape_text(text: str) -> str:
    """``text`` with ``<``, ``&`` and every ASCII punctuation character as a numeric
    entity (character references already in it are kept), safe as text inside raw HTML
    in Markdown."""
    out: list[str] = []
    pos = 0
    for m in _ENTITY.finditer(text):
        out.append(_escape_chars(text[pos : m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(_escape_chars(text[pos:]))
    return "".join(out)


def _escape_chars(text: str) -> str:
    return "".join(f"&#{ord(c)};" if c in _PUNCT else c for c in text)


def _check_source(tex: str) -> None:
    if len(tex) > MAX_TEX:
        raise MathError(f"longer than {MAX_TEX} characters (got {len(tex)})")
    depth = 0
    i = 0
    while i < len(tex):
        c = tex[i]
        if c == "\\":
            i += 2
            continue
        if c == "{":
            depth += 1
            if depth > MAX_BRACE_DEPTH:
                raise MathError(f"braces nest deeper than {MAX_BRACE_DEPTH}")
        elif c == "}":
            depth -= 1
            if depth < 0:
                raise MathError("unbalanced braces: a '}' closes nothing")
        i += 1
    if depth > 0:
        raise MathError(f"unbalanced braces: {depth} '{{' not closed")
    if _DOUBLE_SCRIPT.search(tex):
        raise MathError("double superscript or subscript (write a^{b^c} or {a^b}^c)")


_REASONS = {
    "NumeratorNotFoundError": "a fraction has no numerator",
    "DenominatorNotFoundError": "a fraction has no denominator",
    "ExtraLeftOrMissingRightError": "a \\left has no \\right (or a \\right no \\left)",
    "MissingSuperScriptOrSubscriptError": "a ^ or _ has nothing after it",
    "DoubleSubscriptsError": "double subscript (write a_{b_c} or {a_b}_c)",
    "DoubleSuperscriptsError": "double superscript (write a^{b^c} or {a^b}^c)",
    "NoAvailableTokensError": "it ends too early (a command or a group is missing its argument)",
    "MissingEndError": "a \\begin has no \\end",
    "LimitsMustFollowMathOperatorError": "\\limits must follow an operator such as \\sum",
}
"""latex2mathml's exceptions (which carry no message) in words."""


def _words(name: str) -> str:
    if name in _REASONS:
        return _REASONS[name]
    words = re.findall(r"[A-Z][a-z]*", name.removesuffix("Error")) or [name]
    return " ".join(w.lower() for w in words)


def _check_output(xml: str) -> None:
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as exc:  # pragma: no cover - latex2mathml writes well-formed XML
        raise MathError(f"latex2mathml wrote malformed MathML ({exc})") from None
    for el in root.iter():
        tag = el.tag.removeprefix(_MATHML_NS)
        want = _ARITY.get(tag)
        if want is not None and len(el) != want:
            raise MathError(f"{_PART[tag]} is missing a part ({len(el)} of {want})")
        if el.text and "\\" in el.text:
            raise MathError(f"unknown command {el.text.strip()}")


@lru_cache(maxsize=4096)
def tex_to_mathml(tex: str, display: bool = False) -> str:
    """MathML for the TeX fragment ``tex`` (no dollars), one line, safe inside Markdown.

    ``display`` gives ``<math display="block">``. Raises :class:`MathError` saying what
    is wrong when the fragment cannot be typeset faithfully.
    """
    from latex2mathml.converter import convert

    source = " ".join(tex.split())
    if not source:
        raise MathError("empty formula")
    _check_source(source)
    try:
        xml = convert(source, display="block" if display else "inline")
    except RecursionError:
        raise MathError("nested too deeply") from None
    except Exception as exc:  # latex2mathml's own errors (missing \right, \end, ...)
        detail = str(exc).strip()
        reason = _words(type(exc).__name__) + (f": {detail}" if detail else "")
        raise MathError(reason) from None
    _check_output(xml)
    return _TEXT.sub(lambda m: ">" + escape_text(m.group(1)) + "<", xml)


def _as_code(source: str) -> str:
    return "<code>" + escape_text(" ".join(source.split())) + "</code>"


@lru_cache(maxsize=1024)
def render_math(markdown: str) -> Rendered:
    """``markdown`` with every ``$...$`` / ``$$...$$`` span typeset as MathML.

    Line endings become ``\\n``. A fragment that cannot be typeset is shown as code of
    its source and listed in :attr:`Rendered.warnings`; this function does not raise.
    """
    text = normalize(markdown)
    scan = find_math(text)
    warnings: list[MathWarning] = []
    out: list[str] = []
    pos = 0
    for span in scan.spans:
        source = text[span.start : span.end]
        written = (
            ("$$" if span.display else "$") + span.tex.strip() + ("$$" if span.display else "$")
        )
        try:
            html = tex_to_mathml(span.tex, span.display)
        except MathError as exc:
            warnings.append(
                MathWarning(
                    span.line, written, f"cannot typeset {' '.join(written.split())}: {exc}"
                )
            )
            html = _as_code(source)
        if span.block:
            html = f'<div style="{DISPLAY_STYLE}">{html}</div>'
            line_end = text.find("\n", span.end)
            rest = text[span.end : line_end if line_end >= 0 else len(text)]
            following = text[line_end + 1 :].split("\n", 1)[0] if line_end >= 0 else ""
            if line_end >= 0 and following.strip():
                # An HTML block runs to the next blank line: keep what follows Markdown.
                begin = text.rfind("\n", 0, span.start) + 1
                prefix = text[begin : span.start]
                quote = ">" * prefix.count(">") if set(prefix) <= {">", " ", "\t"} else ""
                html += rest + "\n" + quote
                out.append(text[pos : span.start] + html)
                pos = line_end
                continue
        out.append(text[pos : span.start] + html)
        pos = span.end
    out.append(text[pos:])
    for line, tex in scan.unplaced:
        warnings.append(MathWarning(line, tex, f"math {tex!r} left as written (not located)"))
    warnings.sort(key=lambda w: w.line)
    return Rendered("".join(out), tuple(warnings), len(scan.spans) + len(scan.unplaced))
