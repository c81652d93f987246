"""``robolab shot``: a PNG of the studio, taken in headless Chromium, for lesson handouts.

Starts a :class:`robolab.app.Studio` on a free port of 127.0.0.1 in this process, opens it
in Debian's Chromium through Playwright (:mod:`robolab.tools.browser`), applies ``--set``
values to the session's inputs, waits for the readiness signal (status element, plots and
robot drawn; no fixed sleep), hides the software-rendering toast and saves the picture.

``--set NAME=VALUE`` goes through the session API (``Session.apply``, the call a lesson step
uses): the widgets show the new values and the session's worker recomputes exactly as in
class. Names are the studio's inputs (:data:`robolab.inputs.INPUTS`; the arm's only for
robots with two or more joints); values are parsed as booleans, numbers or text and checked
against the input table first (:func:`robolab.inputs.check`: ranges, choices), so a bad
value is a clear message, not a broken picture. Nothing is evaluated.

``--lesson ID --all-steps --out DIR`` writes a handout instead (:func:`take_handout`): one
PNG per step, each solved as ``--step N --solved`` shows it (one studio, the steps replayed
in order), and ``DIR/index.html`` with each step's title and text (math typeset as MathML)
beside its picture, offline (inline style, pictures by relative name).

Exit codes: 0 saved; 2 bad option or value, unknown robot, no Chromium/Playwright; 1 the
studio did not become ready or hit an internal error.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError, RobolabError
from . import browser as br

__all__ = [
    "ORDER_FIRST",
    "HandoutResult",
    "ShotResult",
    "add_arguments",
    "apply_values",
    "input_names",
    "parse_sets",
    "parse_size",
    "parse_value",
    "run",
    "take_handout",
    "take_shot",
    "typed_values",
]

SIZE_LIMITS = ((320, 7680), (240, 4320))
"""Allowed (min, max) viewport width and height [CSS px]."""

ORDER_FIRST = ("preset", "gain_mode", "controller")
"""Inputs applied before the others: a preset overwrites the motor constants and the spec,
and the gain mode and structure decide which gain boxes take typed values."""

_GAIN_FIELDS = ("Kp", "Kd", "Ki")
_TRUE = ("true", "yes", "on")
_FALSE = ("false", "no", "off")


def input_names() -> tuple[str, ...]:
    """Names ``--set`` accepts: the studio's inputs (:data:`robolab.inputs.INPUTS`) but
    ``robot`` (use ``--robot``)."""
    from ..inputs import INPUTS

    return tuple(k for k in INPUTS if k != "robot")


def parse_size(text: str) -> tuple[int, int]:
    """``"1280x800"`` -> (1280, 800); :class:`ParameterError` naming the form and limits."""
    m = re.fullmatch(r"\s*(\d{1,5})\s*[xX×]\s*(\d{1,5})\s*", text or "")
    (wlo, whi), (hlo, hhi) = SIZE_LIMITS
    form = (
        f"--size must be WIDTHxHEIGHT in pixels, width {wlo}..{whi} and height {hlo}..{hhi}, "
        f"e.g. 1280x800 (got {text!r})"
    )
    if m is None:
        raise ParameterError(form, "size")
    w, h = int(m.group(1)), int(m.group(2))
    if not (wlo <= w <= whi and hlo <= h <= hhi):
        raise ParameterError(form, "size")
    return w, h


def parse_value(text: str) -> bool | float | str:
    """A ``--set`` value: true/false/yes/no/on/off -> bool, a number -> float, else the text."""
    s = text.strip()
    low = s.lower()
    if low in _TRUE:
        return True
    if low in _FALSE:
        return False
    try:
        return float(s)
    except ValueError:
        return s


def parse_sets(items: Sequence[str], names: Sequence[str] | None = None) -> dict[str, str]:
    """``["Kp=2", "full=false"]`` -> {"Kp": "2", "full": "false"} (raw text, checked names).

    An unknown name raises :class:`ParameterError` listing the valid ones; so does an item
    without ``=``. Later items win.
    """
    valid = tuple(names) if names is not None else input_names()
    out: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise ParameterError(f"--set wants NAME=VALUE (got {item!r})", "set")
        if name not in valid:
            raise ParameterError(
                f"unknown input {name!r} for --set; valid names: {', '.join(valid)}", name
            )
        out[name] = value.strip()
    return out


def _ordered(values: Mapping[str, Any]) -> list[tuple[str, Any]]:
    first = [(k, values[k]) for k in ORDER_FIRST if k in values]
    return first + [(k, v) for k, v in values.items() if k not in ORDER_FIRST]


def _choice_text(name: str, raw: str) -> str:
    """A choice given by key, label or a case-insensitive unique prefix of a label
    ("w_nd" for "w_nd (176.22)"); the text unchanged when none fits (check() says so)."""
    from ..inputs import INPUTS

    row = INPUTS[name]
    if raw in row.keys or raw in row.labels:
        return raw
    hits = [lab for lab in row.labels if raw and lab.lower().startswith(raw.lower())]
    return hits[0] if len(hits) == 1 else raw


def typed_values(session: Any, values: Mapping[str, str]) -> dict[str, Any]:
    """``--set`` texts checked against the input table and typed for ``Session.apply``.

    Text fields (motor constants, t_s, gains, V_max, step) keep the text as typed (the studio
    reports a bad number in its panel, as it does for a student); the other inputs must be
    what the table accepts (numbers in range, true/false, a choice by key, label or a unique
    prefix of a label). Gains are typed only with ``gain_mode=manual``: in "from specs" mode
    the design overwrites them. Raises :class:`ParameterError` naming the input and what it
    accepts.
    """
    from ..app.model import GAIN_MODES
    from ..inputs import INPUTS, check

    fields: dict[str, Any] = session.panels.fields
    inputs: dict[str, Any] = session.panels.inputs
    mode = str(session.values().get("gain_mode", GAIN_MODES[0]))
    out: dict[str, Any] = {}
    for name, raw in _ordered(values):
        if name in fields:
            if name in _GAIN_FIELDS and mode != GAIN_MODES[1]:
                raise ParameterError(
                    f"{name} is designed from the specs in gain mode {mode!r}; add "
                    f"--set gain_mode=manual to type the gains",
                    name,
                )
            out[name] = raw
            continue
        if name not in inputs:
            if INPUTS[name].arm and not session.arm:
                raise ParameterError(
                    f"input {name!r} belongs to the multi-joint panels: use a robot with two "
                    "or more joints (e.g. --robot planar_2r)",
                    name,
                )
            raise ParameterError(f"input {name!r} is not in this studio's panels", name)
        row = INPUTS[name]
        value: Any = _choice_text(name, raw) if row.kind == "choice" else parse_value(raw)
        out[name] = check(name, value, robot=session.robot_model)
        if name == "gain_mode":
            mode = out[name]
    return out


def apply_values(session: Any, values: Mapping[str, str]) -> dict[str, Any]:
    """Check ``--set`` texts (:func:`typed_values`) and set them all through
    ``Session.apply`` (one recomputation, the widgets show the new values); returns them."""
    typed = typed_values(session, values)
    if typed:
        session.apply(typed)
    return typed


@dataclass(frozen=True)
class ShotResult:
    """What :func:`take_shot` saved."""

    path: Path
    """The PNG written."""
    size: tuple[int, int]
    """Viewport (width, height) [CSS px]."""
    readiness: br.Readiness
    """What the page showed when it was taken."""
    errors: dict[str, str]
    """Panel messages of the last frame (empty for a valid design)."""
    values: dict[str, Any]
    """The session's inputs when the picture was taken."""


