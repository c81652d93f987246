"""robolab.app.viser_cast: viser's property cast with its aliases prebuilt, same results."""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any, get_type_hints

import numpy as np
import pytest
from viser import _assignable_props_api as props_api
from viser import _messages

from robolab.app import viser_cast

VALUES: tuple[Any, ...] = (
    None,
    "text",
    3,
    2.5,
    True,
    (1.0, 2.0, 3.0),
    (1, 2, 3),
    ((1.0, 2.0), (3.0, 4.0)),
    [1.0, 2.0],
    np.arange(6, dtype=np.float64).reshape(2, 3),
    np.array([0.2, 0.5, 1.0], dtype=np.float32),
    np.array([[10, 300, -4]], dtype=np.int64),
    (np.zeros(2), np.ones(2)),
)


class _Viser:
    """Stands in for a handle: its recursion goes to viser's own method."""

    _cast_value_recursive = viser_cast.original


def _hints() -> list[tuple[str, Any]]:
    out = []
    for _, cls in inspect.getmembers(_messages, inspect.isclass):
        if dataclasses.is_dataclass(cls) and cls.__name__.endswith("Props"):
            out += list(get_type_hints(cls).items())
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and np.array_equal(a, b, equal_nan=a.dtype.kind in "fc")
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def test_installed_in_this_viser() -> None:
    """Importing robolab.app puts the prebuilt cast into viser 1.1."""
    assert props_api.AssignablePropsBase._cast_value_recursive is viser_cast.cast_value_recursive


@pytest.mark.parametrize("value", VALUES, ids=lambda v: type(v).__name__)
def test_cast_agrees_with_viser_on_every_props_hint(value: Any) -> None:
    """For every type hint of viser's Props classes, both casts return the same thing."""
    hints = _hints()
    assert len(hints) > 100  # the table covers viser's props, not a handful
    for name, hint in hints:
        for prop in (name, "colors"):
            try:
                want = _Viser()._cast_value_recursive(hint, value, prop)
            except Exception as exc:  # the original refuses: so must the copy, alike
                with pytest.raises(type(exc)):
                    viser_cast.cast_value_recursive(None, hint, value, prop)
                continue
            got = viser_cast.cast_value_recursive(None, hint, value, prop)
            assert _same(got, want), (name, hint, value, prop)
