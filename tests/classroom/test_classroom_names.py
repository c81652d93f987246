"""Students' display names: sanitised, kept as plain text, matched case-insensitively."""

from __future__ import annotations

import unicodedata

import pytest
from hypothesis import given
from hypothesis import strategies as st

from robolab.classroom.names import MAX_NAME, default_name, name_key, sanitise_name
from robolab.errors import ParameterError


@pytest.mark.parametrize(
    ("typed", "name"),
    [
        ("Ana", "Ana"),
        ("  Ana \n\t Lee  ", "Ana Lee"),
        ("<script>alert(1)</script>", "<script>alert(1)</script>"),
        ("Tom & \"Jerry\" 'x'", "Tom & \"Jerry\" 'x'"),
        ("A\x00n\x1ba\x7f", "Ana"),
        ("\u202eAna\u200b", "Ana"),
        ("e\u0301mile", "émile"),
        ("👩\u200d💻 Zoë", "👩\u200d💻 Zoë"),
        ("Ana\u2028Lee", "Ana Lee"),
        ("x" * 100_000, "x" * MAX_NAME),
        ("a" * 31 + " b", "a" * 31),
    ],
)
def test_sanitise_name(typed: str, name: str) -> None:
    """Controls and invisible characters go, whitespace collapses, markup stays, 32 chars."""
    assert sanitise_name(typed) == name


@pytest.mark.parametrize(
    ("typed", "shown"),
    [("", "''"), ("   ", "'   '"), ("\x00\u202e", "'\\x00\\u202e'")],
)
def test_sanitise_name_refuses_empty(typed: str, shown: str) -> None:
    """A name with nothing visible left is refused with its exact message."""
    with pytest.raises(ParameterError) as exc:
        sanitise_name(typed)
    assert str(exc.value) == f"name must contain a letter, digit or symbol (got {shown})"
    assert exc.value.field == "name"


def test_sanitise_name_refuses_non_text() -> None:
    """Only text is a name."""
    with pytest.raises(ParameterError) as exc:
        sanitise_name(None)
    assert str(exc.value) == "name must be text (got a NoneType)"


@given(st.text(max_size=200))
def test_sanitised_names_are_plain_and_stable(text: str) -> None:
    """Any text gives a short name without controls or doubled spaces, or is refused;
    sanitising twice changes nothing."""
    try:
        name = sanitise_name(text)
    except ParameterError:
        return
    assert 0 < len(name) <= MAX_NAME
    assert name == name.strip() and "  " not in name
    assert all(
        ch == "\u200d" or unicodedata.category(ch) not in ("Cc", "Cf", "Cs", "Co") for ch in name
    )
    assert sanitise_name(name) == name


def test_name_key_ignores_case() -> None:
    """Ana, ANA and ana are one student; Ana and Anna are two."""
    assert name_key("Ana") == name_key("ANA") == name_key("ana")
    assert name_key("Straße") == name_key("STRASSE")
    assert name_key("Ana") != name_key("Anna")


def test_default_name() -> None:
    """default_name(n) is "Student n" for n >= 1 only."""
    assert default_name(7) == "Student 7"
    for bad in (0, -1, True, 2.0):
        with pytest.raises(ParameterError) as exc:
            default_name(bad)  # type: ignore[arg-type]
        assert str(exc.value) == f"n must be a whole number >= 1 (got {bad!r})"
