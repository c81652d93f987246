"""Lessons as data: a :class:`Lesson` is a titled list of :class:`Step`.

Each step has prose (GitHub markdown, raw HTML allowed; viser renders no LaTeX), optional
studio settings it applies when the student opens it, and an optional check that tells
the student when the step is done.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from .checks import Check

__all__ = ["SETTABLE", "Lesson", "Step"]

SETTABLE: Mapping[str, type | tuple[type, ...]] = MappingProxyType(
    {
        "preset": str,
        "controller": str,
        "gain_mode": str,
        "p_match": str,
        "full": bool,
        "saturation": bool,
        "anti_windup": bool,
        "overshoot_pct": (int, float),
        "settling_time": (int, float),
        "d_ratio": (int, float),
        "V_max": (int, float),
        "step": (int, float),
        "Kp": (int, float),
        "Kd": (int, float),
        "Ki": (int, float),
        "J_m": (int, float),
        "J_l": (int, float),
        "r": (int, float),
        "B": (int, float),
        "R": (int, float),
        "L": (int, float),
        "K_t": (int, float),
        "K_b": (int, float),
        # The multi-joint studio (robolab.app.arm_model): robot by catalogue name, choices by
        # key or label, numbers in the panel's units (targets in degrees, or m if prismatic).
        "robot": str,
        "arm_controller": str,
        "ij_structure": str,
        "ct_mode": str,
        "cart_inverse": str,
        "position_error": str,
        "target_mode": str,
        "path": str,
        "saturate": bool,
        "payload_error_pct": (int, float),
        "inertia_error_pct": (int, float),
        "damping": (int, float),
        "arm_overshoot_pct": (int, float),
        "arm_settling_time": (int, float),
        "gear_ratio": (int, float),
        "move_time": (int, float),
        "speed": (int, float),
        **{f"target_{i}": (int, float) for i in range(1, 13)},
    }
)
"""Studio inputs a lesson step may set, with their types (the studio's panel keys)."""


@dataclass(frozen=True)
class Step:
    """One step of a lesson."""

    title: str
    """Heading of the step."""
    body: str
    """The step's prose (markdown) without its fenced blocks."""
    settings: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Studio inputs applied when the step opens (keys from :data:`SETTABLE`)."""
    check: Check | None = None
    """Condition that marks the step done, or None for a reading step."""
    hint: str = ""
    """Shown while the check does not pass."""
    solution: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))
    """Studio inputs that make the check pass (the "Show me" button; tests replay them)."""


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
    """Markdown shown above the steps."""
    steps: tuple[Step, ...]
    """The steps, in order."""
    equations: tuple[str, ...] = ()
    """Chapter equations (and errata rows) the lesson covers, e.g. ("176.32", "176.33")."""
    source: str = ""
    """File the lesson was loaded from (for messages)."""
