"""``robolab shot --lesson ID --all-steps``: one solved picture per step and an offline page."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from PIL import Image

from robolab.cli import main
from robolab.tools import browser as br
from robolab.tools import shot

LESSON = """+++
id = "short"
title = "1. A short lesson"
order = 1
summary = "Two steps for the handout test."
equations = ["176.30"]
+++
PD control is $K(s) = K_D s + K_p$.

## Start with P
A reading step.

```set
preset = "handbook"
overshoot_pct = 5
settling_time = 1.0
controller = "P"
gain_mode = "from specs"
```

## Switch to PD
Try this: switch to PD; the zero at $-K_p/K_D$ adds overshoot.

$$
\\frac{K_m (K_D s + K_p)}{T_m s^2 + (1 + K_m K_D) s + K_m K_p}
$$

```solution
controller = "PD"
```

```check
controller == "PD" and result.overshoot > 0.12
```

Hint: the controller dropdown.
"""


@pytest.mark.browser
def test_all_steps_writes_a_picture_per_step_and_an_offline_page(
    chromium: Any, tmp_path: Path
) -> None:
    """Each step is shot solved at --size; index.html shows them with MathML, no network."""
    lessons = tmp_path / "lessons"
    lessons.mkdir()
    (lessons / "01-short.md").write_text(LESSON, encoding="utf-8")
    out = tmp_path / "handout"
    result = shot.take_handout(out, "short", size=(640, 480), browser=chromium, lessons_dir=lessons)
    assert result.index == out / "index.html"
    assert result.pictures == (out / "step-01.png", out / "step-02.png")
    for p in result.pictures:
        assert Image.open(p).size == (640, 480)
    first, second = result.shots
    assert first.values["controller"] == "P" and second.values["controller"] == "PD"
    assert second.readiness.state == "ready" and second.errors == {}

    page = br.new_page(chromium, (1000, 800))
    requested: list[str] = []
    page.on("request", lambda r: requested.append(r.url))
    try:
        page.goto(result.index.as_uri())
        page.wait_for_function(
            "() => [...document.images].every(i => i.complete && i.naturalWidth > 0)",
            timeout=30_000,
        )
        seen = page.evaluate(
            """() => ({
              widths: [...document.images].map(i => i.naturalWidth),
              titles: [...document.querySelectorAll('h2')].map(h => h.textContent),
              math: document.querySelectorAll('math').length,
              blocks: [...document.querySelectorAll('math[display="block"]')]
                .map(m => m.getBoundingClientRect().height > 20),
              ns: document.querySelector('math').namespaceURI,
            })"""
        )
    finally:
        page.context.close()
    assert seen == {
        "widths": [640, 640],
        "titles": ["Step 1: Start with P", "Step 2: Switch to PD"],
        "math": 3,
        "blocks": [True],
        "ns": "http://www.w3.org/1998/Math/MathML",
    }
    assert requested and all(u.startswith("file://") for u in requested), requested


@pytest.mark.browser
def test_cli_all_steps_saves_the_handout(chromium: Any, tmp_path: Path) -> None:
    """`robolab shot --lesson ID --all-steps --out DIR` exits 0 and names what it saved."""
    lessons = tmp_path / "lessons"
    lessons.mkdir()
    (lessons / "01-short.md").write_text(LESSON, encoding="utf-8")
    out = tmp_path / "handout"
    env = {**os.environ, "ROBOLAB_LESSONS": str(lessons)}
    r = subprocess.run(
        [
            *(sys.executable, "-m", "robolab", "shot", "--lesson", "short", "--all-steps"),
            *("--size", "320x240", "--out", str(out)),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )
    assert (r.returncode, r.stderr) == (0, "")
    assert r.stdout == f"robolab shot: saved {out / 'index.html'} and 2 pictures (320x240)\n"
    assert sorted(p.name for p in out.iterdir()) == ["index.html", "step-01.png", "step-02.png"]
    assert Image.open(out / "step-02.png").size == (320, 240)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--all-steps"], "robolab shot: --all-steps needs --lesson ID"),
        (
            ["--all-steps", "--lesson", "pd-zero", "--step", "2"],
            "robolab shot: --all-steps shows every step solved: drop --step/--solved",
        ),
        (
            ["--all-steps", "--lesson", "pd-zero", "--set", "Kp=1"],
            "robolab shot: --all-steps takes no --set or --controller",
        ),
    ],
)
def test_all_steps_option_errors_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], message: str
) -> None:
    """Wrong --all-steps combinations exit 2 with a message, before any browser starts."""
    code = main(["shot", *args, "--out", str(tmp_path / "h")])
    assert (code, capsys.readouterr().err.strip()) == (2, message)
    assert not (tmp_path / "h").exists()


def test_all_steps_refuses_a_png_out(tmp_path: Path) -> None:
    """--out must be a folder with --all-steps."""
    from robolab.errors import ParameterError

    with pytest.raises(ParameterError) as info:
        shot.take_handout(tmp_path / "x.png", "pd-zero")
    assert (
        str(info.value) == f"--out must name a folder with --all-steps (got '{tmp_path / 'x.png'}')"
    )
