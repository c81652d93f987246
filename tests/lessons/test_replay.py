"""Every lesson step can be solved, and its check is not true before the student acts."""

from __future__ import annotations

from typing import Any

import pytest

from robolab.app.model import DEFAULTS, compute, inputs_from_preset
from robolab.app.presets import PRESETS, preset_by_name
from robolab.lessons import load_lessons, namespace

LESSONS = load_lessons()


def apply(inputs: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """The studio's inputs after a lesson's set/solution block (preset first)."""
    out = dict(inputs)
    if "preset" in settings:
        p = preset_by_name(str(settings["preset"]))
        out["preset"] = p.name
        out.update(inputs_from_preset(p.key))
    for k, v in settings.items():
        if k != "preset":
            out[k] = v
    return out


def passes(step, inputs: dict[str, Any]) -> bool:
    """Whether ``step``'s check holds for the studio frame computed from ``inputs``."""
    frame = compute(inputs)
    arm = frame.arm.names if frame.arm is not None else None
    ns = namespace(inputs, frame.motor, frame.spec, frame.gains, frame.analysis, arm)
    return step.check.passes(ns)


def test_lesson_presets_exist():
    """Every preset a lesson names is one of the studio's presets."""
    keys = {p.key for p in PRESETS}
    for lesson in LESSONS:
        for step in lesson.steps:
            for block in (step.settings, step.solution):
                if "preset" in block:
                    assert block["preset"] in keys, (lesson.id, step.title)


@pytest.mark.parametrize("lesson", LESSONS, ids=[lesson.id for lesson in LESSONS])
def test_each_check_fails_before_and_passes_after_its_solution(lesson):
    """Replaying a lesson: a checked step is open (check false) until its solution is applied."""
    inputs = dict(DEFAULTS)
    for step in lesson.steps:
        inputs = apply(inputs, dict(step.settings))
        if step.check is None:
            continue
        assert step.solution, f"{lesson.id}: step {step.title!r} has a check but no solution"
        assert not passes(step, inputs), f"{lesson.id}: {step.title!r} passes before acting"
        inputs = apply(inputs, dict(step.solution))
        frame = compute(inputs)
        assert passes(step, inputs), (lesson.id, step.title, frame.errors)
