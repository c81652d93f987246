"""Every number a lesson states is one the studio computes, and none is left unaccounted for.

Each number in a lesson's text (title, summary, intro, steps and hints; not its set, solution
and check blocks) is covered by one entry of :data:`CLAIMS`:

- :class:`Computed`: the number as printed equals what robolab computes, rounded to the digits
  shown. Most values come from :func:`robolab.app.model.compute` of the studio state the
  lesson replay reaches at a step (before or after its solution), exactly what a student sees.
- :class:`Fact`: a statement the test checks with a predicate (a bound, a sweep, a message).
- :class:`Given`: a constant of a formula or a rule ("the 3x rule", "2 % settling"), which is
  not a result and needs no computing; the reason is written down.

Equation, section and lesson references (176.33, chapter 176, lesson 4), the lesson number in
the title, names such as "2R" and "3D", and the constants of a ``$...$`` formula are not
stated results; the one exception is the last number of a formula after its last "="
(``$K_p = 1/(4 K_m T_m) = 0.25$``, but not the 0 of an equation ``... = 0``), which must be
covered like any other.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from robolab import Motor, Spec, analyze
from robolab.app.model import DEFAULTS, Frame, compute, inputs_from_preset
from robolab.app.presets import preset_by_name
from robolab.arm import (
    ComputedTorque,
    Drive,
    IndependentJoint,
    JointQuintic,
    JointStep,
    ModelError,
    Robot,
    drives_for,
    effective_inertia,
    inertia_range,
    load_robot,
    simulate,
)
from robolab.core.saturation import simulate_saturated
from robolab.core.specs import ideal_step
from robolab.lessons import load_lessons

LESSONS = {lesson.id: lesson for lesson in load_lessons()}

# -- the text of a lesson ---------------------------------------------------------------------

_FENCE = re.compile(r"^```(?:set|solution|check)[ \t]*\n.*?^```[ \t]*$", re.S | re.M)
_NUMBER = re.compile(r"[−-]?\d+(?:\.\d+)?(?:e[−-]?\d+)?")
_MATH = re.compile(r"\$[^$\s](?:[^$]*?[^$\s])?\$(?!\d)")
_REFERENCE = re.compile(
    r"17[68]\.\d+|chapter 176|[Ll]essons? \d+(?: (?:to|and) \d+)?|\b(?:2R|3D)\b"
)


def prose(lesson_id: str) -> str:
    """The lesson's title (without its number), summary and Markdown text outside the set,
    solution and check blocks, with every run of white space made one space."""
    text = Path(LESSONS[lesson_id].source).read_text(encoding="utf-8")
    _, front, body = text.split("+++", 2)
    meta = tomllib.loads(front)
    title = re.sub(r"^\d+\.\s*", "", str(meta["title"]))
    return " ".join(f"{title}\n{meta['summary']}\n{_FENCE.sub(' ', body)}".split())


def stated_numbers(text: str) -> list[re.Match[str]]:
    """The numbers of ``text`` a claim must cover (see the module docstring)."""
    skip: set[int] = set()
    for m in _REFERENCE.finditer(text):
        skip.update(range(m.start(), m.end()))
    for m in _MATH.finditer(text):
        inner = m.group()[1:-1]
        numbers = list(_NUMBER.finditer(inner))
        tail = inner[inner.rfind("=") + 1 :].strip() if "=" in inner else None
        result = numbers[-1] if numbers and tail == numbers[-1].group() != "0" else None
        for n in numbers:
            if n is not result:
                skip.update(range(m.start() + 1 + n.start(), m.start() + 1 + n.end()))
    return [m for m in _NUMBER.finditer(text) if m.start() not in skip]


def number(shown: str) -> float:
    """A number as printed ("−4", "2.5e-6") as a float."""
    return float(shown.replace("−", "-"))


def rounds_to(value: float, shown: str, sig: int | None = None) -> bool:
    """Whether ``value`` printed like ``shown`` (same decimals, same mantissa digits for the
    e notation, or ``sig`` significant digits) reads ``shown``."""
    target = number(shown)
    if sig is not None:
        return float(f"{value:.{sig - 1}e}") == target
    mantissa = shown.lower().split("e")[0]
    decimals = len(mantissa.split(".")[1]) if "." in mantissa else 0
    if "e" in shown.lower():
        return float(f"{value:.{decimals}e}") == target
    return float(f"{value:.{decimals}f}") == target


# -- the studio state a lesson reaches --------------------------------------------------------


def _apply(inputs: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """The studio's inputs after a lesson's set or solution block (preset first)."""
    out = dict(inputs)
    if "preset" in settings:
        p = preset_by_name(str(settings["preset"]))
        out["preset"] = p.key
        out.update(inputs_from_preset(p.key))
    out.update({k: v for k, v in settings.items() if k != "preset"})
    return out


def _index(lesson_id: str, title: str) -> int:
    titles = [s.title for s in LESSONS[lesson_id].steps]
    assert title in titles, f"{lesson_id}: no step {title!r} (steps: {titles})"
    return titles.index(title)


@functools.cache
def inputs_at(lesson_id: str, title: str, solved: bool = True) -> dict[str, Any]:
    """Inputs when the student has opened step ``title`` (and applied its solution)."""
    inputs = dict(DEFAULTS)
    last = _index(lesson_id, title)
    for i, step in enumerate(LESSONS[lesson_id].steps[: last + 1]):
        inputs = _apply(inputs, dict(step.settings))
        if i < last or solved:
            inputs = _apply(inputs, dict(step.solution))
    return inputs


@functools.cache
def frame_at(lesson_id: str, title: str, solved: bool = True) -> Frame:
    """The studio frame of :func:`inputs_at`."""
    frame = compute(inputs_at(lesson_id, title, solved))
    return frame


def arm_at(lesson_id: str, title: str, solved: bool = True) -> dict[str, Any]:
    """The arm preview's check names (``arm.*``) at that step."""
    frame = frame_at(lesson_id, title, solved)
    assert frame.arm is not None, (lesson_id, title)
    return frame.arm.names


def value_at(lesson_id: str, title: str, key: str, solved: bool = True) -> float:
    """A numeric studio input at that step (as the panel holds it)."""
    return float(inputs_at(lesson_id, title, solved)[key])


# -- what the numbers are -----------------------------------------------------------------------


@dataclass(frozen=True)
class Computed:
    """Numbers of ``text`` (in order, as printed) that ``value`` computes."""

    lesson: str
    """Lesson id."""
    text: str
    """A phrase of the lesson holding the numbers (white space as one space)."""
    shown: tuple[str, ...]
    """The numbers as printed in ``text``, in order."""
    value: Callable[[], Sequence[float | None]]
    """What robolab computes for them, in the unit printed; None for a constant of a formula
    or a unit inside the phrase (printed, not computed)."""
    sig: int | None = None
    """Significant digits printed (None: compare the decimals printed)."""


@dataclass(frozen=True)
class Fact:
    """A statement of ``text`` that ``holds`` checks (bounds, sweeps, messages)."""

    lesson: str
    """Lesson id."""
    text: str
    """A phrase of the lesson holding the statement."""
    holds: Callable[[], bool]
    """True when the statement is right."""


@dataclass(frozen=True)
class Given:
    """Constants of a formula or a rule in ``text``: not results, nothing to compute."""

    lesson: str
    """Lesson id."""
    text: str
    """A phrase of the lesson holding the constants."""
    why: str
    """What the numbers are."""


Claim = Computed | Fact | Given


def _pct(x: float) -> float:
    return 100.0 * x


def _printed_motor(m: Motor) -> tuple[float, float]:
    """T_m [s] and K_m [rad/(V s)] by the printed 176.5 and 176.6 (K_t²/(JL) for K_t K_b)."""
    den = m.R * m.B + m.K_t**2 / (m.J * m.L)
    return m.J * m.R / den, m.K_t / den


def _printed_spec(M: float, t_s: float) -> tuple[float, float]:
    """zeta_d (right-hand form) and w_nd [rad/s] by the printed 176.15 and 176.16."""
    lnm, ln2m = math.log(M), math.log(2.0 * M)
    return lnm / math.sqrt(math.pi**2 + ln2m), 4.0 * math.sqrt(math.pi**2 + ln2m) / (t_s * lnm)


def _slow_poles(frame: Frame) -> list[complex]:
    """The closed-loop poles that are not the fast electrical one (|p| < 1000 1/s)."""
    assert frame.analysis is not None
    return [p for p in frame.analysis.poles if abs(p) < 1e3]


def _upper(frame: Frame) -> complex:
    """The slow complex pole with positive imaginary part."""
    return next(p for p in _slow_poles(frame) if p.imag > 1e-9)


def _zero_upper(frame: Frame) -> complex:
    assert frame.gains is not None
    return next(z for z in frame.gains.zeros if z.imag > 1e-9)


def _metrics(frame: Frame):
    assert frame.analysis is not None
    return frame.analysis.metrics


PREVIEW_HOLD = 1.0
"""How long the studio's preview keeps simulating after the move [s] (its readout says "2 s + 1 s
hold"; :func:`_arm_run` checks that its run reproduces the preview's largest error)."""


@functools.cache
def robot_named(name: str) -> Robot:
    """A catalogue robot, loaded once."""
    return load_robot(name)


def _inertia(robot: str, gear_ratio: float) -> tuple[np.ndarray, np.ndarray, tuple[Drive, ...]]:
    """(min, max) effective joint inertia over configurations and the drives, as the studio's
    *Effective inertia* readout computes them (96 samples)."""
    r = robot_named(robot)
    drives = drives_for(r, Drive(gear_ratio=gear_ratio))
    lo, hi = inertia_range(r, drives, samples=96)
    return lo, hi, drives