@contextmanager
def _browser(given: Any) -> Iterator[Any]:
    if given is not None:
        yield given
        return
    with br.chromium_browser() as b:
        yield b


def take_shot(
    out: str | Path,
    *,
    robot: str | Path | None = None,
    values: Mapping[str, str] | None = None,
    size: tuple[int, int] = br.DEFAULT_SIZE,
    scale: float = 1.0,
    timeout_s: float = 120.0,
    browser: Any = None,
    lesson: str | None = None,
    step: int = 1,
    solved: bool = False,
    design: Any = None,
) -> ShotResult:
    """Save a PNG of a fresh studio to ``out`` and return what was shown.

    ``values`` are ``--set`` texts by input name (see :func:`apply_values`); ``browser``
    reuses a launched Playwright browser (tests), else one is started and closed.
    ``lesson`` opens that lesson in the lesson pane at ``step`` (1-based) as a student who
    has done the steps before it sees it (their settings and "Show me" solutions replayed,
    then the step's own settings); ``solved`` also applies the step's solution. ``design``
    (a :class:`robolab.classroom.Design`) is where the studio starts, before the lesson
    step; ``values`` are applied last. Raises
    :class:`robolab.errors.RobolabError` for bad values or robots,
    :class:`robolab.tools.browser.BrowserUnavailable` without Chromium, ``TimeoutError``
    (Playwright's) when the page does not become ready, ``RuntimeError`` on an internal
    error in the session.
    """
    from ..app import Studio

    out = Path(out)
    if out.suffix.lower() != ".png":
        raise ParameterError(f"--out must name a .png file (got {str(out)!r})", "out")
    checked = parse_sets([f"{k}={v}" for k, v in (values or {}).items()])
    _check_lesson_step(lesson, step, solved)
    if browser is None:
        br.require_chromium()
    studio = Studio(host="127.0.0.1", port=0, robot=robot, lesson=lesson, design=design)
    try:
        with _browser(browser) as b:
            page = br.new_page(b, size, scale=scale)
            try:
                page.goto(studio.url, timeout=timeout_s * 1000)
                sessions = studio.wait_sessions(1, timeout=timeout_s)
                if not sessions:
                    raise TimeoutError(f"no studio session within {timeout_s:g} s")
                session = sessions[0]
                if lesson is not None:
                    _open_step(session, step, solved)
                apply_values(session, checked)
                return _capture(session, page, out, size, timeout_s)
            finally:
                page.context.close()
    finally:
        studio.stop()


