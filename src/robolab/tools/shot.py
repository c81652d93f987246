"""``robolab shot``: a PNG of the studio, taken in headless Chromium, for lesson handouts.

Starts a :class:`robolab.app.Studio` on a free port of 127.0.0.1 in this process, opens it
in Debian's Chromium through Playwright (:mod:`robolab.tools.browser`), applies ``--set``
values to the session's inputs, waits for the readiness signal (status element, plots and
robot drawn; no fixed sleep), hides the software-rendering toast and saves the picture.

``--set NAME=VALUE`` goes through the session API (``Session.apply``, the call a lesson step
uses): the widgets show the new values and the session's worker recomputes exactly as in
class. Names are the keys of :data:`robolab.app.model.DEFAULTS` and, for robots with two or
more joints, the arm panels' ``robolab.app.arm_model.ARM_INPUTS``; values are parsed as
booleans, numbers or text and checked against the widget first (slider range, dropdown
options), so a bad value is a clear message, not a broken picture. Nothing is evaluated.

Exit codes: 0 saved; 2 bad option or value, unknown robot, no Chromium/Playwright; 1 the
studio did not become ready or hit an internal error.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager, suppress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ParameterError, RobolabError
from . import browser as br

__all__ = [
    "ORDER_FIRST",
    "ShotResult",
    "add_arguments",
    "apply_values",
    "input_names",
    "parse_sets",
    "parse_size",
    "parse_value",
    "run",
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
    """Names ``--set`` accepts: the studio's inputs, i.e. the keys of
    ``robolab.app.model.DEFAULTS`` then the multi-joint panels' ``ARM_INPUTS``."""
    from ..app.model import DEFAULTS

    names = list(DEFAULTS)
    names += [k for k in _arm_inputs() if k not in names]
    return tuple(names)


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


def _arm_inputs() -> tuple[str, ...]:
    from ..app.arm_model import ARM_INPUTS

    return tuple(ARM_INPUTS)


def _arm_label(name: str, raw: str) -> str:
    """The dropdown label of an arm choice given by key or label (KeyError if none)."""
    from ..app.arm_model import label_of

    return str(label_of(name, raw))


def _ordered(values: Mapping[str, Any]) -> list[tuple[str, Any]]:
    first = [(k, values[k]) for k in ORDER_FIRST if k in values]
    return first + [(k, v) for k, v in values.items() if k not in ORDER_FIRST]


def _dropdown_choice(name: str, raw: str, options: Sequence[str]) -> str:
    if raw in options:
        return raw
    # Options such as "w_nd (176.22)" are awkward to type: accept a case-insensitive
    # unique prefix ("w_nd", "zeta").
    hits = [o for o in options if o.lower().startswith(raw.lower())] if raw else []
    if len(hits) == 1:
        return hits[0]
    raise ParameterError(
        f"{name} must be one of {', '.join(repr(o) for o in options)} (got {raw!r})", name
    )