@functools.cache
def _arm_run(lesson_id: str, title: str, solved: bool = True):
    """(drives, trajectory) of the preview's move at that step, run again with robolab.arm for
    what the preview's names do not hold (which joint saturates, when an error decays).

    Covers the joint-space moves the lessons ask about (independent joint or computed torque,
    quintic or step from home); the run must reproduce the preview's largest error.
    """
    inp = inputs_at(lesson_id, title, solved)
    robot = robot_named(str(inp["robot"]))
    spec = Spec(float(inp["arm_overshoot_pct"]) / 100.0, float(inp["arm_settling_time"]))
    limit = None if inp["saturate"] else math.inf
    drives = drives_for(robot, Drive(gear_ratio=float(inp["gear_ratio"]), effort_limit=limit))
    if inp["arm_controller"] == "independent_joint":
        controller: IndependentJoint | ComputedTorque = IndependentJoint(
            spec=spec, controller=str(inp["ij_structure"])
        )
    else:
        assert inp["arm_controller"] == "computed_torque", inp["arm_controller"]
        error = ModelError(
            inertia=float(inp["inertia_error_pct"]), payload=float(inp["payload_error_pct"])
        )
        controller = ComputedTorque(mode=inp["ct_mode"], spec=spec, model_error=error)
    goal = np.radians([float(inp[f"target_{j + 1}"]) for j in range(robot.nv)])
    move = float(inp["move_time"])
    if inp["path"] == "step":
        ref, duration = JointStep(robot.home, goal, t_step=0.0), PREVIEW_HOLD
    else:
        assert inp["path"] == "quintic", inp["path"]
        ref, duration = JointQuintic(robot.home, goal, move), move + PREVIEW_HOLD
    traj = simulate(robot, controller, ref, duration, drives=drives, theta0=robot.home.copy())
    largest = float(np.abs(np.asarray(traj.errors)).max())
    assert math.isclose(largest, arm_at(lesson_id, title, solved)["max_error"], rel_tol=1e-9)
    return drives, traj


def _time_to_2pct(lesson_id: str, title: str, solved: bool) -> float:
    """When the largest joint error last leaves 2 % of its start [s]."""
    _drives, traj = _arm_run(lesson_id, title, solved)
    err = np.abs(np.asarray(traj.errors)).max(axis=1)
    i = int(np.nonzero(err > 0.02 * err[0])[0][-1])
    return float(traj.t[i + 1])


NUDGES = 40
"""Targets a millionth of a degree apart that :func:`_nudged` runs."""


@functools.cache
def _nudged(lesson_id: str, title: str, solved: bool) -> tuple[tuple[float, bool], ...]:
    """(final end-effector error [m], saturated) of the preview at that step for :data:`NUDGES`
    targets 1e-6 degree apart on joint 1 (the first is the step's own target)."""
    inp = inputs_at(lesson_id, title, solved)
    runs = []
    for i in range(NUDGES):
        frame = compute({**inp, "target_1": float(inp["target_1"]) + 1e-6 * i})
        assert frame.arm is not None, (lesson_id, title)
        runs.append((float(frame.arm.names["final_ee_error"]), bool(frame.arm.names["saturated"])))
    return tuple(runs)


def _clipped(lesson_id: str, title: str, v_max: float, anti_windup: bool = False):
    """(overshoot, 2 % settling time [s]) of the studio's clipped-amplifier simulation."""
    frame = frame_at(lesson_id, title)
    assert frame.motor is not None and frame.gains is not None
    sim = simulate_saturated(
        frame.motor, frame.gains, v_max=v_max, n_samples=500, anti_windup=anti_windup, full=True
    )
    theta = np.asarray(sim.theta)
    outside = np.nonzero(np.abs(theta - 1.0) > 0.02)[0]
    return float(theta.max() - 1.0), float(sim.t[outside[-1] + 1])


def _fig_176_8() -> dict[str, float]:
    """Figure 176.8 as the PD lesson sets it: the response r_2 (176.40), its proportional
    term r_1 (176.39, the dashed ideal curve) and the derivative term r_2 - r_1 (176.42), on a
    fine grid from robolab's analysis and ideal_step."""
    frame = frame_at("pd-zero", "Figure 176.8: the zero's two terms")
    assert frame.motor is not None and frame.gains is not None and frame.spec is not None
    spec = frame.spec
    a = analyze(frame.motor, frame.gains, n_samples=20001, t_final=20.0)
    r1 = ideal_step(spec.zeta, spec.wn, a.t)
    d = a.y - r1
    pos = np.nonzero(d[1:] <= 0.0)[0]
    return {
        "r1_overshoot": _pct(float(r1.max()) - 1.0),
        "r1_peak_time": float(a.t[np.argmax(r1)]),
        "d_positive_until": float(a.t[1 + pos[0]]),
        "d_peak": float(d.max()),
        "d_peak_time": float(a.t[np.argmax(d)]),
    }


def _pid_zeros_real(ratio: float) -> bool:
    frame = compute({**inputs_at("pid", "Figure 176.9: the PID root locus"), "d_ratio": ratio})
    assert frame.gains is not None
    return all(abs(z.imag) == 0.0 for z in frame.gains.zeros)


def _motor_message(r: str) -> str:
    frame = compute({**inputs_at("motor-model", "The gear ratio", False), "r": r})
    return frame.errors.get("motor", "")


# Short names for the claims below.
F = frame_at
A = arm_at
V = value_at
MM, SP, PC, PD, PID = "motor-model", "specs", "p-control", "pd-zero", "pid"
DI, SAT, IJ, TR, CT = (
    "disturbance",
    "saturation",
    "independent-joint",
    "trajectory",
    "computed-torque",
)
CA, RC = "cartesian", "reading-critically"

F8 = "Figure 176.8: the zero's two terms"
F7 = "Figure 176.7: the PD root locus"
F9 = "Figure 176.9: the PID root locus"

