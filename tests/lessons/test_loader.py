"""Lesson files: the shipped ones load, malformed ones fail with file:line, one bad file does
not stop the others."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from robolab.lessons import (
    SETTABLE,
    LessonError,
    LessonProblem,
    find_lesson,
    load_lesson,
    load_lessons,
    load_lessons_report,
)
from robolab.lessons.context import NAMES
from robolab.lessons.parser import MAX_FILE_BYTES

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
"""A valid lesson; its check expression is on line 22."""

HEAD = GOOD.split("Intro text.")[0]
"""GOOD's front matter (7 lines)."""


def write(tmp_path: Path, text: str, name: str = "09-demo.md") -> Path:
    """``text`` saved as ``tmp_path/name``."""
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return p


def test_shipped_lessons_load_in_order():
    """Every file in lessons/ parses without problems or warnings; orders increase."""
    lessons, problems = load_lessons_report()
    assert [str(p) for p in problems] == []
    assert len(lessons) >= 6
    assert [lesson.order for lesson in lessons] == sorted(lesson.order for lesson in lessons)
    assert find_lesson("pd-zero").title.startswith("4.")
    for lesson in lessons:
        assert lesson.steps and lesson.summary and lesson.equations
        assert lesson.warnings == (), lesson.warnings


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
    assert first.hint == "just do it." and first.hint_markdown == "just do it."
    assert (first.line, dict(first.lines)) == (
        10,
        {"set": 13, "solution": 17, "check": 21, "hint": 25},
    )
    assert second.check is None and second.body == "Nothing to check."
    assert lesson.warnings == ()


def test_windows_line_endings_and_a_bom_are_read(tmp_path):
    """A file saved with CRLF and a UTF-8 BOM parses like the plain one."""
    p = tmp_path / "09-demo.md"
    p.write_bytes(b"\xef\xbb\xbf" + GOOD.replace("\n", "\r\n").encode())
    lesson = load_lesson(p)
    assert lesson.steps[0].body == "Try this: do it." and lesson.id == "demo"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("no front matter", "09-demo.md:1: a lesson starts with +++ TOML front matter +++"),
        ("+++ x\n+++\n## s\n", "09-demo.md:1: the first line must be +++ alone (got '+++ x')"),
        (
            '+++\nid = "demo"\n## s\n',
            "09-demo.md:1: front matter is not closed: no +++ line after line 1",
        ),
        ('+++\nid = "demo"\n+++\n## s\n', "09-demo.md:1: front matter needs 'title'"),
        (
            GOOD.replace("order = 9", 'order = "9"'),
            "09-demo.md:4: front matter: order must be an integer (got '9')",
        ),
        (
            GOOD.replace('summary = "A demo."', "summary = A demo"),
            "09-demo.md:5: bad front matter: Invalid value (column 11)",
        ),
        (
            GOOD.replace('id = "demo"', 'id = "Demo Lesson"'),
            "09-demo.md:2: id must be lowercase letters, digits and '-' (got 'Demo Lesson')",
        ),
        (GOOD.split("## First")[0], "09-demo.md: a lesson needs at least one '## ' step"),
        (
            GOOD.replace('controller = "PD"\n```\n\n```solution', 'eval = "x"\n```\n\n```solution'),
            "09-demo.md:14: step 1 (First step): set block: unknown studio input 'eval'; "
            "allowed: " + ", ".join(sorted(SETTABLE)),
        ),
        (
            GOOD.replace("overshoot_pct = 5", 'overshoot_pct = "five"'),
            "09-demo.md:18: step 1 (First step): solution block: overshoot_pct has the wrong "
            "type ('five')",
        ),
        (
            GOOD.replace("overshoot_pct = 5", "overshoot_pct = = 5"),
            "09-demo.md:18: step 1 (First step): bad solution block: Invalid value (column 17)",
        ),
        (
            GOOD.replace('controller == "PD"\n', "open('x')\n"),
            "09-demo.md:22: step 1 (First step): a check may only call abs, approx, isfinite, "
            "max, min, round (got open)",
        ),
        (
            GOOD.replace('controller == "PD"\n', "motor.secret > 1\n"),
            "09-demo.md:22: step 1 (First step): unknown name 'motor.secret' in a check",
        ),
        (
            GOOD.replace("Hint: just do it.", "Hint: one.\n\nHint: two."),
            "09-demo.md:27: step 1 (First step): more than one Hint: paragraph (the first is "
            "on line 25)",
        ),
        (
            GOOD.replace("Hint: just do it.", "```check\nfull\n```"),
            "09-demo.md:25: step 1 (First step): more than one check block (the first is on "
            "line 21)",
        ),
        (
            GOOD.replace("Intro text.", "```set\nfull = true\n```"),
            "09-demo.md:8: a ```set block belongs to a step: put it after a '## ' heading",
        ),
        (
            GOOD.replace("Try this: do it.", "- item\n\n  ```set\n  full = true\n  ```"),
            "09-demo.md:13: a ```set block inside a list or a quote is not read: put it at the "
            "top level of the step",
        ),
        (
            GOOD.replace("Nothing to check.", "```check\nfull"),
            "09-demo.md:28: step 2 (Reading step): ```check block is not closed (no ``` line)",
        ),
    ],
)
def test_malformed_lessons_name_file_and_line(tmp_path, text, message):
    """A malformed lesson raises LessonError naming the file, the line and the problem."""
    with pytest.raises(LessonError) as info:
        load_lesson(write(tmp_path, text))
    assert str(info.value) == message


