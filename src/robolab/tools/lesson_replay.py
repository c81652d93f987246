"""Replay a lesson as a student would: each check fails before its solution, passes after.

Starting from the studio's defaults (:data:`robolab.app.model.DEFAULTS`), every step's
``set`` block is applied; a step with a check must not pass yet, and must pass once its
``solution`` is applied (the solution stays applied for the steps after it, as "Show me"
leaves it). Frames come from the studio's own :func:`robolab.app.model.compute`, so this is
the real design and analysis, not a model of it. ``tests/lessons/test_replay.py`` and
``robolab lessons --check`` both call :func:`replay_lesson`, so they cannot drift apart.

:func:`check_values` checks every value a block sets as the studio checks a student's input
(:func:`robolab.inputs.check`: ranges, choices, the robot catalogue).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..lessons.checks import CheckError
from ..lessons.context import namespace
from ..lessons.model import Lesson, Step
from ..lessons.problems import LessonProblem

__all__ = ["apply_settings", "check_values", "replay_lesson", "step_passes"]


def apply_settings(inputs: Mapping[str, Any], settings: Mapping[str, Any]) -> dict[str, Any]:
    """The studio's inputs after a set/solution block: a preset first (it overwrites the
    motor constants and the spec), then the other keys as given."""
    from ..app.model import inputs_from_preset
    from ..app.presets import preset_by_name

    out = dict(inputs)
    if "preset" in settings:
        try:
            p = preset_by_name(str(settings["preset"]))
        except KeyError:
            raise KeyError(f"preset {settings['preset']!r} is not a studio preset") from None
        out["preset"] = p.name
        out.update(inputs_from_preset(p.key))
    for k, v in settings.items():
        if k != "preset":
            out[k] = v
    return out


def _frame_errors(frame: Any) -> dict[str, str]:
    errors = dict(frame.errors)
    if frame.arm is not None:
        errors.update({f"arm {k}": v for k, v in frame.arm.errors.items()})
    return errors


def step_passes(step: Step, inputs: Mapping[str, Any]) -> tuple[bool, dict[str, str]]:
    """Whether ``step``'s check holds on the frame computed from ``inputs``, and that
    frame's panel messages."""
    from ..app.model import compute

    if step.check is None:
        return False, {}
    frame = compute(inputs)
    arm = frame.arm.names if frame.arm is not None else None
    ns = namespace(inputs, frame.motor, frame.spec, frame.gains, frame.analysis, arm)
    return step.check.passes(ns), _frame_errors(frame)


def check_values(lesson: Lesson, path: Path | None = None) -> tuple[LessonProblem, ...]:
    """A problem for every value of a set/solution block the studio would refuse: out of
    its range, not one of its choices, a robot not in the catalogue (the studio's table of
    inputs, :func:`robolab.inputs.check`, decides, as for a student's own input)."""
    from ..arm import catalogue
    from ..errors import ParameterError
    from ..inputs import INPUTS, check

    robots = tuple(i.name for i in catalogue())
    where = Path(path or lesson.source)
    out: list[LessonProblem] = []
    for n, step in enumerate(lesson.steps, start=1):
        for kind, block in (("set", step.settings), ("solution", step.solution)):
            for key, value in block.items():
                if key not in INPUTS:  # the loader checked the name against SETTABLE
                    continue
                try:
                    check(key, value, choices=robots if key == "robot" else ())
                except ParameterError as exc:
                    line = step.lines.get(kind, step.line)
                    msg = f"step {n} ({step.title}): {kind} block: {exc}"
                    out.append(LessonProblem(where, line, msg))
    return tuple(out)


def replay_lesson(lesson: Lesson, path: Path | None = None) -> tuple[LessonProblem, ...]:
    """Replay ``lesson`` (see the module doc); one problem per step that misbehaves.

    A step with a check and no solution, a check that passes before its solution, one that
    fails after it (quoting the panels' messages), and a check that cannot be evaluated are
    problems, located at the step's check or solution line.
    """
    from ..app.model import DEFAULTS
    from ..errors import RobolabError

    where = Path(path or lesson.source)
    out: list[LessonProblem] = []
    inputs: dict[str, Any] = dict(DEFAULTS)
    for n, step in enumerate(lesson.steps, start=1):
        label = f"step {n} ({step.title})"
        try:
            inputs = apply_settings(inputs, step.settings)
        except (KeyError, RobolabError) as exc:
            line = step.lines.get("set", step.line)
            out.append(LessonProblem(where, line, f"{label}: set block: {exc.args[0]}"))
            return tuple(out)
        if step.check is None:
            continue
        check_line = step.lines.get("check", step.line)
        if not step.solution:
            out.append(LessonProblem(where, check_line, f"{label}: has a check but no solution"))
            continue
        try:
            before, _ = step_passes(step, inputs)
            if before:
                out.append(
                    LessonProblem(
                        where,
                        check_line,
                        f"{label}: the check already passes before its solution is applied",
                    )
                )
            try:
                inputs = apply_settings(inputs, step.solution)
            except (KeyError, RobolabError) as exc:
                line = step.lines.get("solution", step.line)
                out.append(LessonProblem(where, line, f"{label}: solution block: {exc.args[0]}"))
                return tuple(out)
            after, errors = step_passes(step, inputs)
        except CheckError as exc:
            out.append(LessonProblem(where, check_line, f"{label}: {exc}"))
            continue
        if not after:
            shown = "; ".join(f"{k}: {v}" for k, v in errors.items()) or "none"
            out.append(
                LessonProblem(
                    where,
                    step.lines.get("solution", step.line),
                    f"{label}: the check does not pass after its solution (panel messages: "
                    f"{shown})",
                )
            )
    return tuple(out)
