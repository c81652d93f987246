"""Lessons as data: a :class:`Lesson` is a titled list of :class:`Step`.

Each step has prose (GitHub markdown, raw HTML allowed; viser renders no LaTeX, so the
loader has already turned the lesson's ``$...$`` math into MathML, see
:mod:`robolab.lessons.mathml`), optional studio settings it applies when the student opens
it, and an optional check that tells the student when the step is done.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ..inputs import INPUTS
from .checks import Check

__all__ = ["SETTABLE", "Lesson", "Step"]

_TYPES: dict[str, type | tuple[type, ...]] = {"number": (int, float), "flag": bool, "choice": str}

SETTABLE: Mapping[str, type | tuple[type, ...]] = MappingProxyType(
    {name: _TYPES[row.kind] for name, row in INPUTS.items()}
)
"""Studio inputs a lesson step may set, with their types: every row of the input table
(:data:`robolab.inputs.INPUTS`; numbers in the panel's units, choices by key or label, the
robot by catalogue name). The values are checked against the table as well (replay)."""


@dataclass(frozen=True)
class Step:
    """One step of a lesson."""

    title: str
    """Heading of the step."""
    body: str
    """The step's prose (Markdown, math as MathML) without its set/solution/check blocks
    and its hint."""
    settings: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Studio inputs applied when the step opens (keys from :data:`SETTABLE`)."""
    check: Check | None = None
    """Condition that marks the step done, or None for a reading step."""
    hint: str = ""
    """Shown while the check does not pass."""
    solution: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Studio inputs that make the check pass (the "Show me" button; tests replay them)."""
    line: int = 0
    """1-based line of the step's ``## `` heading in its file (0: not from a file)."""
    lines: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}))
    """1-based line of each part the file gave: "set", "solution", "check", "hint"."""
    hint_markdown: str = ""
    """The hint as Markdown with its math typeset (``hint`` is the text as written)."""


@dataclass(frozen=True)
class Lesson:
    """A guided lesson, loaded from one Markdown file of ``lessons/``."""

    id: str
    """Short identifier used by ``robolab serve --lesson ID`` (e.g. "pd-zero")."""
    title: str
    """Title shown in the lesson pane."""
    order: int
    """Position in the lesson list."""
    summary: str
    """One sentence: what the student learns."""
    intro: str
    """Markdown shown above the steps (math as MathML)."""
    steps: tuple[Step, ...]
    """The steps, in order."""
    equations: tuple[str, ...] = ()
    """Chapter equations (and errata rows) the lesson covers, e.g. ("176.32", "176.33")."""
    source: str = ""
    """File the lesson was loaded from (for messages)."""
    warnings: tuple[str, ...] = ()
    """``file:line: message`` of what loaded but looks wrong (e.g. math that could not be
    typeset and is shown as code)."""
