"""Students' display names: what a student types into "Your name", made safe to store.

A name identifies a student across reconnections and server restarts (the class directory
keys progress on it, case-insensitively). It is stored as plain text: markup-significant
characters (``<``, ``&``, quotes) are kept, and whoever renders a name (the dashboard's HTML,
a CSV cell) escapes it for its own format. What is removed is what no renderer can show
honestly: control and format characters (a bidi override would let "Ana" look like someone
else), private-use characters and lone surrogates (not encodable as UTF-8).
"""

from __future__ import annotations

import unicodedata

from ..errors import ParameterError

__all__ = ["MAX_NAME", "default_name", "name_key", "sanitise_name"]

MAX_NAME = 32
"""Longest display name kept [characters]; longer names are cut."""

_DROP = frozenset({"Cc", "Cf", "Cs", "Co"})
"""Unicode categories removed: control, format, surrogate, private use."""
_KEEP = frozenset({"\u200d"})
"""Format characters kept: the zero-width joiner of emoji sequences (family, flags)."""


def sanitise_name(text: object) -> str:
    """``text`` as a display name: NFC, whitespace collapsed, controls removed, <= 32 chars.

    Raises :class:`ParameterError` (field ``name``) when ``text`` is not a string or nothing
    visible is left, e.g. ``"name must contain a letter, digit or symbol (got '\\x00 ')"``.
    """
    if not isinstance(text, str):
        raise ParameterError(f"name must be text (got a {type(text).__name__})", "name")
    # Cut first so a 100k-character paste costs no more than a short name.
    raw = text[: 8 * MAX_NAME]
    chars = []
    for ch in unicodedata.normalize("NFC", raw):
        if ch.isspace():
            chars.append(" ")
        elif ch in _KEEP or unicodedata.category(ch) not in _DROP:
            chars.append(ch)
    name = " ".join("".join(chars).split())[:MAX_NAME].rstrip()
    if not name:
        shown = raw[:MAX_NAME] + ("…" if len(raw) > MAX_NAME else "")
        raise ParameterError(
            f"name must contain a letter, digit or symbol (got {shown!r})",
            "name",
        )
    return name


def name_key(name: str) -> str:
    """The key a (sanitised) name is stored under: "Ana" and "ana" are the same student."""
    return unicodedata.normalize("NFC", name.casefold())


def default_name(n: int) -> str:
    """The name of the n-th student who did not give one: ``default_name(7) == "Student 7"``."""
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ParameterError(f"n must be a whole number >= 1 (got {n!r})", "n")
    return f"Student {n}"
