"""``robolab lessons new NAME``: a template lesson file that loads and passes ``--check``.

The file is ``NN-NAME.md`` with NN one more than the highest number in the folder, so it
sorts last; it is created exclusively, so an existing file is never overwritten (another
author may be writing in the same folder).
"""

from __future__ import annotations

import re
from pathlib import Path

from .loader import lesson_files, load_lessons_report
from .parser import ID_PATTERN
from .problems import LessonError

__all__ = ["TEMPLATE", "new_lesson", "next_number"]

TEMPLATE = """+++
id = "{id}"
title = "{number}. {title}"
order = {number}
summary = "One line for the lesson menu: what the student learns."
equations = ["176.29", "176.30"]
+++
What the lesson is about, in a paragraph or two. Math is typeset: PD control is
$K(s) = K_D s + K_p$, and a formula on lines of its own is displayed:

$$
\\frac{{\\Theta(s)}}{{\\Theta_d(s)}}
  = \\frac{{K_m (K_D s + K_p)}}{{T_m s^2 + (1 + K_m K_D) s + K_m K_p}}
$$

## Read first
A reading step: it has no check, the student reads and presses *Next*. Its set block puts
the studio where the lesson starts.

```set
preset = "handbook"
overshoot_pct = 5
settling_time = 1.0
controller = "P"
gain_mode = "from specs"
```

## Switch to PD
Try this: switch the controller from P to PD. The zero at $-K_p/K_D$ adds overshoot.

```solution
controller = "PD"
```

```check
controller == "PD" and result.overshoot > 0
```

Hint: the controller dropdown is at the top of the Controller panel.
"""
"""The new file's text (``str.format`` fields: id, number, title)."""

_NUMBER = re.compile(r"^(\d+)-")


def next_number(directory: Path) -> int:
    """One more than the highest ``NN-`` prefix of the folder's lesson files (1 if none)."""
    numbers = [int(m.group(1)) for p in lesson_files(directory) if (m := _NUMBER.match(p.name))]
    return max(numbers, default=0) + 1


def new_lesson(directory: Path | str, name: str) -> Path:
    """Write the template as ``NN-name.md`` in ``directory`` (created if missing).

    Raises :class:`LessonError` when ``name`` is not a valid id, a lesson of the folder
    already has that id, or the file exists.
    """
    d = Path(directory)
    if not ID_PATTERN.match(name):
        raise LessonError(f"NAME must be lowercase letters, digits and '-' (got {name!r})")
    d.mkdir(parents=True, exist_ok=True)
    for lesson in load_lessons_report(d).lessons:
        if lesson.id == name:
            raise LessonError(f"a lesson with id {name!r} exists: {lesson.source}")
    number = next_number(d)
    path = d / f"{number:02d}-{name}.md"
    text = TEMPLATE.format(id=name, number=number, title=name.replace("-", " ").capitalize())
    try:
        with path.open("x", encoding="utf-8") as f:
            f.write(text)
    except FileExistsError:
        raise LessonError(f"{path} exists; not overwritten") from None
    return path
