"""One viser 1.1 internal made cheap: the type cast on every handle property assignment.

Every assignment to a handle's property (a readout's markdown, the status line, a gain
box, a chart's axes) goes through ``AssignablePropsBase._cast_value_recursive``, which
compares the property's type hint with four ``numpy.typing.NDArray[...]`` aliases it builds
anew on each call (``NDArray[np.float16]`` etc., ~5 us apiece in ``typing``'s machinery):
~20-35 us per assignment on this machine, about 17 assignments per studio frame (issue 11,
py-spy ``--gil``: typing's ``__typing_subst__`` and ``_type_check`` showed up among the
largest costs of a frame).

:func:`install` replaces that method by :func:`cast_value_recursive`: the same decisions,
in the same order, with the four aliases built once. Applied when :mod:`robolab.app` is
imported, only to the viser versions it was checked against (``viser>=1.1.1,<1.2``, pinned in
pyproject.toml); the test suite compares both functions on every kind of hint viser uses.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
import viser
from viser import _assignable_props_api as props_api

__all__ = ["cast_value_recursive", "install", "original"]

_F16 = npt.NDArray[np.float16]
_F32 = npt.NDArray[np.float32]
_F64 = npt.NDArray[np.float64]
_U8 = npt.NDArray[np.uint8]

original = props_api.AssignablePropsBase._cast_value_recursive
"""viser's own method (kept for the tests that compare the two)."""


def cast_value_recursive(self: Any, hint: Any, value: Any, prop_name: str) -> Any:
    """``AssignablePropsBase._cast_value_recursive`` of viser 1.1.1 with its aliases prebuilt."""
    if hint == _F16:
        return np.asarray(value).astype(np.float16)
    elif hint == _F32:
        return np.asarray(value).astype(np.float32)
    elif hint == _F64:
        return np.asarray(value).astype(np.float64)
    elif hint == _U8 and "color" in prop_name:
        return props_api.colors_to_uint8(value)
    if isinstance(value, np.ndarray):
        return value
    if (
        isinstance(value, tuple)
        and hasattr(hint, "__origin__")
        and hint.__origin__ is tuple
        and hasattr(hint, "__args__")
        and len(hint.__args__) == 2
        and hint.__args__[1] is ...
    ):
        element_type = hint.__args__[0]
        return tuple(cast_value_recursive(self, element_type, item, prop_name) for item in value)
    return value


def install() -> bool:
    """Use :func:`cast_value_recursive` in viser (checked versions only); whether it applied."""
    version = tuple(int(p) for p in viser.__version__.split(".")[:2] if p.isdigit())
    if version != (1, 1):
        return False
    props_api.AssignablePropsBase._cast_value_recursive = cast_value_recursive  # type: ignore[method-assign]
    return True
