"""Every lesson step can be solved, and its check is not true before the student acts.

The replay is :func:`robolab.tools.lesson_replay.replay_lesson`, the same function
``robolab lessons --check`` runs, so the test and the command cannot drift apart.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from robolab.app.model import DEFAULTS, inputs_from_preset
from robolab.app.presets import PRESETS, preset_by_name
from robolab.errors import ParameterError
from robolab.inputs import check
from robolab.lessons import load_lesson, load_lessons
from robolab.tools.lesson_replay import apply_settings, check_values, replay_lesson, step_passes

LESSONS = load_lessons()

HEAD = """+++
id = "demo"
title = "Demo"
order = 9
summary = "A demo."
+++
"""


def write(tmp_path: Path, body: str) -> Path:
    """A lesson file with the demo front matter and ``body``."""
    p = tmp_path / "09-demo.md"
    p.write_text(HEAD + body, encoding="utf-8")
    return p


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
    assert replay_lesson(lesson) == ()


@pytest.mark.parametrize("lesson", LESSONS, ids=[lesson.id for lesson in LESSONS])
def test_lesson_values_are_accepted_by_the_studio(lesson):
    """Every value a lesson sets is in its input's range or choices (robolab.inputs)."""
    assert check_values(lesson) == ()


def test_apply_settings_applies_the_preset_first():
    """A preset's motor constants come first; the block's own values then win."""
    out = apply_settings(DEFAULTS, {"r": 0.25, "preset": "ctms"})
    assert out == {
        **DEFAULTS,
        **inputs_from_preset("ctms"),
        "preset": preset_by_name("ctms").name,
        "r": 0.25,
    }


def test_replay_reports_a_check_that_already_passes(tmp_path):
    """A check true before its solution is a problem at the check's line."""
    p = write(
        tmp_path,
        '## One\nText.\n\n```solution\ncontroller = "PD"\n```\n\n```check\n'
        'controller == "PD"\n```\n',
    )
    problems = replay_lesson(load_lesson(p))
    assert [str(x) for x in problems] == [
        "09-demo.md:14: step 1 (One): the check already passes before its solution is applied"
    ]


def test_replay_reports_a_solution_that_does_not_solve(tmp_path):
    """A check still false after its solution is a problem at the solution, quoting panels."""
    p = write(
        tmp_path,
        '## One\n```set\ncontroller = "P"\n```\n\n```solution\ncontroller = "PID"\n```\n\n'
        '```check\ncontroller == "PD"\n```\n',
    )
    problems = replay_lesson(load_lesson(p))
    assert [str(x) for x in problems] == [
        "09-demo.md:12: step 1 (One): the check does not pass after its solution "
        "(panel messages: none)"
    ]


def test_replay_reports_a_check_without_solution(tmp_path):
    """A checked step needs a solution ("Show me" and the replay use it)."""
    p = write(tmp_path, '## One\n```check\ncontroller == "PD"\n```\n')
    problems = replay_lesson(load_lesson(p))
    assert [str(x) for x in problems] == ["09-demo.md:8: step 1 (One): has a check but no solution"]


def test_check_values_reports_values_the_studio_refuses(tmp_path):
    """A value the studio's input table refuses is a problem at its block, with that
    table's own message (the same a student would see)."""
    p = write(
        tmp_path,
        '## One\n```set\npreset = "nosuch"\n```\n\n```solution\ncontroller = "PX"\n'
        "d_ratio = 0.25\n```\n\n"
        '```check\ncontroller == "PX"\n```\n',
    )
    lesson = load_lesson(p)
    with pytest.raises(ParameterError) as preset:
        check("preset", "nosuch")
    assert [str(x) for x in check_values(lesson)] == [
        f"09-demo.md:8: step 1 (One): set block: {preset.value}",
        "09-demo.md:12: step 1 (One): solution block: controller must be one of P, PD, PID "
        "(got 'PX')",
        "09-demo.md:12: step 1 (One): solution block: extra pole ratio must be a finite "
        "number in [0.5, 20] (got 0.25)",
    ]
    assert [str(x) for x in replay_lesson(lesson)] == [
        "09-demo.md:8: step 1 (One): set block: preset 'nosuch' is not a studio preset"
    ]


def test_check_values_knows_the_robot_catalogue(tmp_path):
    """A robot must be a catalogue name; a catalogue robot passes."""
    p = write(
        tmp_path,
        '## One\n```set\nrobot = "nosuch"\n```\n\n## Two\n```set\nrobot = "planar_2r"\n```\n',
    )
    problems = [str(x) for x in check_values(load_lesson(p))]
    assert len(problems) == 1
    assert problems[0].startswith("09-demo.md:8: step 1 (One): set block: robot must be one of ")
    assert problems[0].endswith(" (got 'nosuch')") and "planar_2r" in problems[0]


def test_step_passes_quotes_the_panel_messages(tmp_path):
    """step_passes returns the frame's panel messages (a bad motor constant here)."""
    p = write(tmp_path, "## One\n```check\nmotor.J > 0\n```\n")
    step = load_lesson(p).steps[0]
    ok, errors = step_passes(step, {**DEFAULTS, "R": "-1"})
    assert ok is False and set(errors) == {"motor"}
