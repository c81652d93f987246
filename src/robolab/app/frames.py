"""The session's pure step with its memos: inputs in, one :class:`~robolab.app.model.Frame`.

Each part is recomputed only when its own inputs changed: a drag of the single-joint
overshoot does not re-run the arm preview, and a joint target does not re-run the root
locus. For an arm, the plan is handed to ``early`` as soon as it exists (milliseconds), so
the live simulation follows at once; the preview (tens to hundreds of ms) comes after.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from .arm_plan import ArmFrame, arm_key, is_arm, plan_arm
from .arm_preview import preview_arm
from .model import SINGLE_KEYS, Frame, compute_single

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = ["FrameMaker"]


class FrameMaker:
    """:func:`robolab.app.model.compute` with a memo per part (one per session; the worker is
    its only caller, so it needs no lock)."""

    def __init__(self) -> None:
        self._single: tuple[Any, Frame] | None = None
        self._arm: tuple[Any, ArmFrame] | None = None

    def forget_arm(self) -> None:
        """Drop the arm memo (the robot changed)."""
        self._arm = None

    def compute(
        self,
        inputs: Mapping[str, Any],
        robot: Robot | None,
        early: Callable[[ArmFrame], None] | None = None,
    ) -> Frame:
        """The frame of ``inputs`` for ``robot``; ``early`` gets the arm's plan first."""
        key = tuple((k, repr(inputs.get(k))) for k in SINGLE_KEYS)
        cached = self._single
        if cached is not None and cached[0] == key:
            single = cached[1]
        else:
            single = compute_single(inputs, lean=True)
            self._single = (key, single)
        if not is_arm(robot):
            return single
        assert robot is not None
        akey = arm_key(inputs, robot)
        acached = self._arm
        if acached is not None and acached[0] == akey:
            armf = acached[1]
        else:
            quick = plan_arm(inputs, robot)
            if early is not None:
                early(quick)
            armf = preview_arm(quick)
            self._arm = (akey, armf)
        return replace(single, arm=armf)
