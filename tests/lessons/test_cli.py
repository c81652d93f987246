"""``robolab lessons``: listing, --check exit codes and messages, and ``new``."""

from __future__ import annotations

from pathlib import Path

import pytest

from robolab.cli import main
from robolab.lessons import load_lesson

LESSON = """+++
id = "{id}"
title = "{title}"
order = {order}
summary = "A demo."
equations = ["176.30"]
+++
Intro with $K_p$.

## Switch to PD
```set
preset = "handbook"
controller = "P"
gain_mode = "from specs"
```

```solution
controller = "PD"
```

```check
{check}
```

## Read
Nothing to check.
"""
"""A lesson whose check (line 22) fails before its solution and passes after it."""


def lesson(directory: Path, name: str, **fields: object) -> Path:
    """Write LESSON with ``fields`` (id, title, order, check) as ``directory/name``."""
    values = {"id": "demo", "title": "Demo", "order": 1, "check": 'controller == "PD"'}
    values.update(fields)
    p = directory / name
    p.write_text(LESSON.format(**values), encoding="utf-8")
    return p


def run(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``robolab lessons ARGS`` in this process: (exit code, stdout, stderr)."""
    code = main(["lessons", *args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_list_shows_id_steps_title_and_equations(tmp_path, capsys):
    """The listing has one row per lesson, sorted by order, and exits 0."""
    lesson(tmp_path, "02-b.md", id="second", title="2. Second", order=2)
    lesson(tmp_path, "01-a.md", id="first", title="1. First", order=1)
    code, out, err = run(capsys, "--dir", str(tmp_path))
    assert (code, err) == (0, "")
    assert out.splitlines() == [
        "ID      STEPS  TITLE      EQUATIONS",
        "first       2  1. First   176.30",
        "second      2  2. Second  176.30",
        f"robolab lessons: 2 lessons in {tmp_path}",
    ]


def test_list_reports_files_that_do_not_load(tmp_path, capsys):
    """A bad file is a file:line line on stderr and exit 1; the good lessons are listed."""
    lesson(tmp_path, "01-a.md")
    bad = lesson(tmp_path, "02-b.md", id="b", check="result[0] > 1")
    code, out, err = run(capsys, "--dir", str(tmp_path))
    assert code == 1
    assert out.splitlines()[1].startswith("demo ")
    assert err == f"{bad}:22: step 1 (Switch to PD): Subscript is not allowed in a check\n"


def test_check_passes_a_good_folder(tmp_path, capsys):
    """--check on a good folder replays every lesson and exits 0."""
    lesson(tmp_path, "01-a.md")
    code, out, err = run(capsys, "--check", "--dir", str(tmp_path))
    assert (code, out, err) == (0, "robolab lessons: 1 lesson file checked, no problems\n", "")


def test_check_reports_every_problem_as_file_line(tmp_path, capsys):
    """Parse errors, math warnings, bad choices and replay failures: one line each, exit 1."""
    hostile = lesson(tmp_path, "01-a.md", id="a", check="__import__('os').system('x')")
    early = lesson(tmp_path, "02-b.md", id="b", check='gain_mode == "from specs"')
    math = tmp_path / "03-c.md"
    math.write_text(
        LESSON.format(id="c", title="C", order=3, check='controller == "PD"').replace(
            "$K_p$", "$\\frac{K_p$"
        ),
        encoding="utf-8",
    )
    choice = lesson(tmp_path, "04-d.md", id="d")
    choice.write_text(choice.read_text().replace('controller = "PD"', 'controller = "PX"'))
    code, out, err = run(capsys, "--check", "--dir", str(tmp_path))
    assert (code, err) == (1, "")
    assert out.splitlines() == [
        f"{hostile}:22: step 1 (Switch to PD): a check may only call abs, approx, isfinite, "
        "max, min, round (got __import__('os').system)",
        f"{early}:21: step 1 (Switch to PD): the check already passes before its solution is "
        "applied",
        f"{math}:8: intro: cannot typeset $\\frac{{K_p$: unbalanced braces: 1 '{{' not closed",
        f"{choice}:17: step 1 (Switch to PD): solution block: controller must be one of P, PD, "
        "PID (got 'PX')",
        "robolab lessons: 4 lesson files checked, 4 problems",
    ]


def test_check_takes_files_and_ids(tmp_path, capsys):
    """--check FILE and --check ID check just those; an unknown id exits 2 listing the ids."""
    a = lesson(tmp_path, "01-a.md", id="a")
    lesson(tmp_path, "02-b.md", id="b", check="result[0]")
    assert run(capsys, "--check", "--dir", str(tmp_path), str(a))[0] == 0
    assert run(capsys, "--check", "--dir", str(tmp_path), "a")[0] == 0
    code, out, err = run(capsys, "--check", "--dir", str(tmp_path), "nosuch")
    assert (code, out) == (2, "")
    assert err == f"robolab lessons: no lesson file or id 'nosuch' in {tmp_path}; ids: a\n"


def test_new_writes_a_lesson_that_passes_check(tmp_path, capsys):
    """`new NAME` writes NN-NAME.md after the highest NN; it loads and passes --check."""
    lesson(tmp_path, "07-a.md", id="a")
    code, out, _ = run(capsys, "new", "my-topic", "--dir", str(tmp_path))
    path = tmp_path / "08-my-topic.md"
    assert code == 0 and path.is_file()
    assert out.startswith(f"robolab lessons: wrote {path} ")
    made = load_lesson(path)
    assert (made.id, made.title, made.order) == ("my-topic", "8. My topic", 8)
    assert made.warnings == () and "<math " in made.intro and len(made.steps) == 2
    assert run(capsys, "--check", "--dir", str(tmp_path), str(path))[:2] == (
        0,
        "robolab lessons: 1 lesson file checked, no problems\n",
    )


def test_new_refuses_bad_names_and_existing_lessons(tmp_path, capsys):
    """A bad NAME or an id already in the folder exits 2 and writes nothing."""
    first = lesson(tmp_path, "01-demo.md")
    code, _, err = run(capsys, "new", "Bad Name", "--dir", str(tmp_path))
    assert (code, err) == (
        2,
        "robolab lessons: NAME must be lowercase letters, digits and '-' (got 'Bad Name')\n",
    )
    code, _, err = run(capsys, "new", "demo", "--dir", str(tmp_path))
    assert (code, err) == (2, f"robolab lessons: a lesson with id 'demo' exists: {first}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["01-demo.md"]


def test_usage_errors_exit_2(tmp_path, capsys):
    """Stray arguments, `new` without NAME and a missing --dir exit 2 saying what to do."""
    assert run(capsys, "nosuch", "--dir", str(tmp_path))[::2] == (
        2,
        "robolab lessons: unexpected 'nosuch': use --check FILE|ID ... or new NAME\n",
    )
    assert run(capsys, "new", "--dir", str(tmp_path))[::2] == (
        2,
        "robolab lessons: usage: robolab lessons new NAME\n",
    )
    assert run(capsys, "--dir", str(tmp_path / "nope"))[::2] == (
        2,
        f"robolab lessons: no folder {tmp_path / 'nope'}\n",
    )