HOSTILE = [
    ("result.overshoot.__class__", "unknown name 'result.overshoot.__class__' in a check"),
    ("spec.zeta.real > 0", "unknown name 'spec.zeta.real' in a check"),
    (
        "__import__('os').system('ls')",
        "a check may only call abs, approx, isfinite, max, min, round (got "
        "__import__('os').system)",
    ),
    ("eval('1')", "a check may only call abs, approx, isfinite, max, min, round (got eval)"),
    ("import os", "check 'import os' is not a valid expression: invalid syntax"),
    (
        "(lambda: 1)()",
        "a check may only call abs, approx, isfinite, max, min, round (got lambda: 1)",
    ),
    ("lambda: 1", "Lambda is not allowed in a check"),
    ("[x for x in (1, 2)]", "ListComp is not allowed in a check"),
    ("{x for x in (1, 2)}", "SetComp is not allowed in a check"),
    ("result[0] > 1", "Subscript is not allowed in a check"),
    ("10**10**10 > 1", "the exponent of ** must be a number from -100 to 100 (got 10 ** 10)"),
    ("'ab' * 400000000 == ''", "arithmetic needs numbers (got 'ab')"),
    ("not " * 40 + "full", "a check must nest at most 32 levels deep"),
    ("1 + " * 25_000 + "1 > 0", "a check must be at most 500 characters (got 100005)"),
]


@pytest.mark.parametrize(("check", "message"), HOSTILE, ids=[m for _, m in HOSTILE])
def test_hostile_checks_are_refused_at_load_with_file_and_line(tmp_path, check, message):
    """A check outside the whitelist, or over the size limits, is a LessonError at its line."""
    with pytest.raises(LessonError) as info:
        load_lesson(write(tmp_path, GOOD.replace('controller == "PD"\n', check + "\n")))
    assert str(info.value) == f"09-demo.md:22: step 1 (First step): {message}"


def test_a_file_over_the_size_limit_is_refused(tmp_path):
    """A lesson file over MAX_FILE_BYTES is not read at all."""
    p = write(tmp_path, GOOD + "x" * MAX_FILE_BYTES)
    with pytest.raises(LessonError) as info:
        load_lesson(p)
    assert str(info.value) == (
        f"09-demo.md: a lesson file must be at most {MAX_FILE_BYTES} bytes (got {p.stat().st_size})"
    )


def test_a_file_that_is_not_utf8_names_the_line(tmp_path):
    """Bytes that are not UTF-8 are a LessonError at their line."""
    p = tmp_path / "09-demo.md"
    p.write_bytes(GOOD.replace("Nothing to check.", "caf\xe9").encode("latin-1"))
    with pytest.raises(LessonError) as info:
        load_lesson(p)
    assert str(info.value) == "09-demo.md:28: not UTF-8 text (byte 0xe9)"


def test_dollars_in_code_stay_and_math_is_typeset(tmp_path):
    """``$`` in inline code and in a fence is text; ``$x$`` in prose becomes MathML."""
    body = "## Step\nSet `$HOME` and see $\\zeta_d$.\n\n```sh\necho $PATH $x$\n```\n"
    step = load_lesson(write(tmp_path, HEAD + body)).steps[0]
    assert step.body.startswith("Set `$HOME` and see <math ")
    assert "<mi>&#x003B6;</mi><mi>d</mi>" in step.body
    assert step.body.endswith("</math>.\n\n```sh\necho $PATH $x$\n```")


def test_a_heading_inside_a_fence_is_not_a_step(tmp_path):
    """``## `` inside a fenced block stays in the body; only top-level headings are steps."""
    body = "## Real step\n```markdown\n## Not a step\n```\n\n> ## Quoted, not a step\n"
    lesson = load_lesson(write(tmp_path, HEAD + body))
    assert [s.title for s in lesson.steps] == ["Real step"]
    assert "## Not a step" in lesson.steps[0].body


def test_a_set_fence_inside_a_tilde_fence_is_text(tmp_path):
    """A ```set example inside a ~~~~ fence is shown, not applied."""
    body = '## Step\n~~~~markdown\n```set\ncontroller = "PID"\n```\n~~~~\n'
    step = load_lesson(write(tmp_path, HEAD + body)).steps[0]
    assert dict(step.settings) == {}
    assert step.body == '~~~~markdown\n```set\ncontroller = "PID"\n```\n~~~~'


