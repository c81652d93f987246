"""Lesson files: the shipped ones load, and malformed ones fail with the file and step named."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from robolab.lessons import SETTABLE, LessonError, find_lesson, load_lesson, load_lessons
from robolab.lessons.context import NAMES

GOOD = """+++
id = "demo"
title = "Demo"
order = 9
summary = "A demo."
equations = ["176.13"]
+++
Intro text.

## First step
Try this: do it.

```set
controller = "PD"
```

```solution
overshoot_pct = 5
```

```check
controller == "PD"
```

Hint: just do it.

## Reading step
Nothing to check.
"""


def write(tmp_path: Path, text: str, name: str = "09-demo.md") -> Path:
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_shipped_lessons_load_in_order():
    """Every file in lessons/ parses; ids are unique and orders increase."""
    lessons = load_lessons()
    assert len(lessons) >= 6
    assert [lesson.order for lesson in lessons] == sorted(lesson.order for lesson in lessons)
    assert find_lesson("pd-zero").title.startswith("4.")
    for lesson in lessons:
        assert lesson.steps and lesson.summary and lesson.equations


def test_a_lesson_file_parses_into_steps(tmp_path):
    """Front matter, intro, steps, set/solution/check blocks and hints are parsed."""
    lesson = load_lesson(write(tmp_path, GOOD))
    assert (lesson.id, lesson.title, lesson.order, lesson.equations) == (
        "demo",
        "Demo",
        9,
        ("176.13",),
    )
    assert lesson.intro == "Intro text."
    first, second = lesson.steps
    assert first.title == "First step"
    assert first.body == "Try this: do it."
    assert dict(first.settings) == {"controller": "PD"}
    assert dict(first.solution) == {"overshoot_pct": 5}
    assert first.check is not None and first.check.source == 'controller == "PD"'
    assert first.hint == "just do it."
    assert second.check is None and second.body == "Nothing to check."


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("no front matter", "09-demo.md: a lesson starts with +++ TOML front matter +++"),
        ('+++\nid = "demo"\n+++\n## s\n', "09-demo.md: front matter needs 'title'"),
        (
            GOOD.replace('id = "demo"', 'id = "Demo Lesson"'),
            "09-demo.md: id must be lowercase letters, digits and '-' (got 'Demo Lesson')",
        ),
        (GOOD.split("## First")[0], "09-demo.md: a lesson needs at least one '## ' step"),
        (
            GOOD.replace('controller = "PD"\n```\n\n```solution', 'eval = "x"\n```\n\n```solution'),
            "09-demo.md, step 1 (First step): set block: unknown studio input 'eval'; allowed: "
            + ", ".join(sorted(SETTABLE)),
        ),
        (
            GOOD.replace("overshoot_pct = 5", 'overshoot_pct = "five"'),
            "09-demo.md, step 1 (First step): solution block: overshoot_pct has the wrong type "
            "('five')",
        ),
        (
            GOOD.replace('controller == "PD"\n', "open('x')\n"),
            "09-demo.md, step 1 (First step): a check may only call abs, approx, isfinite, max, "
            "min, round (got open)",
        ),
        (
            GOOD.replace('controller == "PD"\n', "motor.secret > 1\n"),
            "09-demo.md, step 1 (First step): unknown name 'motor.secret' in a check",
        ),
    ],
)
def test_malformed_lessons_name_file_and_step(tmp_path, text, message):
    """A malformed lesson raises LessonError naming the file, the step and the problem."""
    with pytest.raises(LessonError) as info:
        load_lesson(write(tmp_path, text))
    assert str(info.value) == message


def test_unknown_lesson_lists_the_known_ids(tmp_path):
    """find_lesson names the lessons that exist."""
    write(tmp_path, GOOD)
    with pytest.raises(LessonError) as info:
        find_lesson("nope", load_lessons(tmp_path))
    assert str(info.value) == "no lesson 'nope'; lessons: demo"


def test_duplicate_ids_are_refused(tmp_path):
    """Two files with one id raise LessonError."""
    write(tmp_path, GOOD, "a.md")
    write(tmp_path, GOOD, "b.md")
    with pytest.raises(LessonError) as info:
        load_lessons(tmp_path)
    assert str(info.value) == "duplicate lesson id(s): demo"


def test_authors_guide_lists_exactly_the_check_names():
    """lessons/README.md's "Names a check can read" section lists exactly context.NAMES."""
    text = (Path(__file__).parents[2] / "lessons" / "README.md").read_text(encoding="utf-8")
    section = text.split("## Names a check can read", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"`([a-z_]+(?:\.[A-Za-z_]+)?)`", section))
    assert listed == set(NAMES)