def _check_lesson_step(lesson: str | None, step: int, solved: bool) -> None:
    """ParameterError (or LessonError) for an unknown lesson or a step outside it."""
    from ..lessons import find_lesson

    if lesson is None:
        if step != 1 or solved:
            raise ParameterError("--step and --solved need --lesson ID", "step")
        return
    n = len(find_lesson(lesson).steps)
    if not 1 <= step <= n:
        raise ParameterError(f"--step must be in 1..{n} for lesson {lesson!r} (got {step})", "step")


def _open_step(session: Any, step: int, solved: bool) -> None:
    """Bring the session's lesson pane to ``step`` as a student who did the steps before."""
    pane = _lesson_pane(session)
    if pane is None or pane.lesson is None:
        raise RobolabError("the studio opened without its lesson pane")
    for i in range(step - 1):
        pane.go(i)
        pane.solve()
    pane.go(step - 1)
    if solved:
        pane.solve()


@dataclass(frozen=True)
class HandoutResult:
    """What :func:`take_handout` saved."""

    index: Path
    """The handout page (``index.html``)."""
    pictures: tuple[Path, ...]
    """One PNG per step, in step order (``step-01.png``, ...)."""
    shots: tuple[ShotResult, ...]
    """What each picture showed."""


def _capture(
    session: Any, page: Any, out: Path, size: tuple[int, int], timeout_s: float
) -> ShotResult:
    """Wait until the session's newest frame is drawn in ``page``, then save ``out``
    (the waits of :func:`take_shot`): first the page's window size has reached the studio
    (it lays the page out for it), then the frame, then the drawing."""
    _wait_layout(session, min(timeout_s, 30.0))
    if not session.wait_settled(timeout_s):
        raise TimeoutError(f"the studio did not compute within {timeout_s:g} s")
    frame = session.last_frame
    errors: dict[str, str] = {}
    if frame is not None:
        errors = {**frame.errors, **(frame.arm.errors if frame.arm else {})}
    if session.pane("scene").robot is None:
        note = str(session.panels.anim_note.content).lstrip("⚠ ")
        raise RobolabError(f"the robot could not be drawn: {note or 'unknown'}")
    ready = br.wait_until_ready(
        page,
        timeout_s=timeout_s,
        min_frame=session.frames,
        time_plots=session.last_good is not None,
        allow_error=True,
    )
    if session.internal_errors:
        raise RuntimeError("internal error in the studio:\n" + session.internal_errors[-1])
    page.screenshot(path=str(out), animations="disabled", caret="hide")
    return ShotResult(out, size, ready, errors, session.values())


def _wait_layout(session: Any, timeout_s: float) -> None:
    """Until the view pane has the page's window size (and applied its layout), or timeout:
    a picture at --size 390x844 must show the phone column, not the first layout."""
    try:
        view = session.pane("view")
    except KeyError:
        return
    deadline = time.monotonic() + timeout_s
    while view.viewport is None and time.monotonic() < deadline:
        time.sleep(0.05)