CLAIMS: tuple[Claim, ...] = (
    # -- 1. the motor -------------------------------------------------------------------------
    Given(MM, "K_m/(s(T_m s+1))", "the plant's formula 176.8"),
    Given(MM, "lose a factor 1/(JL)", "a formula"),
    Computed(
        MM,
        "worked example, 0.5 s and 2 rad/(V s)",
        ("0.5", "2"),
        lambda: (
            F(MM, "Load the handbook motor").motor.T_m,
            F(MM, "Load the handbook motor").motor.K_m,
        ),
    ),
    Computed(
        MM,
        "would give T_m = 6.25e-7 s and K_m = 2.5e-6 rad/(V s)",
        ("6.25e-7", "2.5e-6"),
        lambda: _printed_motor(F(MM, "Load the handbook motor").motor),
    ),
    Given(MM, "so a 4:1 reduction is r = 0.25", "r = 1/N for an N:1 reduction"),
    Computed(
        MM,
        "lower r from 0.5 to 0.25 and watch J fall from 0.125 to 0.078125 kg m² and T_m from "
        "0.5 s to 0.3125 s",
        ("0.5", "0.25", "0.125", "0.078125", "0.5", "0.3125"),
        lambda: (
            F(MM, "The gear ratio", False).motor.r,
            F(MM, "The gear ratio").motor.r,
            F(MM, "The gear ratio", False).motor.J,
            F(MM, "The gear ratio").motor.J,
            F(MM, "The gear ratio", False).motor.T_m,
            F(MM, "The gear ratio").motor.T_m,
        ),
    ),
    Computed(
        MM,
        "K_m stays 2 rad/(V s), because this motor has no friction (B = 0)",
        ("2", "0"),
        lambda: (F(MM, "The gear ratio").motor.K_m, F(MM, "The gear ratio").motor.B),
    ),
    Computed(MM, "type 0.25 into r", ("0.25",), lambda: (V(MM, "The gear ratio", "r"),)),
    Given(MM, "(a reduction N:1 is r = 1/N;", "the definition of r"),
    Fact(
        MM,
        "typing 4 gives a message saying so",
        lambda: "a 4:1 reduction gear is r = 0.25" in _motor_message("4"),
    ),
    Computed(
        MM,
        "With L = 10 µH the electrical pole is 31248 times as far left.",
        ("10", "31248"),
        lambda: (
            1e6 * F(MM, "When the reduced model lies", False).motor.L,
            F(MM, "When the reduced model lies", False).motor.dominant_pole_ratio,
        ),
    ),
    Given(MM, "the 3x rule", "the chapter's dominant-pole rule"),
    Computed(
        MM,
        "with r = 0.25, L = 0.1 H is enough: the two motor poles become the complex pair −5 ± "
        "2.65j",
        ("0.25", "0.1", "−5", "2.65"),
        lambda: (
            F(MM, "When the reduced model lies").motor.r,
            F(MM, "When the reduced model lies").motor.L,
            F(MM, "When the reduced model lies").motor.mechanical_pole.real,
            abs(F(MM, "When the reduced model lies").motor.mechanical_pole.imag),
        ),
    ),
    Computed(
        MM,
        "the step response overshoots 9.1 %",
        ("9.1",),
        lambda: (_pct(_metrics(F(MM, "What the design believed")).overshoot),),
    ),
    Computed(
        MM,
        "the real motor with L = 0.1 H overshoots 36.3 % and needs 1.86 s instead of 0.89 s",
        ("0.1", "36.3", "1.86", "0.89"),
        lambda: (
            F(MM, "What the design believed", False).motor.L,
            _pct(_metrics(F(MM, "What the design believed", False)).overshoot),
            _metrics(F(MM, "What the design believed", False)).settling_time,
            _metrics(F(MM, "What the design believed")).settling_time,
        ),
    ),
    Computed(
        MM,
        "lower L to 0.01 H. The electrical pole is now 29.2 times as far left",
        ("0.01", "29.2"),
        lambda: (
            F(MM, "Back inside the 3x rule").motor.L,
            F(MM, "Back inside the 3x rule").motor.dominant_pole_ratio,
        ),
    ),
    Computed(
        MM,
        "the real motor overshoots 9.8 %, close to the 9.1 % the design expects",
        ("9.8", "9.1"),
        lambda: (
            _pct(_metrics(F(MM, "Back inside the 3x rule")).overshoot),
            _pct(_metrics(F(MM, "What the design believed")).overshoot),
        ),
    ),
    Computed(
        MM, "then type 0.01 into L", ("0.01",), lambda: (V(MM, "Back inside the 3x rule", "L"),)
    ),
    # -- 2. specs -----------------------------------------------------------------------------
    Given(SP, "4/(zeta w_n)", "the settling estimate 176.14"),
    Given(SP, "4/(ζ ω_n)", "the settling estimate 176.14"),
    Computed(
        SP,
        "A spec of 5 % overshoot and a 1 s settling time",
        ("5", "1"),
        lambda: (
            V(SP, "Five percent in one second", "overshoot_pct"),
            V(SP, "Five percent in one second", "settling_time"),
        ),
    ),
    Given(SP, "ln(2M) where ln²M", "the printed and the meant formula"),
    Computed(
        SP,
        "set the overshoot to 5 % and the settling time to 1 s (the lesson opened at 10 % and 2 s)",
        ("5", "1", "10", "2"),
        lambda: (
            V(SP, "Five percent in one second", "overshoot_pct"),
            V(SP, "Five percent in one second", "settling_time"),
            V(SP, "Five percent in one second", "overshoot_pct", False),
            V(SP, "Five percent in one second", "settling_time", False),
        ),
    ),
    Computed(
        SP,
        "ζ_d = 0.6901 and ω_nd = 5.796 rad/s",
        ("0.6901", "5.796"),
        lambda: (
            F(SP, "Five percent in one second").spec.zeta,
            F(SP, "Five percent in one second").spec.wn,
        ),
    ),
    Given(SP, "the 2 % settling time", "the 2 % band of the settling time (176.14)"),
    Given(SP, "the 2 % band", "the 2 % band of the settling time (176.14)"),
    Given(SP, "true 2 % settling", "the 2 % band of the settling time (176.14)"),
    Computed(
        SP,
        "ζ_d ω_nd = 1/(2 T_m) = 1 1/s",
        ("1", "2", "1", "1"),
        lambda: (
            None,
            None,  # the formula 176.23
            1.0 / (2.0 * F(SP, "Figure 176.4: a second-order response and its metrics").motor.T_m),
            None,  # the unit 1/s
        ),
    ),
    Computed(
        SP,
        "so a 1 s spec is out of reach. Try this: keep 5 % and set the settling time to 4 s.",
        ("1", "5", "4"),
        lambda: (
            V(SP, "Figure 176.4: a second-order response and its metrics", "settling_time", False),
            V(SP, "Figure 176.4: a second-order response and its metrics", "overshoot_pct"),
            V(SP, "Figure 176.4: a second-order response and its metrics", "settling_time"),
        ),
    ),
    Computed(
        SP,
        "read the overshoot line (5 %), the peak marker at t_p = π/ω_d = 3.00 s",
        ("5", "3.00"),
        lambda: (
            _pct(
                _metrics(F(SP, "Figure 176.4: a second-order response and its metrics")).overshoot
            ),
            _metrics(F(SP, "Figure 176.4: a second-order response and its metrics")).peak_time,
        ),
    ),
    Fact(
        SP,
        "t_p = π/ω_d",
        lambda: math.isclose(
            math.pi / _upper(F(SP, "Figure 176.4: a second-order response and its metrics")).imag,
            _metrics(F(SP, "Figure 176.4: a second-order response and its metrics")).peak_time,
            rel_tol=1e-3,
        ),
    ),
    Computed(
        SP,
        "the *settled* marker at 4.14 s",
        ("4.14",),
        lambda: (
            _metrics(F(SP, "Figure 176.4: a second-order response and its metrics")).settling_time,
        ),
    ),
    Computed(
        SP,
        "The rise time from 10 % to 90 % is 1.45 s.",
        ("10", "90", "1.45"),
        lambda: (
            None,
            None,
            _metrics(F(SP, "Figure 176.4: a second-order response and its metrics")).rise_time,
        ),
    ),
    Given(SP, "only when 4/t_s = 1/(2 T_m)", "176.14 and 176.23"),
    Computed(
        SP,
        "Back on PD and the 1 s spec",
        ("1",),
        lambda: (V(SP, "Is 4/(ζ ω_n) conservative?", "settling_time", False),),
    ),
    Computed(
        SP,
        "for 5 % overshoot the target needs 1.034 s, longer than the 1 s it was designed for",
        ("5", "1.034", "1"),
        lambda: (
            _pct(F(SP, "Is 4/(ζ ω_n) conservative?", False).spec.overshoot),
            F(SP, "Is 4/(ζ ω_n) conservative?", False).spec.true_settling_time,
            F(SP, "Is 4/(ζ ω_n) conservative?", False).spec.settling_time,
        ),
    ),
    Computed(
        SP,
        "raise the overshoot to 30 % and read it again: now the estimate is on the safe side "
        "(0.976 s)",
        ("30", "0.976"),
        lambda: (
            _pct(F(SP, "Is 4/(ζ ω_n) conservative?").spec.overshoot),
            F(SP, "Is 4/(ζ ω_n) conservative?").spec.true_settling_time,
        ),
    ),
    Computed(
        SP,
        "type 30 into overshoot",
        ("30",),
        lambda: (V(SP, "Is 4/(ζ ω_n) conservative?", "overshoot_pct"),),
    ),
    Computed(
        SP,
        "Re s ≤ −ζ_d ω_nd = −4 1/s",
        ("−4", "1"),
        lambda: (-F(SP, "Figure 176.5: where the poles must lie", False).spec.sigma, None),
    ),
    Computed(
        SP,
        "within acos ζ_d = 46.4° of the negative real axis for 5 %",
        ("46.4", "5"),
        lambda: (
            math.degrees(
                math.acos(F(SP, "Figure 176.5: where the poles must lie", False).spec.zeta)
            ),
            _pct(F(SP, "Figure 176.5: where the poles must lie", False).spec.overshoot),
        ),
    ),
    Computed(
        SP,
        "sit on its corner, −4 ± 4.19j",
        ("−4", "4.19"),
        lambda: (
            F(SP, "Figure 176.5: where the poles must lie", False).spec.poles[0].real,
            F(SP, "Figure 176.5: where the poles must lie", False).spec.poles[0].imag,
        ),
    ),
    Computed(
        SP,
        "ask for less overshoot, 0.1 %: ζ_d rises to 0.910",
        ("0.1", "0.910"),
        lambda: (
            _pct(F(SP, "Figure 176.5: where the poles must lie").spec.overshoot),
            F(SP, "Figure 176.5: where the poles must lie").spec.zeta,
        ),
    ),
    Computed(
        SP,
        "the desired poles move to −4 ± 1.82j",
        ("−4", "1.82"),
        lambda: (
            F(SP, "Figure 176.5: where the poles must lie").spec.poles[0].real,
            F(SP, "Figure 176.5: where the poles must lie").spec.poles[0].imag,
        ),
    ),
    Given(SP, "nominal choice ζ_d = 1 (critical damping)", "the chapter's nominal damping"),
    Computed(
        SP,
        "type 0.1 into overshoot",
        ("0.1",),
        lambda: (V(SP, "Figure 176.5: where the poles must lie", "overshoot_pct"),),
    ),
    Given(SP, "ω_d = ω_nd √(1 − ζ_d²)", "176.41"),
    # -- 3. P control -------------------------------------------------------------------------
    Given(PC, "stays at 1/(2 T_m)", "176.27"),
    Given(PC, "stays at −1/(2 T_m)", "176.27"),
    Given(PC, "open-loop poles 0 and −1/T_m (176.25), meet at −1/(2 T_m)", "176.25 and 176.27"),
    Computed(
        PC,
        "with T_m = 0.5 s, ζ ω_n is stuck at 1 1/s, so a 1 s settling time is out of reach (about "
        "4 s at best)",
        ("0.5", "1", "1", "1", "4"),
        lambda: (
            F(PC, "P from the specs").motor.T_m,
            1.0 / (2.0 * F(PC, "P from the specs").motor.T_m),
            None,  # the unit 1/s
            F(PC, "P from the specs").spec.settling_time,
            2.0
            * 4.0
            * F(PC, "P from the specs").motor.T_m,  # 4/(zeta w_n) with zeta w_n = 1/(2 T_m)
        ),
    ),
    Fact(
        PC,
        "(about 4 s at best)",
        lambda: "(about 4 s)" in " ".join(F(PC, "P from the specs").gains.warnings),
    ),
    Computed(
        PC,
        "the damping reached is only ζ = 0.1725 against ζ_d = 0.6901: 57.7 % overshoot",
        ("0.1725", "0.6901", "57.7"),
        lambda: (
            F(PC, "P from the specs").gains.zeta_reached,
            F(PC, "P from the specs").spec.zeta,
            _pct(_metrics(F(PC, "P from the specs")).overshoot),
        ),
    ),
    Computed(
        PC,
        "$K_p = 1/(4 K_m T_m) = 0.25$",
        ("0.25",),
        lambda: (
            1.0 / (4.0 * F(PC, "The break point").motor.K_m * F(PC, "The break point").motor.T_m),
        ),
    ),
    Computed(
        PC,
        "Both poles sit at −1/(2 T_m) = −1 (176.27): no overshoot, and a 2 % settling time of "
        "5.83 s",
        ("−1", "2", "−1", "2", "5.83"),
        lambda: (
            None,
            None,  # the formula's constants
            float(np.mean([p.real for p in _slow_poles(F(PC, "The break point"))])),
            None,  # the 2 % band
            _metrics(F(PC, "The break point")).settling_time,
        ),
    ),
    Computed(PC, "type 0.25 into K_p", ("0.25",), lambda: (V(PC, "The break point", "Kp"),)),
    Computed(
        PC,
        "K_m = 2 and T_m = 0.5 s): the branches leave the open-loop poles 0 and −2, meet at the "
        "break point −1 and turn up along Re s = −1",
        ("2", "0.5", "0", "−2", "−1", "−1"),
        lambda: (
            F(PC, "Figure 176.6: past the break point").motor.K_m,
            F(PC, "Figure 176.6: past the break point").motor.T_m,
            *sorted(
                (
                    p.real
                    for p in F(
                        PC, "Figure 176.6: past the break point"
                    ).analysis.locus.open_loop_poles
                    if abs(p) < 1e3
                ),
                reverse=True,
            ),
            F(PC, "Figure 176.6: past the break point").analysis.locus.breakaway[0].real,
            _upper(F(PC, "Figure 176.6: past the break point")).real,
        ),
    ),
    Computed(
        PC,
        "raise K_p to 4, sixteen times the break-point gain. The poles climb to −1 ± 3.87j, the "
        "overshoot jumps to 44.4 %",
        ("4", "−1", "3.87", "44.4"),
        lambda: (
            F(PC, "Figure 176.6: past the break point").gains.Kp,
            _upper(F(PC, "Figure 176.6: past the break point")).real,
            _upper(F(PC, "Figure 176.6: past the break point")).imag,
            _pct(_metrics(F(PC, "Figure 176.6: past the break point")).overshoot),
        ),
    ),
    Fact(
        PC,
        "sixteen times the break-point gain",
        lambda: (
            F(PC, "Figure 176.6: past the break point").gains.Kp
            == 16 * F(PC, "The break point").gains.Kp
        ),
    ),
    Computed(
        PC, "type 4 into K_p", ("4",), lambda: (V(PC, "Figure 176.6: past the break point", "Kp"),)
    ),
    Computed(
        PC,
        "set K_p = 0.5249. Now ζ = 0.69 and the overshoot is 5 %, but the settling time is 4.14 s",
        ("0.5249", "0.69", "5", "4.14"),
        lambda: (
            V(PC, "Tuning P for the overshoot instead", "Kp"),
            -_upper(F(PC, "Tuning P for the overshoot instead")).real
            / abs(_upper(F(PC, "Tuning P for the overshoot instead"))),
            _pct(_metrics(F(PC, "Tuning P for the overshoot instead")).overshoot),
            _metrics(F(PC, "Tuning P for the overshoot instead")).settling_time,
        ),
    ),
    Computed(
        PC,
        "$K_p = 1/(4 \\zeta_d^2 K_m T_m) = 0.5249$",
        ("0.5249",),
        lambda: (
            1.0
            / (
                4.0
                * F(PC, "Tuning P for the overshoot instead").spec.zeta ** 2
                * F(PC, "Tuning P for the overshoot instead").motor.K_m
                * F(PC, "Tuning P for the overshoot instead").motor.T_m
            ),
        ),
    ),
    # -- 4. PD and its zero ---------------------------------------------------------------------
    Computed(
        PD,
        "yet overshoots 12.7 % for a 5 % spec",
        ("12.7", "5"),
        lambda: (
            _pct(_metrics(F(PD, "PD from the specs")).overshoot),
            _pct(F(PD, "PD from the specs").spec.overshoot),
        ),
    ),
    Computed(
        PD,
        "gains *from specs*, 5 % and 1 s. The poles land exactly on the target (−4 ± 4.19j",
        ("5", "1", "−4", "4.19"),
        lambda: (
            _pct(F(PD, "PD from the specs").spec.overshoot),
            F(PD, "PD from the specs").spec.settling_time,
            _upper(F(PD, "PD from the specs")).real,
            _upper(F(PD, "PD from the specs")).imag,
        ),
    ),
    Computed(
        PD,
        "yet the overshoot is 12.7 %",
        ("12.7",),
        lambda: (_pct(_metrics(F(PD, "PD from the specs")).overshoot),),
    ),
    Computed(
        PD,
        "The zero sits at −5.6, only 1.4 times as far left as the poles.",
        ("−5.6", "1.4"),
        lambda: (
            F(PD, "Push the zero away", False).gains.zeros[0].real,
            -F(PD, "Push the zero away", False).gains.zeros[0].real / 4.0,
        ),
    ),
    Given(PD, "three times as far left", "the 3x rule"),
    Computed(
        PD,
        "falls towards the 5 % spec",
        ("5",),
        lambda: (_pct(F(PD, "Push the zero away").spec.overshoot),),
    ),
    Computed(
        PD,
        "a 3 s settling time puts the zero 4.2 times as far left",
        ("3", "4.2"),
        lambda: (
            F(PD, "Push the zero away").spec.settling_time,
            -F(PD, "Push the zero away").gains.zeros[0].real
            / F(PD, "Push the zero away").spec.sigma,
        ),
    ),
    Computed(
        PD,
        "ask for a 5 s settling time",
        ("5",),
        lambda: (V(PD, "A spec PD cannot meet", "settling_time"),),
    ),
    Given(PD, "needs 2 ζ ω_n T_m < 1", "the feasibility condition of 176.33"),
    Fact(
        PD,
        "any settling time above 4 s does it for this motor",
        lambda: (
            all(
                not compute(
                    {**inputs_at(PD, "A spec PD cannot meet"), "settling_time": ts}
                ).gains.feasible
                for ts in (4.001, 4.5, 6.0, 20.0)
            )
            and compute(
                {**inputs_at(PD, "A spec PD cannot meet"), "settling_time": 3.99}
            ).gains.feasible
        ),
    ),
    Given(PD, "must exceed 1/(2 T_m)", "176.27"),
    Computed(
        PD,
        "Back at 5 % and 1 s",
        ("5", "1"),
        lambda: (_pct(F(PD, F7).spec.overshoot), F(PD, F7).spec.settling_time),
    ),
    Computed(
        PD,
        "The zero is the mark at −5.60 on the real axis. The branches leave the open-loop poles 0 "
        "and −2, break away at −1.11, slightly left of the P break point −1",
        ("−5.60", "0", "−2", "−1.11", "−1"),
        lambda: (
            F(PD, F7).analysis.locus.open_loop_zeros[0].real,
            *sorted(
                (p.real for p in F(PD, F7).analysis.locus.open_loop_poles if abs(p) < 1e3),
                reverse=True,
            ),
            F(PD, F7).analysis.locus.breakaway[0].real,
            -1.0 / (2.0 * F(PD, F7).motor.T_m),
        ),
    ),
    Computed(
        PD,
        "a circle centred at the zero with radius 4.49 through the desired poles −4 ± 4.19j. They "
        "break in again at −10.09",
        ("4.49", "−4", "4.19", "−10.09"),
        lambda: (
            float(
                np.median(
                    [
                        abs(r - F(PD, F7).gains.zeros[0])
                        for r in F(PD, F7).analysis.locus.roots.ravel()
                        if abs(r.imag) > 1e-6 and abs(r) < 100
                    ]
                )
            ),
            F(PD, F7).spec.poles[0].real,
            F(PD, F7).spec.poles[0].imag,
            F(PD, F7).analysis.locus.breakaway[1].real,
        ),
    ),
    Fact(
        PD,
        "run on a circle centred at the zero",
        lambda: (
            np.ptp(
                [
                    abs(r - F(PD, F7).gains.zeros[0])
                    for r in F(PD, F7).analysis.locus.roots.ravel()
                    if abs(r.imag) > 1e-6 and abs(r) < 100
                ]
            )
            < 1e-3
        ),
    ),
    Computed(
        PD,
        "compares two systems with ζ = 0.707 and ω_n = 1 rad/s",
        ("0.707", "1"),
        lambda: (F(PD, F8).spec.zeta, F(PD, F8).spec.wn),
    ),
    Computed(
        PD,
        "with a zero at −ω_n² = −1.",
        ("−1",),
        lambda: (-(F(PD, F8).spec.wn ** 2),),
    ),
    Computed(
        PD,
        "(4.32 % is the overshoot of ζ = 0.707, 5.657 s is 4/(ζ ω_n))",
        ("4.32", "0.707", "5.657", "4"),
        lambda: (
            _pct(Spec.from_zeta_wn(F(PD, F8).spec.zeta, 1.0).overshoot),
            F(PD, F8).spec.zeta,
            4.0 / (F(PD, F8).spec.zeta * F(PD, F8).spec.wn),
            None,
        ),
    ),
    Computed(PD, "exactly when its zero sits at −1", ("−1",), lambda: (-(F(PD, F8).spec.wn ** 2),)),
    Computed(
        PD,
        "better damped than ζ = 0.707 at 1 rad/s, so the design asks for K_D = −0.146",
        ("0.707", "1", "−0.146"),
        lambda: (F(PD, F8, False).spec.zeta, F(PD, F8, False).spec.wn, F(PD, F8, False).gains.Kd),
    ),
    Fact(PD, "and is refused", lambda: not F(PD, F8, False).gains.feasible),
    Computed(
        PD,
        "J_l = 2.16421 kg m², so that T_m = 1 + √2 = 2.414 s. Now K_p = K_D = 1.207",
        ("2.16421", "1", "2", "2.414", "1.207"),
        lambda: (
            F(PD, F8).motor.J_l,
            None,
            None,  # 1 + sqrt(2)
            F(PD, F8).motor.T_m,
            F(PD, F8).gains.Kd,
        ),
    ),
    Fact(
        PD,
        "T_m = 1 + √2",
        lambda: math.isclose(F(PD, F8).motor.T_m, 1 + math.sqrt(2), rel_tol=1e-5),
    ),
    Fact(
        PD,
        "Now K_p = K_D",
        lambda: math.isclose(F(PD, F8).gains.Kp, F(PD, F8).gains.Kd, rel_tol=1e-5),
    ),
    Computed(
        PD,
        "(the dashed curve: 4.32 % overshoot, peak at 4.44 s) and the derivative term 176.42 "
        "(positive for the first 4.44 s, largest, 0.456, at 1.11 s)",
        ("4.32", "4.44", "4.44", "0.456", "1.11"),
        lambda: (
            _fig_176_8()["r1_overshoot"],
            _fig_176_8()["r1_peak_time"],
            _fig_176_8()["d_positive_until"],
            _fig_176_8()["d_peak"],
            _fig_176_8()["d_peak_time"],
        ),
    ),
    Computed(
        PD,
        "Their sum overshoots 10.7 % and peaks at 2.78 s. The poles' real part is −0.707 and the "
        "zero is at −1",
        ("10.7", "2.78", "−0.707", "−1"),
        lambda: (
            _pct(_metrics(F(PD, F8)).overshoot),
            _metrics(F(PD, F8)).peak_time,
            _upper(F(PD, F8)).real,
            F(PD, F8).gains.zeros[0].real,
        ),
    ),
    Computed(
        PD,
        "the zero is only 1.41 times as far left",
        ("1.41",),
        lambda: (F(PD, F8).gains.zeros[0].real / _upper(F(PD, F8)).real,),
    ),
    Given(PD, "(With ω_n = 1 the derivative term", "the condition of the errata row 176.42"),
    Computed(PD, "type 2.16421 into J_l", ("2.16421",), lambda: (V(PD, F8, "J_l"),)),
    Computed(
        PD,
        "= 4 J = 4 (J_m + r² J_l), so T_m = 2.414 s needs J_l = T_m − 0.25.",
        ("4", "4", "2.414", "0.25"),
        lambda: (
            F(PD, F8).motor.R / (F(PD, F8).motor.K_t * F(PD, F8).motor.K_b),
            F(PD, F8).motor.R / (F(PD, F8).motor.K_t * F(PD, F8).motor.K_b),
            F(PD, F8).motor.T_m,
            F(PD, F8).motor.T_m - F(PD, F8).motor.J_l,
        ),
    ),
    # -- 5. PID -----------------------------------------------------------------------------------
    Given(PID, "three times further left", "the chapter's 3x rule"),
    Computed(
        PID,
        "extra pole d = 5 ζ ω_n = 20. The overshoot is 15.2 %, with zeros at −3.72 ± 3.46j",
        ("5", "20", "15.2", "−3.72", "3.46"),
        lambda: (
            V(PID, "PID from the specs", "d_ratio"),
            F(PID, "PID from the specs").gains.extra_pole,
            _pct(_metrics(F(PID, "PID from the specs")).overshoot),
            _zero_upper(F(PID, "PID from the specs")).real,
            _zero_upper(F(PID, "PID from the specs")).imag,
        ),
    ),
    Computed(PID, "5 is its default", ("5",), lambda: (float(DEFAULTS["d_ratio"]),)),
    Computed(
        PID,
        "a constant load torque of 1 N m now leaves a constant error of 0.238 rad",
        ("1", "0.238"),
        lambda: (1.0, -F(PID, "Disturbance rejection").analysis.disturbance.steady_state_error),
    ),
    Fact(
        PID,
        "load torque of 1 N m",
        lambda: F(PID, "Disturbance rejection").analysis.disturbance.unit == "N m",
    ),
    Computed(
        PID,
        "(ratio 20). The overshoot drops to 5.9 %",
        ("20", "5.9"),
        lambda: (
            V(PID, "Moving the extra pole", "d_ratio"),
            _pct(_metrics(F(PID, "Moving the extra pole")).overshoot),
        ),
    ),
    Computed(
        PID,
        "(−3.92 ± 3.99j against −4 ± 4.19j)",
        ("−3.92", "3.99", "−4", "4.19"),
        lambda: (
            _zero_upper(F(PID, "Moving the extra pole")).real,
            _zero_upper(F(PID, "Moving the extra pole")).imag,
            F(PID, "Moving the extra pole").spec.poles[0].real,
            F(PID, "Moving the extra pole").spec.poles[0].imag,
        ),
    ),
    Computed(
        PID,
        "(K_P = 168.4, K_D = 21.5, K_I = 671.9)",
        ("168.4", "21.5", "671.9"),
        lambda: (
            F(PID, "Moving the extra pole").gains.Kp,
            F(PID, "Moving the extra pole").gains.Kd,
            F(PID, "Moving the extra pole").gains.Ki,
        ),
    ),
    Computed(
        PID,
        "*d / (ζ_d ω_nd)* to 20.",
        ("20",),
        lambda: (V(PID, "Moving the extra pole", "d_ratio"),),
    ),
    Computed(
        PID, "With d = 5 ζ ω_n the studio's locus", ("5",), lambda: (V(PID, F9, "d_ratio", False),)
    ),
    Fact(
        PID,
        "its branches end on the complex zeros",
        lambda: any(z.imag != 0 for z in F(PID, F9, False).analysis.locus.open_loop_zeros),
    ),
    Computed(
        PID,
        "set the extra-pole ratio to 0.6 (d = 2.4 1/s).",
        ("0.6", "2.4", "1"),
        lambda: (V(PID, F9, "d_ratio"), F(PID, F9).gains.extra_pole, None),
    ),
    Given(PID, "K_P² ≥ 4 K_D K_I", "the condition for real zeros"),
    Fact(
        PID,
        "Now K_P² ≥ 4 K_D K_I and the zeros are real",
        lambda: F(PID, F9).gains.Kp ** 2 >= 4 * F(PID, F9).gains.Kd * F(PID, F9).gains.Ki,
    ),
    Computed(
        PID,
        "at −3.67 and −2.62, as in the figure, but the extra pole at −2.4 is only 0.6 times as far "
        "left as the dominant poles, against the chapter's own 3x rule, and the overshoot is "
        "21.9 %",
        ("−3.67", "−2.62", "−2.4", "0.6", "3", "21.9"),
        lambda: (
            min(z.real for z in F(PID, F9).gains.zeros),
            max(z.real for z in F(PID, F9).gains.zeros),
            -F(PID, F9).gains.extra_pole,
            F(PID, F9).gains.extra_pole / F(PID, F9).spec.sigma,
            None,  # the rule
            _pct(_metrics(F(PID, F9)).overshoot),
        ),
    ),
    Given(PID, "the 3x rule cannot both hold", "the chapter's 3x rule"),
    Computed(
        PID, "down to 0.6; at 0.7 the zeros", ("0.6", "0.7"), lambda: (V(PID, F9, "d_ratio"), 0.7)
    ),
    Fact(
        PID,
        "at 0.7 the zeros are complex again",
        lambda: _pid_zeros_real(0.5) and _pid_zeros_real(0.6) and not _pid_zeros_real(0.7),
    ),
    # -- 6. disturbances --------------------------------------------------------------------------
    Fact(
        DI,
        "a constant load torque of 1 N m at the motor shaft with θ_d = 0",
        lambda: F(DI, "A load under PD", False).analysis.disturbance.unit == "N m",
    ),
    Computed(
        DI,
        "(PD from the specs, 5 % and 1 s): the joint gives way by up to 0.250 rad and settles "
        "0.238 "
        "rad off, because K_p = 8.399 V/rad makes a stiffness of only 4.20 N m/rad",
        ("5", "1", "0.250", "0.238", "8.399", "4.20"),
        lambda: (
            _pct(F(DI, "A load under PD", False).spec.overshoot),
            F(DI, "A load under PD", False).spec.settling_time,
            F(DI, "A load under PD", False).analysis.disturbance.peak,
            -F(DI, "A load under PD", False).analysis.disturbance.steady_state_error,
            F(DI, "A load under PD", False).gains.Kp,
            F(DI, "A load under PD", False).motor.K_t
            * F(DI, "A load under PD", False).gains.Kp
            / F(DI, "A load under PD", False).motor.R,
        ),
    ),
    Computed(
        DI,
        "halve the settling time to 0.5 s. K_p = ω_nd² T_m/K_m grows four times, to 33.6, and the "
        "steady error falls four times, to 0.0595 rad",
        ("0.5", "33.6", "0.0595"),
        lambda: (
            F(DI, "A load under PD").spec.settling_time,
            F(DI, "A load under PD").gains.Kp,
            -F(DI, "A load under PD").analysis.disturbance.steady_state_error,
        ),
    ),
    Fact(
        DI,
        "grows four times, to 33.6, and the steady error falls four times",
        lambda: (
            math.isclose(
                F(DI, "A load under PD").gains.Kp, 4 * F(DI, "A load under PD", False).gains.Kp
            )
            and math.isclose(
                4 * F(DI, "A load under PD").analysis.disturbance.steady_state_error,
                F(DI, "A load under PD", False).analysis.disturbance.steady_state_error,
            )
        ),
    ),
    Computed(
        DI,
        "type 0.5 into the settling time",
        ("0.5",),
        lambda: (V(DI, "A load under PD", "settling_time"),),
    ),
    Given(DI, "K_p = ω_nd² T_m/K_m (176.22", "the formula 176.22"),
    Computed(
        DI,
        "(76.2 % overshoot), but the steady error under the load is the same 0.0595 rad",
        ("76.2", "0.0595"),
        lambda: (
            _pct(_metrics(F(DI, "Only K_p matters")).overshoot),
            -F(DI, "Only K_p matters").analysis.disturbance.steady_state_error,
        ),
    ),
    Computed(
        DI, "(from the specs, d = 5 ζ ω_n)", ("5",), lambda: (V(DI, "The integrator", "d_ratio"),)
    ),
    Computed(
        DI,
        "the joint gives way by only 0.0076 rad and comes back to θ_d exactly (the steady error "
        "is 0)",
        ("0.0076", "0"),
        lambda: (
            F(DI, "The integrator").analysis.disturbance.peak,
            F(DI, "The integrator").analysis.disturbance.steady_state_error,
        ),
    ),
    Computed(
        DI,
        "gear ratio 100): the preview move ends 7.6 mrad off target",
        ("100", "7.6"),
        lambda: (
            A(DI, "Gravity on an arm", False)["gear_ratio"],
            1e3 * A(DI, "Gravity on an arm", False)["final_error"],
        ),
    ),
    Given(DI, "like the 1 N m load above", "the studio's unit load"),
    Computed(
        DI,
        "The final error drops to zero and the largest error on the way from 17.3 mrad to 1.7 mrad",
        ("17.3", "1.7"),
        lambda: (
            1e3 * A(DI, "Gravity on an arm", False)["max_error"],
            1e3 * A(DI, "Gravity on an arm")["max_error"],
        ),
    ),
    Fact(
        DI,
        "The final error drops to zero",
        lambda: A(DI, "Gravity on an arm")["final_error"] < 1e-9,
    ),
    # -- 7. saturation ------------------------------------------------------------------------
    Computed(SAT, "a 1 rad step", ("1",), lambda: (V(SAT, "How much voltage?", "step"),)),
    Computed(
        SAT,
        "the impulse K_D = 1.5 V s at t = 0",
        ("1.5", "0"),
        lambda: (
            F(SAT, "How much voltage?").analysis.voltage.impulse,
            float(F(SAT, "How much voltage?").analysis.voltage.t[0]),
        ),
    ),
    Computed(
        SAT,
        "a regular part of up to 8.40 V",
        ("8.40",),
        lambda: (F(SAT, "How much voltage?").analysis.voltage.peak,),
    ),
    Computed(
        SAT,
        "lower V_max to 5 V. The clipped response (drawn beside the linear one) overshoots only "
        "4.9 % "
        "instead of 12.7 %, and needs about 1.06 s instead of 0.87 s to settle",
        ("5", "4.9", "12.7", "1.06", "0.87"),
        lambda: (
            V(SAT, "Clip it", "V_max"),
            _pct(_clipped(SAT, "Clip it", 5.0)[0]),
            _pct(_metrics(F(SAT, "Clip it")).overshoot),
            _clipped(SAT, "Clip it", 5.0)[1],
            _metrics(F(SAT, "Clip it")).settling_time,
        ),
    ),
    Computed(
        SAT,
        "The linear design asks for 120.4 V, 24 times the 5 V limit.",
        ("120.4", "24", "5"),
        lambda: (
            F(SAT, "Wind-up").analysis.voltage.peak,
            F(SAT, "Wind-up").analysis.voltage.peak / V(SAT, "Wind-up", "V_max"),
            V(SAT, "Wind-up", "V_max"),
        ),
    ),
    Computed(
        SAT,
        "drives the clipped response to 64.9 % overshoot",
        ("64.9",),
        lambda: (_pct(_clipped(SAT, "Wind-up", 5.0)[0]),),
    ),
    Computed(
        SAT,
        "the clipped PID overshoots 13.1 % instead of 64.9 %",
        ("13.1", "64.9"),
        lambda: (
            _pct(_clipped(SAT, "Anti-windup", 5.0, anti_windup=True)[0]),
            _pct(_clipped(SAT, "Wind-up", 5.0)[0]),
        ),
    ),
    # -- 8. independent joints ------------------------------------------------------------------
    Given(IJ, "D_ii(theta) + N^2 J_m", "176.1 at the joint"),
    Given(IJ, "the gear ratio N = 1/r", "the definition of N"),
    Computed(
        IJ,
        "With the default drive (J_m = 3e-5 kg m², N = 100) the shoulder sees between 0.875 and "
        "1.73 "
        "kg m² depending on the elbow angle (max/min 1.97), and the rotor's N² J_m = 0.3 kg m² is "
        "only 17.4 % of the largest value; the elbow always sees 0.4445 kg m².",
        ("3e-5", "100", "0.875", "1.73", "1.97", "0.3", "17.4", "0.4445"),
        lambda: (
            _inertia("planar_2r", 100)[2][0].rotor_inertia,
            A(IJ, "The inertia one joint sees", False)["gear_ratio"],
            _inertia("planar_2r", 100)[0][0],
            _inertia("planar_2r", 100)[1][0],
            A(IJ, "The inertia one joint sees", False)["inertia_ratio"],
            _inertia("planar_2r", 100)[2][0].reflected_inertia,
            _pct(
                _inertia("planar_2r", 100)[2][0].reflected_inertia
                / _inertia("planar_2r", 100)[1][0]
            ),
            _inertia("planar_2r", 100)[1][1],
        ),
    ),
    Fact(
        IJ,
        "the elbow always sees",
        lambda: _inertia("planar_2r", 100)[0][1] == _inertia("planar_2r", 100)[1][1],
    ),
    Computed(
        IJ,
        "lower the gear ratio N from 100 to 10. The rotor's share drops to 0.2 % and the "
        "shoulder's "
        "inertia now varies 2.48 times",
        ("100", "10", "0.2", "2.48"),
        lambda: (
            A(IJ, "The inertia one joint sees", False)["gear_ratio"],
            A(IJ, "The inertia one joint sees")["gear_ratio"],
            _pct(
                _inertia("planar_2r", 10)[2][0].reflected_inertia / _inertia("planar_2r", 10)[1][0]
            ),
            _inertia("planar_2r", 10)[1][0] / _inertia("planar_2r", 10)[0][0],
        ),
    ),
    Fact(
        IJ,
        "the shoulder's inertia now varies 2.48 times",
        lambda: (
            A(IJ, "The inertia one joint sees")["inertia_ratio"]
            == _inertia("planar_2r", 10)[1][0] / _inertia("planar_2r", 10)[0][0]
        ),
    ),
    Given(IJ, "is ω_nd² (N² J_m + D_ii)", "the loop stiffness formula"),
    Computed(
        IJ,
        "At N = 10 the move ends 9.6 mrad off target (7.6 mrad at N = 100). Try this: raise N to "
        "300. "
        "The rotor now dominates (the inertia varies only 1.26 times), the loops are stiffer, and "
        "the "
        "final error falls to 2.8 mrad.",
        ("10", "9.6", "7.6", "100", "300", "1.26", "2.8"),
        lambda: (
            A(IJ, "Gravity gets through", False)["gear_ratio"],
            1e3 * A(IJ, "Gravity gets through", False)["final_error"],
            1e3 * A(IJ, "The inertia one joint sees", False)["final_error"],
            A(IJ, "The inertia one joint sees", False)["gear_ratio"],
            A(IJ, "Gravity gets through")["gear_ratio"],
            A(IJ, "Gravity gets through")["inertia_ratio"],
            1e3 * A(IJ, "Gravity gets through")["final_error"],
        ),
    ),
    Computed(
        IJ,
        "type 300 into *Gear ratio N*",
        ("300",),
        lambda: (V(IJ, "Gravity gets through", "gear_ratio"),),
    ),
    Computed(
        IJ,
        "Back at N = 10, the coupling depends on where the arm is. Try this: set the elbow target "
        "to 0°",
        ("10", "0"),
        lambda: (
            A(IJ, "The configuration matters")["gear_ratio"],
            V(IJ, "The configuration matters", "target_2"),
        ),
    ),
    Computed(
        IJ,
        "sees its largest inertia, 1.43 kg m². The final error doubles, from 9.6 to 18.3 mrad.",
        ("1.43", "9.6", "18.3"),
        lambda: (
            effective_inertia(
                robot_named("planar_2r"),
                np.radians([V(IJ, "The configuration matters", "target_1"), 0.0]),
                _inertia("planar_2r", 10)[2],
            )[0],
            1e3 * A(IJ, "The configuration matters", False)["final_error"],
            1e3 * A(IJ, "The configuration matters")["final_error"],
        ),
    ),
    Fact(
        IJ,
        "sees its largest inertia",
        lambda: math.isclose(
            effective_inertia(
                robot_named("planar_2r"), np.radians([60.0, 0.0]), _inertia("planar_2r", 10)[2]
            )[0],
            _inertia("planar_2r", 10)[1][0],
            rel_tol=1e-3,
        ),
    ),
    Computed(
        IJ,
        "elbow back to 30° and N = 1000. The rotor's N² J_m = 30 kg m² is now 95 % of what the "
        "shoulder sees and the inertia hardly varies (1.03 times)",
        ("30", "1000", "30", "95", "1.03"),
        lambda: (
            V(IJ, "Too much gear", "target_2"),
            A(IJ, "Too much gear")["gear_ratio"],
            _inertia("planar_2r", 1000)[2][0].reflected_inertia,
            _pct(
                _inertia("planar_2r", 1000)[2][0].reflected_inertia
                / _inertia("planar_2r", 1000)[1][0]
            ),
            A(IJ, "Too much gear")["inertia_ratio"],
        ),
    ),
    Computed(
        IJ,
        "now costs 30 kg m² of rotor to accelerate too: the elbow hits its 25 N m effort limit, "
        "the "
        "move saturates and the largest error grows to 89.2 mrad",
        ("30", "25", "89.2"),
        lambda: (
            _inertia("planar_2r", 1000)[2][1].reflected_inertia,
            _arm_run(IJ, "Too much gear")[0][1].effort_limit,
            1e3 * A(IJ, "Too much gear")["max_error"],
        ),
    ),
    Fact(
        IJ,
        "the elbow hits its 25 N m effort limit",
        lambda: bool(_arm_run(IJ, "Too much gear")[1].saturated[:, 1].any()),
    ),
    Computed(
        IJ,
        "type 1000 into *Gear ratio N* and set the slider *elbow [°]* to 30",
        ("1000", "30"),
        lambda: (V(IJ, "Too much gear", "gear_ratio"), V(IJ, "Too much gear", "target_2")),
    ),
    # -- 9. trajectories ------------------------------------------------------------------------
    Computed(
        TR,
        "the first error is the whole move (676 mrad at the elbow)",
        ("676",),
        lambda: (1e3 * A(TR, "A step is not a trajectory", False)["max_error"],),
    ),
    Fact(
        TR,
        "the whole move (676 mrad at the elbow)",
        lambda: (
            int(np.argmax(np.abs(_arm_run(TR, "A step is not a trajectory", False)[1].errors[0])))
            == 1
        ),
    ),
    Computed(
        TR,
        "The largest tracking error falls to 17.3 mrad",
        ("17.3",),
        lambda: (1e3 * A(TR, "A step is not a trajectory")["max_error"],),
    ),
    Given(TR, "grows as 1/T²", "the quintic's scaling"),
    Computed(
        TR,
        "shorten the move from 2 s to 0.3 s. The largest error grows from 17.3 to 97.9 mrad (30.4 "
        "mrad "
        "at 1 s, 58.5 mrad at 0.5 s), and at 0.3 s",
        ("2", "0.3", "17.3", "97.9", "30.4", "1", "58.5", "0.5", "0.3"),
        lambda: (
            V(TR, "How fast?", "move_time", False),
            V(TR, "How fast?", "move_time"),
            1e3 * A(TR, "How fast?", False)["max_error"],
            1e3 * A(TR, "How fast?")["max_error"],
            1e3 * compute({**inputs_at(TR, "How fast?"), "move_time": 1.0}).arm.names["max_error"],
            1.0,
            1e3 * compute({**inputs_at(TR, "How fast?"), "move_time": 0.5}).arm.names["max_error"],
            0.5,
            V(TR, "How fast?", "move_time"),
        ),
    ),
    Computed(
        TR,
        "set the slider *Move time [s]* to 0.3",
        ("0.3",),
        lambda: (V(TR, "How fast?", "move_time"),),
    ),
    Computed(
        TR,
        "back at 2 s, choose",
        ("2",),
        lambda: (V(TR, "A straight line in Cartesian space", "move_time"),),
    ),
    Computed(
        TR,
        "(largest error 32.1 mrad instead of 17.3) and the end effector is up to 12.4 mm",
        ("32.1", "17.3", "12.4"),
        lambda: (
            1e3 * A(TR, "A straight line in Cartesian space")["max_error"],
            1e3 * A(TR, "A straight line in Cartesian space", False)["max_error"],
            1e3 * A(TR, "A straight line in Cartesian space")["max_ee_error"],
        ),
    ),
    Computed(
        TR,
        "stays within 0.011 mm of its planned point on the line",
        ("0.011",),
        lambda: (1e3 * A(TR, "Who computes the error")["max_ee_error"],),
    ),
    Computed(
        TR,
        "computed torque in joint space on the same line stays within 0.034 mm",
        ("0.034",),
        lambda: (
            1e3
            * compute(
                {**inputs_at(TR, "Who computes the error"), "arm_controller": "computed_torque"}
            ).arm.names["max_ee_error"],
        ),
    ),
    # -- 10. computed torque ----------------------------------------------------------------------
    Computed(
        CT,
        "gear ratio 100 (lesson 8)",
        ("100",),
        lambda: (A(CT, "Independent joints, the baseline")["gear_ratio"],),
    ),
    Computed(
        CT,
        "the largest joint error is 17.3 mrad and the arm ends 7.6 mrad off target",
        ("17.3", "7.6"),
        lambda: (
            1e3 * A(CT, "Independent joints, the baseline")["max_error"],
            1e3 * A(CT, "Independent joints, the baseline")["final_error"],
        ),
    ),
    Computed(
        CT,
        "The largest error is 0.023 mrad,",
        ("0.023",),
        lambda: (1e3 * A(CT, "Inverse dynamics")["max_error"],),
    ),
    Computed(
        CT,
        "740 times smaller",
        ("740",),
        lambda: (
            A(CT, "Independent joints, the baseline")["max_error"]
            / A(CT, "Inverse dynamics")["max_error"],
        ),
        sig=2,
    ),
    Given(CT, "K_P = ω_nd² and K_D = 2 ζ_d ω_nd", "the gains of 176.51"),
    Computed(
        CT,
        "error-dynamics spec (5 %, 0.2 s)",
        ("5", "0.2"),
        lambda: (
            V(CT, "The error dynamics of 176.51", "arm_overshoot_pct"),
            V(CT, "The error dynamics of 176.51", "arm_settling_time"),
        ),
    ),
    Computed(
        CT,
        "the error starts at the full step (676 mrad)",
        ("676",),
        lambda: (1e3 * A(CT, "The error dynamics of 176.51", False)["max_error"],),
    ),
    Computed(
        CT,
        "the error takes 0.319 s, not the 0.2 s of the spec, to fall below 2 % of its start",
        ("0.319", "0.2", "2"),
        lambda: (
            _time_to_2pct(CT, "The error dynamics of 176.51", False),
            V(CT, "The error dynamics of 176.51", "arm_settling_time"),
            None,  # the 2 % band
        ),
    ),
    Computed(
        CT,
        "below 2 % after 0.204 s",
        ("2", "0.204"),
        lambda: (2.0, _time_to_2pct(CT, "The error dynamics of 176.51", True)),
    ),
    Computed(
        CT,
        "the payload is 50 % heavier",
        ("50",),
        lambda: (A(CT, "A wrong model")["payload_error"],),
    ),
    Computed(
        CT,
        "the largest error grows from 0.023 to 3.3 mrad and the arm ends 1.6 mrad off target",
        ("0.023", "3.3", "1.6"),
        lambda: (
            1e3 * A(CT, "A wrong model", False)["max_error"],
            1e3 * A(CT, "A wrong model")["max_error"],
            1e3 * A(CT, "A wrong model")["final_error"],
        ),
    ),
    Computed(
        CT,
        "*Model error: payload [%]* to 50",
        ("50",),
        lambda: (V(CT, "A wrong model", "payload_error_pct"),),
    ),
    Computed(
        CT,
        "(largest error 2.9 mrad, 1.5 mrad off at the end)",
        ("2.9", "1.5"),
        lambda: (
            1e3 * A(CT, "The feedforward form")["max_error"],
            1e3 * A(CT, "The feedforward form")["final_error"],
        ),
    ),
    # -- 11. Cartesian --------------------------------------------------------------------------
    Computed(
        CA,
        "The preview ends 1.74 m from the goal",
        ("1.74",),
        lambda: (A(CA, "The printed position error", False)["final_ee_error"],),
    ),
    Fact(
        CA,
        "(the arm even leaves its joint limits)",
        lambda: any(
            "left its limits" in w
            for w in frame_at(CA, "The printed position error", False).arm.warnings
        ),
    ),
    Computed(
        CA,
        "the goal jumps 0.311 m away",
        ("0.311",),
        lambda: (A(CA, "Error dynamics in task space", False)["max_ee_error"],),
    ),
    Computed(
        CA,
        "says, from 0.311 m",
        ("0.311",),
        lambda: (A(CA, "Error dynamics in task space")["max_ee_error"],),
    ),
    Fact(
        CA,
        "to less than 1e-9 m at the end of the preview",
        lambda: A(CA, "Error dynamics in task space")["final_ee_error"] < 1e-9,
    ),
    Computed(
        CA,
        "At θ₂ = 0 the arm is stretched and J loses rank: its manipulability w = l₁ l₂ |sin θ₂| "
        "is 0.",
        ("0", "0"),
        lambda: (
            V(CA, "Stretched out: a singularity", "target_2"),
            A(CA, "Stretched out: a singularity", False)["min_manipulability"],
        ),
        sig=None,
    ),
    Computed(
        CA,
        "The studio warns below w = 0.02.",
        ("0.02",),
        lambda: (robot_named("planar_2r").info.singularity_warning,),
    ),
    Fact(
        CA,
        "grow without bound near the goal and the joints saturate",
        lambda: all(sat for _, sat in _nudged(CA, "Stretched out: a singularity", False)),
    ),
    Fact(
        CA,
        "anywhere from under a millimetre to over a centimetre short",
        lambda: (
            min(e for e, _ in _nudged(CA, "Stretched out: a singularity", False)) < 1e-3
            and max(e for e, _ in _nudged(CA, "Stretched out: a singularity", False)) > 1e-2
        ),
    ),
    Fact(
        CA,
        "without saturating, whatever the nudge",
        lambda: (
            not any(sat for _, sat in _nudged(CA, "Stretched out: a singularity", True))
            and max(e for e, _ in _nudged(CA, "Stretched out: a singularity", True))
            - min(e for e, _ in _nudged(CA, "Stretched out: a singularity", True))
            < 1e-6
        ),
    ),
    Computed(
        CA,
        "ends 0.108 mm from the goal without saturating",
        ("0.108",),
        lambda: (1e3 * A(CA, "Stretched out: a singularity")["final_ee_error"],),
    ),
    Computed(
        CA,
        "The Panda has 7 joints for a 6-axis task: J is 6 x 7",
        ("7", "6", "6", "7"),
        lambda: (
            robot_named("panda").nv,
            len(robot_named("panda").info.task_axes),
            len(robot_named("panda").info.task_axes),
            robot_named("panda").nv,
        ),
    ),
    Fact(
        CA,
        "which the studio refuses with a message",
        lambda: (
            "square Jacobian" in frame_at(CA, "Redundant arms", False).arm.errors.get("arm", "")
        ),
    ),
    # -- 12. reading critically -------------------------------------------------------------------
    Given(RC, "K_t^2/(J L))$ gives", "the printed formula"),
    Computed(
        RC,
        "(J = 0.125 kg m², R = 1 Ω, B = 0, K_t = K_b = 0.5, L = 10 µH), T_m = 6.25e-7 s, and the "
        "printed 176.6 gives K_m = 2.5e-6 rad/(V s)",
        ("0.125", "1", "0", "0.5", "10", "6.25e-7", "2.5e-6"),
        lambda: (
            F(RC, "176.5 and 176.6: the motor constants", False).motor.J,
            F(RC, "176.5 and 176.6: the motor constants", False).motor.R,
            F(RC, "176.5 and 176.6: the motor constants", False).motor.B,
            F(RC, "176.5 and 176.6: the motor constants", False).motor.K_t,
            1e6 * F(RC, "176.5 and 176.6: the motor constants", False).motor.L,
            *_printed_motor(F(RC, "176.5 and 176.6: the motor constants", False).motor),
        ),
    ),
    Fact(
        RC,
        "K_t = K_b = 0.5",
        lambda: (
            F(RC, "176.5 and 176.6: the motor constants", False).motor.K_t
            == F(RC, "176.5 and 176.6: the motor constants", False).motor.K_b
        ),
    ),
    Computed(
        RC,
        "as JR + BL = 0.125 where (JR + BL)/(JL) = 100000 1/s is meant",
        ("0.125", "100000", "1"),
        lambda: (
            F(RC, "176.5 and 176.6: the motor constants", False).motor.J
            * F(RC, "176.5 and 176.6: the motor constants", False).motor.R,
            F(RC, "176.5 and 176.6: the motor constants", False).motor.velocity_den[1]
            / F(RC, "176.5 and 176.6: the motor constants", False).motor.velocity_den[0],
            None,  # the unit 1/s
        ),
    ),
    Computed(
        RC,
        "Check: the studio shows T_m = 0.5 s and K_m = 2 rad/(V s). Try this: double L to 2e-5 H. "
        "The "
        "printed forms would now say 1.25e-6 s; the studio still shows 0.5 s and 2 rad/(V s)",
        ("0.5", "2", "2e-5", "1.25e-6", "0.5", "2"),
        lambda: (
            F(RC, "176.5 and 176.6: the motor constants", False).motor.T_m,
            F(RC, "176.5 and 176.6: the motor constants", False).motor.K_m,
            F(RC, "176.5 and 176.6: the motor constants").motor.L,
            _printed_motor(F(RC, "176.5 and 176.6: the motor constants").motor)[0],
            F(RC, "176.5 and 176.6: the motor constants").motor.T_m,
            F(RC, "176.5 and 176.6: the motor constants").motor.K_m,
        ),
    ),
    Computed(
        RC,
        "type 2e-5 into L",
        ("2e-5",),
        lambda: (V(RC, "176.5 and 176.6: the motor constants", "L"),),
    ),
    Computed(
        RC,
        "Predict for 10 % overshoot and a 1 s settling time: the printed 176.15 gives ζ_d = ln "
        "0.1/√(π² "
        "+ ln 0.2) = −0.801 (its first form even takes the square root of ln 0.2 = −1.61), and the "
        "printed 176.16 gives ω_nd = −4.99 rad/s.",
        ("10", "1", "0.1", "0.2", "−0.801", "0.2", "−1.61", "−4.99"),
        lambda: (
            _pct(F(RC, "176.15 and 176.16: damping and natural frequency").spec.overshoot),
            F(RC, "176.15 and 176.16: damping and natural frequency").spec.settling_time,
            F(RC, "176.15 and 176.16: damping and natural frequency").spec.overshoot,
            2.0 * F(RC, "176.15 and 176.16: damping and natural frequency").spec.overshoot,
            _printed_spec(0.1, 1.0)[0],
            2.0 * F(RC, "176.15 and 176.16: damping and natural frequency").spec.overshoot,
            math.log(
                2.0 * F(RC, "176.15 and 176.16: damping and natural frequency").spec.overshoot
            ),
            _printed_spec(0.1, 1.0)[1],
        ),
    ),
    Computed(
        RC,
        "set the overshoot to 10 %. The studio's corrected forms give ζ_d = 0.591 and ω_nd = 6.77 "
        "rad/s",
        ("10", "0.591", "6.77"),
        lambda: (
            V(RC, "176.15 and 176.16: damping and natural frequency", "overshoot_pct"),
            F(RC, "176.15 and 176.16: damping and natural frequency").spec.zeta,
            F(RC, "176.15 and 176.16: damping and natural frequency").spec.wn,
        ),
    ),
    Given(RC, "ζ_d ω_nd = 4/t_s as 176.14", "the formula 176.14"),
    Computed(
        RC,
        "type 10 into overshoot",
        ("10",),
        lambda: (V(RC, "176.15 and 176.16: damping and natural frequency", "overshoot_pct"),),
    ),
    Computed(
        RC,
        "At 10 % it does (0.876 s for a 1 s spec). Try this: go back to 5 %. The target's true 2 % "
        "settling time is 1.034 s",
        ("10", "0.876", "1", "5", "2", "1.034"),
        lambda: (
            _pct(F(RC, '176.14: "a conservative approximation"', False).spec.overshoot),
            F(RC, '176.14: "a conservative approximation"', False).spec.true_settling_time,
            F(RC, '176.14: "a conservative approximation"', False).spec.settling_time,
            _pct(F(RC, '176.14: "a conservative approximation"').spec.overshoot),
            None,  # the 2 % band
            F(RC, '176.14: "a conservative approximation"').spec.true_settling_time,
        ),
    ),
    Given(RC, "true 2 % settling", "the 2 % band"),
    Given(RC, "4/(ζ_d ω_nd)", "the settling estimate 176.14"),
    Computed(
        RC,
        "Predict by hand for 5 % and 1 s: K_p = ω_nd² T_m/K_m = 8.399 V/rad (176.32) and K_D = (2 "
        "· "
        "0.6901 · 5.796 · 0.5 − 1)/2 = 1.5 V s/rad.",
        ("5", "1", "8.399", "2", "0.6901", "5.796", "0.5", "1", "2", "1.5"),
        lambda: (
            _pct(F(RC, "176.33: ω_n or ω_nd").spec.overshoot),
            F(RC, "176.33: ω_n or ω_nd").spec.settling_time,
            F(RC, "176.33: ω_n or ω_nd").spec.wn ** 2
            * F(RC, "176.33: ω_n or ω_nd").motor.T_m
            / F(RC, "176.33: ω_n or ω_nd").motor.K_m,
            None,
            F(RC, "176.33: ω_n or ω_nd").spec.zeta,
            F(RC, "176.33: ω_n or ω_nd").spec.wn,
            F(RC, "176.33: ω_n or ω_nd").motor.T_m,
            None,
            F(RC, "176.33: ω_n or ω_nd").motor.K_m,
            (
                2 * F(RC, "176.33: ω_n or ω_nd").spec.sigma * F(RC, "176.33: ω_n or ω_nd").motor.T_m
                - 1
            )
            / F(RC, "176.33: ω_n or ω_nd").motor.K_m,
        ),
    ),
    Computed(
        RC,
        "*manual* gains (K_p = 1, K_D = 0)",
        ("1", "0"),
        lambda: (
            V(RC, "176.33: ω_n or ω_nd", "Kp", False),
            V(RC, "176.33: ω_n or ω_nd", "Kd", False),
        ),
    ),
    Computed(
        RC,
        "land on the target, real part −4",
        ("−4",),
        lambda: (_upper(F(RC, "176.33: ω_n or ω_nd")).real,),
    ),
    Computed(
        RC,
        "Hint: K_p = 8.399, K_D = 1.5 (the K_p",
        ("8.399", "1.5"),
        lambda: (V(RC, "176.33: ω_n or ω_nd", "Kp"), V(RC, "176.33: ω_n or ω_nd", "Kd")),
    ),
    Computed(
        RC,
        "closed form for d = 20 1/s: K_P = T_m(ω_nd² + 2ζ_d ω_nd d)/K_m = 48.40, K_D = [T_m(2ζ_d "
        "ω_nd + "
        "d) − 1]/K_m = 6.5 and K_I = T_m ω_nd² d/K_m = 167.98",
        ("20", "1", "2", "48.40", "2", "1", "6.5", "167.98"),
        lambda: (
            F(PID, "PID from the specs").gains.extra_pole,
            None,  # the unit 1/s
            None,  # 2 zeta_d w_nd
            F(PID, "PID from the specs").gains.Kp,
            None,  # 2 zeta_d w_nd
            None,  # the 1 of T_m (...) - 1
            F(PID, "PID from the specs").gains.Kd,
            F(PID, "PID from the specs").gains.Ki,
        ),
    ),
    Fact(
        RC,
        "for d = 20 1/s",
        lambda: math.isclose(F(PID, "PID from the specs").gains.extra_pole, 20.0),
    ),
    Computed(
        RC,
        "The poles land on −20 and −4 ± 4.19j, but the zeros are −3.72 ± 3.46j",
        ("−20", "−4", "4.19", "−3.72", "3.46"),
        lambda: (
            min(p.real for p in _slow_poles(F(RC, 'The PID gains and the "real" zeros'))),
            _upper(F(RC, 'The PID gains and the "real" zeros')).real,
            _upper(F(RC, 'The PID gains and the "real" zeros')).imag,
            _zero_upper(F(RC, 'The PID gains and the "real" zeros')).real,
            _zero_upper(F(RC, 'The PID gains and the "real" zeros')).imag,
        ),
    ),
    Computed(
        RC,
        "Hint: K_P = 48.399, K_D = 6.5, K_I = 167.98.",
        ("48.399", "6.5", "167.98"),
        lambda: (
            V(RC, 'The PID gains and the "real" zeros', "Kp"),
            V(RC, 'The PID gains and the "real" zeros', "Kd"),
            V(RC, 'The PID gains and the "real" zeros', "Ki"),
        ),
    ),
    Fact(
        RC,
        "K_P = 48.399, K_D = 6.5, K_I = 167.98",
        lambda: all(
            math.isclose(
                V(RC, 'The PID gains and the "real" zeros', k),
                getattr(F(PID, "PID from the specs").gains, g),
                rel_tol=1e-4,
            )
            for k, g in (("Kp", "Kp"), ("Kd", "Kd"), ("Ki", "Ki"))
        ),
    ),
    Computed(
        RC,
        "(ζ = 0.707, ω_n = 1 rad/s, zero at −ω_n²) the chapter prints the poles' real part as s = "
        "ζ ω_n "
        "= 0.707 and the zero as s = 1.",
        ("0.707", "1", "0.707", "1"),
        lambda: (
            F(RC, "176.43 and 176.44: two lost minus signs").spec.zeta,
            F(RC, "176.43 and 176.44: two lost minus signs").spec.wn,
            F(RC, "176.43 and 176.44: two lost minus signs").spec.sigma,
            F(RC, "176.43 and 176.44: two lost minus signs").spec.wn ** 2,
        ),
    ),
    Computed(
        RC,
        "its poles' real part is −0.707 and the zero is at −1, 1.41 times as far left",
        ("−0.707", "−1", "1.41"),
        lambda: (
            _upper(F(RC, "176.43 and 176.44: two lost minus signs")).real,
            F(RC, "176.43 and 176.44: two lost minus signs").gains.zeros[0].real,
            F(RC, "176.43 and 176.44: two lost minus signs").gains.zeros[0].real
            / _upper(F(RC, "176.43 and 176.44: two lost minus signs")).real,
        ),
    ),
    Computed(
        RC,
        "the preview ends 1.73 m from the goal and saturates",
        ("1.73",),
        lambda: (A(RC, "e_p = θ_d − θ: the Cartesian position error", False)["final_ee_error"],),
    ),
    Fact(
        RC,
        "and saturates",
        lambda: A(RC, "e_p = θ_d − θ: the Cartesian position error", False)["saturated"],
    ),
    Fact(
        RC,
        "(the final error is below 1e-9 m)",
        lambda: A(RC, "e_p = θ_d − θ: the Cartesian position error")["final_ee_error"] < 1e-9,
    ),
)
"""What every number of every lesson is (see the module docstring)."""