def typed_values(session: Any, values: Mapping[str, str]) -> dict[str, Any]:
    """``--set`` texts checked against the session's widgets and typed for ``Session.apply``.

    LogFields (motor constants, t_s, gains, V_max, step) keep the text as typed (the studio
    reports a bad number in its panel, as it does for a student); sliders take numbers in
    their range; checkboxes booleans; dropdowns one of their options or a unique prefix of
    one (a preset also by its key, e.g. ``ctms``). Gains are typed only with
    ``gain_mode=manual``: in "from specs" mode the design overwrites them. Raises
    :class:`ParameterError` naming the input and what it accepts.
    """
    from ..app.model import GAIN_MODES
    from ..app.presets import preset_by_name

    # The session's panels hold the multi-joint widgets too (for robots with 2+ joints).
    fields: dict[str, Any] = session.panels.fields
    inputs: dict[str, Any] = session.panels.inputs
    arm = getattr(session, "arm_panels", None)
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
        handle = inputs.get(name)
        if handle is None:
            if arm is None and name in _arm_inputs():
                raise ParameterError(
                    f"input {name!r} belongs to the multi-joint panels: use a robot with two "
                    "or more joints (e.g. --robot planar_2r)",
                    name,
                )
            raise ParameterError(f"input {name!r} is not in this studio's panels", name)
        kind = type(handle).__name__
        if kind.startswith("GuiDropdown"):
            options = tuple(str(o) for o in handle.options)
            # A key names the same choice as its label: "ctms" for the CTMS preset,
            # "computed_torque" for an arm controller.
            if name == "preset":
                with suppress(KeyError):
                    raw = preset_by_name(raw).name
            elif arm is not None:
                with suppress(KeyError):
                    raw = _arm_label(name, raw)
            choice = _dropdown_choice(name, raw, options)
            if name == "gain_mode":
                mode = choice
            out[name] = choice
        elif kind.startswith("GuiCheckbox"):
            v = parse_value(raw)
            if not isinstance(v, bool):
                raise ParameterError(f"{name} must be true or false (got {raw!r})", name)
            out[name] = v
        elif kind.startswith(("GuiSlider", "GuiNumber")):
            v = parse_value(raw)
            lo, hi = float(handle.min), float(handle.max)
            if isinstance(v, bool) or not isinstance(v, float) or not math.isfinite(v):
                raise ParameterError(
                    f"{name} must be a number in [{lo:g}, {hi:g}] (got {raw!r})", name
                )
            if not lo <= v <= hi:
                raise ParameterError(f"{name} must be in [{lo:g}, {hi:g}] (got {raw!r})", name)
            out[name] = v
        else:
            out[name] = raw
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
) -> ShotResult:
    """Save a PNG of a fresh studio to ``out`` and return what was shown.

    ``values`` are ``--set`` texts by input name (see :func:`apply_values`); ``browser``
    reuses a launched Playwright browser (tests), else one is started and closed.
    ``lesson`` opens that lesson in the lesson pane at ``step`` (1-based) as a student who
    has done the steps before it sees it (their settings and "Show me" solutions replayed,
    then the step's own settings); ``solved`` also applies the step's solution. ``values``
    are applied last. Raises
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
    studio = Studio(host="127.0.0.1", port=0, robot=robot, lesson=lesson)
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
                if not session.wait_settled(timeout_s):
                    raise TimeoutError(f"the studio did not compute within {timeout_s:g} s")
                frame = session.last_frame
                errors: dict[str, str] = {}
                if frame is not None:  # the single-joint panels' messages, then the arm's
                    errors = {**frame.errors, **(frame.arm.errors if frame.arm else {})}
                if session.robot is None:
                    note = str(session.panels.anim_note.content).lstrip("⚠ ")
                    raise RobolabError(f"the robot could not be drawn: {note or 'unknown'}")
                ready = br.wait_until_ready(
                    page,
                    timeout_s=timeout_s,
                    min_frame=session.frames,
                    # An invalid input, or an unstable first design, leaves the time plots
                    # empty: wait for them only when a good frame has been pushed.
                    time_plots=session.last_good is not None,
                    allow_error=True,
                )
                if session.internal_errors:
                    raise RuntimeError(
                        "internal error in the studio:\n" + session.internal_errors[-1]
                    )
                out.parent.mkdir(parents=True, exist_ok=True)
                page.screenshot(path=str(out), animations="disabled", caret="hide")
                return ShotResult(out, size, ready, errors, session.values())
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
    pane = session.lesson_pane
    if pane is None or pane.lesson is None:
        raise RobolabError("the studio opened without its lesson pane")
    for i in range(step - 1):
        pane.go(i)
        pane.solve()
    pane.go(step - 1)
    if solved:
        pane.solve()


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
    parser.add_argument("--out", required=True, metavar="FILE.png", help="PNG file to write")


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