def _lesson_pane(session: Any) -> Any:
    """The session's lesson pane, or None when the studio has no lessons."""
    try:
        return session.pane("lesson")
    except KeyError:
        return None


def take_handout(
    out_dir: str | Path,
    lesson: str,
    *,
    robot: str | Path | None = None,
    size: tuple[int, int] = br.DEFAULT_SIZE,
    scale: float = 1.0,
    timeout_s: float = 120.0,
    browser: Any = None,
    lessons_dir: Path | None = None,
) -> HandoutResult:
    """Save a handout of ``lesson`` in ``out_dir``: ``step-NN.png`` per step and
    ``index.html`` (:func:`robolab.lessons.handout.handout_html`).

    Step N's picture is what ``take_shot(lesson=..., step=N, solved=True)`` shows: one
    studio and page, the lesson pane taken through the steps in order, each solved ("Show
    me") before the next opens. ``lessons_dir`` is the lesson folder (default the studio's).
    Raises as :func:`take_shot` does; a ``.png`` or file ``out_dir`` is a ParameterError.
    """
    from ..app import Studio
    from ..lessons import find_lesson, load_lessons
    from ..lessons.handout import handout_html

    out_dir = Path(out_dir)
    if out_dir.suffix.lower() == ".png" or (out_dir.exists() and not out_dir.is_dir()):
        raise ParameterError(
            f"--out must name a folder with --all-steps (got {str(out_dir)!r})", "out"
        )
    chosen = find_lesson(lesson, load_lessons(lessons_dir))
    if browser is None:
        br.require_chromium()
    studio = Studio(host="127.0.0.1", port=0, robot=robot, lesson=lesson, lessons_dir=lessons_dir)
    shots: list[ShotResult] = []
    try:
        with _browser(browser) as b:
            page = br.new_page(b, size, scale=scale)
            try:
                page.goto(studio.url, timeout=timeout_s * 1000)
                sessions = studio.wait_sessions(1, timeout=timeout_s)
                if not sessions:
                    raise TimeoutError(f"no studio session within {timeout_s:g} s")
                session = sessions[0]
                pane = _lesson_pane(session)
                if pane is None or pane.lesson is None:
                    raise RobolabError("the studio opened without its lesson pane")
                chosen = pane.lesson
                out_dir.mkdir(parents=True, exist_ok=True)
                for i in range(len(chosen.steps)):
                    # The steps before were opened and solved in this order, exactly the
                    # replay _open_step(session, i + 1, solved=True) does from a fresh pane.
                    pane.go(i)
                    pane.solve()
                    out = out_dir / f"step-{i + 1:02d}.png"
                    shots.append(_capture(session, page, out, size, timeout_s))
            finally:
                page.context.close()
    finally:
        studio.stop()
    pictures = tuple(s.path for s in shots)
    index = out_dir / "index.html"
    index.write_text(handout_html(chosen, [p.name for p in pictures]), encoding="utf-8")
    return HandoutResult(index, pictures, tuple(shots))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Options of ``robolab shot``."""
    parser.description = (
        "Save a PNG of the studio for a handout: starts a studio on a free port, opens it in "
        "headless Chromium (Debian's package; WebGL through SwiftShader), waits until the "
        "plots and the robot are drawn, and saves the picture."
    )
    parser.add_argument(
        "--robot",
        default=None,
        metavar="NAME|PATH.urdf",
        help="robot shown in 3D, as for `robolab serve --robot` (default single_link)",
    )
    parser.add_argument(
        "--controller",
        choices=("P", "PD", "PID"),
        default=None,
        help="controller structure (same as --set controller=...)",
    )
    parser.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a studio input before the picture, e.g. --set overshoot_pct=10 "
        "--set settling_time=0.5 --set preset=ctms --set full=false; repeatable. Gains "
        "need --set gain_mode=manual. An unknown NAME lists the valid ones.",
    )
    parser.add_argument(
        "--size",
        default=f"{br.DEFAULT_SIZE[0]}x{br.DEFAULT_SIZE[1]}",
        metavar="WxH",
        help="browser window in CSS pixels (default %(default)s)",
    )
    parser.add_argument(
        "--scale",
        type=float,
        default=1.0,
        help="device scale factor: 2 gives a picture twice as wide and high (print)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=120.0,
        metavar="SECONDS",
        help="give up when the studio is not drawn within this time (default %(default)s)",
    )
    parser.add_argument(
        "--open",
        default=None,
        metavar="CODE|FILE",
        help="start from a shared design: a share code of the class directory (K7F-29Q, with "
        "--class-dir) or a design file (.json), as `robolab serve --open`",
    )
    parser.add_argument(
        "--class-dir",
        default=None,
        metavar="DIR",
        help="the class directory a share code is looked up in (default: robolab serve's)",
    )
    parser.add_argument(
        "--lesson",
        default=None,
        metavar="ID",
        help="open this lesson (e.g. pd-zero) in the lesson pane, as `robolab serve --lesson`",
    )
    parser.add_argument(
        "--step",
        type=int,
        default=1,
        metavar="N",
        help="with --lesson: show step N (1-based) as a student who did the steps before it "
        "sees it (their settings and solutions replayed); default 1",
    )
    parser.add_argument(
        "--solved",
        action="store_true",
        help='with --lesson: also apply the step\'s "Show me" solution (its check then passes)',
    )
    parser.add_argument(
        "--all-steps",
        action="store_true",
        help="with --lesson: a handout, one PNG per step (each solved) and index.html with "
        "each step's text beside its picture; --out names the folder",
    )
    parser.add_argument(
        "--out",
        required=True,
        metavar="FILE.png",
        help="PNG file to write (with --all-steps: the handout's folder)",
    )


def run(args: argparse.Namespace) -> int:
    """Take the picture; print where it went (exit 0) or why not (exit 1 or 2)."""
    try:
        size = parse_size(args.size)
        if not (math.isfinite(args.scale) and 0.5 <= args.scale <= 4):
            raise ParameterError(f"--scale must be in [0.5, 4] (got {args.scale:g})", "scale")
        if not (math.isfinite(args.timeout) and args.timeout > 0):
            raise ParameterError(f"--timeout must be positive (got {args.timeout:g})", "timeout")
        values = parse_sets(args.sets)
        if args.controller:
            values["controller"] = args.controller
        if getattr(args, "all_steps", False):
            return _run_handout(args, size, values)
        design = _design(args) if args.open else None
        result = take_shot(
            args.out,
            robot=args.robot,
            values=values,
            size=size,
            scale=args.scale,
            timeout_s=args.timeout,
            lesson=args.lesson,
            step=args.step,
            solved=args.solved,
            design=design,
        )
    except br.BrowserUnavailable as exc:
        print(f"robolab shot: {exc}", file=sys.stderr)
        return 2
    except RobolabError as exc:
        print(f"robolab shot: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # Playwright's TimeoutError, an internal error: say it plainly
        print(f"robolab shot: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    for panel, msg in result.errors.items():
        print(f"robolab shot: warning: the {panel} panel shows: {msg}", file=sys.stderr)
    w, h = result.size
    print(f"robolab shot: saved {result.path} ({w}x{h}, ready in {result.readiness.seconds:.1f} s)")
    return 0


def _design(args: argparse.Namespace) -> Any:
    """The design of ``--open`` (a file, or a code of ``--class-dir``)."""
    from ..app.serve_cmd import open_design
    from ..classroom.cli import default_class_dir

    class_dir = args.class_dir if args.class_dir is not None else default_class_dir()
    return open_design(args.open, class_dir)


def _run_handout(args: argparse.Namespace, size: tuple[int, int], values: dict[str, str]) -> int:
    """``--all-steps``: the handout of ``--lesson`` (errors propagate to :func:`run`)."""
    if args.lesson is None:
        raise ParameterError("--all-steps needs --lesson ID", "all_steps")
    if args.step != 1 or args.solved:
        raise ParameterError("--all-steps shows every step solved: drop --step/--solved", "step")
    if values:
        raise ParameterError("--all-steps takes no --set or --controller", "set")
    result = take_handout(
        args.out,
        args.lesson,
        robot=args.robot,
        size=size,
        scale=args.scale,
        timeout_s=args.timeout,
    )
    for n, shot in enumerate(result.shots, start=1):
        for panel, msg in shot.errors.items():
            print(
                f"robolab shot: warning: step {n}: the {panel} panel shows: {msg}",
                file=sys.stderr,
            )
    w, h = size
    print(f"robolab shot: saved {result.index} and {len(result.pictures)} pictures ({w}x{h})")
    return 0