def _claims_of(lesson_id: str) -> list[Claim]:
    return [c for c in CLAIMS if c.lesson == lesson_id]


def test_every_claim_names_a_lesson():
    """Each claim belongs to a lesson that exists (a renamed lesson cannot drop its claims)."""
    assert {c.lesson for c in CLAIMS} <= set(LESSONS)


@pytest.mark.parametrize("lesson_id", sorted(LESSONS))
def test_every_stated_number_is_accounted_for(lesson_id):
    """Every claim's phrase is in the lesson, and every number of the lesson's text lies inside
    a phrase that a claim covers."""
    text = prose(lesson_id)
    covered: set[int] = set()
    missing = []
    for claim in _claims_of(lesson_id):
        start = text.find(claim.text)
        if start < 0:
            missing.append(claim.text)
        while start >= 0:
            covered.update(range(start, start + len(claim.text)))
            start = text.find(claim.text, start + 1)
    loose = [
        f"{m.group()!r} in ...{text[max(0, m.start() - 40) : m.end() + 20]}..."
        for m in stated_numbers(text)
        if m.start() not in covered
    ]
    assert (missing, loose) == ([], []), (
        f"{lesson_id}: phrases not in the lesson: {missing}; numbers no claim covers:\n"
        + "\n".join(loose)
    )