def test_bad_latex_is_shown_as_code_with_a_warning(tmp_path):
    """A fragment latex2mathml cannot typeset is code in the body and a file:line warning."""
    body = "## Step\nFine $x^2$.\n\nBroken $\\frac{1}$ here.\n"
    lesson = load_lesson(write(tmp_path, HEAD + body))
    assert lesson.warnings == (
        "09-demo.md:11: step 1 (Step): cannot typeset $\\frac{1}$: a fraction is missing a "
        "part (1 of 2)",
    )
    assert "Broken <code>&#36;&#92;frac&#123;1&#125;&#36;</code> here." in lesson.steps[0].body


def test_math_in_titles_hints_and_front_matter_keys_warn(tmp_path):
    """Math in a title is left as written (warning); a hint's math is typeset in
    hint_markdown; an unknown front matter key is a warning, not an error."""
    text = HEAD.replace('equations = ["176.13"]\n', 'equations = ["176.13"]\nlevel = 2\n')
    text += "## Step $x$\nText.\n\nHint: try $K_p = 1$.\n"
    lesson = load_lesson(write(tmp_path, text))
    step = lesson.steps[0]
    assert step.title == "Step $x$" and step.hint == "try $K_p = 1$."
    assert step.hint_markdown.startswith("try <math ") and step.hint_markdown.endswith("</math>.")
    assert lesson.warnings == (
        "09-demo.md:7: front matter: unknown key 'level' is ignored; known: id, title, order, "
        "summary, equations",
        "09-demo.md:9: math in a step title is shown as written: 'Step $x$'",
    )


def test_unknown_lesson_lists_the_known_ids(tmp_path):
    """find_lesson names the lessons that exist."""
    write(tmp_path, GOOD)
    with pytest.raises(LessonError) as info:
        find_lesson("nope", load_lessons(tmp_path))
    assert str(info.value) == "no lesson 'nope'; lessons: demo"


def test_one_bad_file_does_not_stop_the_others(tmp_path):
    """load_lessons returns the good lessons; load_lessons_report also names the bad files."""
    write(tmp_path, GOOD, "09-demo.md")
    write(tmp_path, GOOD.replace('id = "demo"', 'id = "other"'), "10-other.md")
    bad = write(tmp_path, GOOD.replace('controller == "PD"\n', "result[0]\n"), "11-bad.md")
    write(tmp_path, "not a lesson either", "12-worse.md")
    lessons, problems = load_lessons_report(tmp_path)
    assert [lesson.id for lesson in lessons] == ["demo", "other"]
    assert problems == (
        LessonProblem(bad, 22, "step 1 (First step): Subscript is not allowed in a check"),
        LessonProblem(
            tmp_path / "12-worse.md", 1, "a lesson starts with +++ TOML front matter +++"
        ),
    )
    assert [lesson.id for lesson in load_lessons(tmp_path)] == ["demo", "other"]


def test_duplicate_ids_keep_the_first_file(tmp_path):
    """A second file with an id already loaded is a problem at its id line, not a lesson."""
    write(tmp_path, GOOD, "a.md")
    write(tmp_path, GOOD, "b.md")
    lessons, problems = load_lessons_report(tmp_path)
    assert [Path(lesson.source).name for lesson in lessons] == ["a.md"]
    assert [str(p) for p in problems] == [
        "b.md:2: duplicate lesson id 'demo' (also in a.md); this file is not loaded"
    ]


def test_a_missing_folder_has_no_lessons(tmp_path):
    """A folder that does not exist gives no lessons and no problems."""
    assert load_lessons_report(tmp_path / "nope") == ((), ())


def test_authors_guide_lists_exactly_the_check_names():
    """lessons/README.md's "Names a check can read" section lists exactly context.NAMES."""
    text = (Path(__file__).parents[2] / "lessons" / "README.md").read_text(encoding="utf-8")
    section = text.split("## Names a check can read", 1)[1].split("\n## ", 1)[0]
    listed = set(re.findall(r"`([a-z_]+(?:\.[A-Za-z_]+)?)`", section))
    assert listed == set(NAMES)


def test_the_studio_serves_the_good_lessons_of_a_folder_with_a_bad_one(tmp_path):
    """A Studio on a folder with one hostile lesson offers the others (no start-up error) and
    says which file it left out."""
    from robolab.app import Studio

    write(tmp_path, GOOD, "09-demo.md")
    write(tmp_path, GOOD.replace('controller == "PD"\n', "().__class__\n"), "10-bad.md")
    studio = Studio(host="127.0.0.1", port=0, lessons_dir=tmp_path)
    try:
        assert [lesson.id for lesson in studio.lessons] == ["demo"]
        assert studio.lesson_warning.startswith("lessons not loaded: ")
        assert "10-bad.md:" in studio.lesson_warning
    finally:
        studio.stop()