@pytest.mark.parametrize(
    "claim",
    [c for c in CLAIMS if isinstance(c, Computed)],
    ids=lambda c: f"{c.lesson}:{c.text[:40]}",
)
def test_each_stated_number_is_what_robolab_computes(claim: Computed):
    """The numbers of a phrase, as printed, are robolab's values rounded to the digits shown."""
    assert [m.group() for m in stated_numbers(claim.text)] == list(claim.shown), claim.text
    values = tuple(claim.value())
    assert len(values) == len(claim.shown), (claim.text, values)
    wrong = [
        f"{shown} (robolab: {float(value):.6g})"
        for shown, value in zip(claim.shown, values, strict=True)
        if value is not None and not rounds_to(float(value), shown, claim.sig)
    ]
    assert wrong == [], f"{claim.lesson}: {claim.text!r}: " + ", ".join(wrong)


@pytest.mark.parametrize(
    "claim", [c for c in CLAIMS if isinstance(c, Fact)], ids=lambda c: f"{c.lesson}:{c.text[:40]}"
)
def test_each_stated_fact_holds(claim: Fact):
    """A statement the lesson makes (a bound, a range, a message) holds in the studio."""
    assert claim.holds(), f"{claim.lesson}: {claim.text!r}"


def test_rounding_reads_numbers_as_printed():
    """rounds_to compares decimals, e-notation mantissas and significant digits as printed."""
    assert rounds_to(12.668, "12.7") and not rounds_to(12.75, "12.7")
    assert (
        rounds_to(-4.0002, "−4")
        and rounds_to(6.25e-7, "6.25e-7")
        and not rounds_to(6.2e-7, "6.25e-7")
    )
    assert rounds_to(742.0, "740", sig=2) and not rounds_to(742.0, "740")
    assert rounds_to(3.0, "3.00") and not rounds_to(2.99, "3.00")


def test_stated_numbers_skip_references_and_formula_constants():
    """Equation and lesson references and a formula's constants are not stated numbers."""
    text = "see 176.33 and lesson 4: $K_p = 1/(4 K_m T_m) = 0.25$ gives 12.7 % in the planar 2R arm"
    assert [m.group() for m in stated_numbers(text)] == ["0.25", "12.7"]
