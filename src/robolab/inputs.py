"""Every input of the studio in one table: what it is, its unit, what it accepts, its default.

A student's slider or text box, a lesson's ``set`` / ``solution`` block, ``robolab shot
--set``, a shared design file and the instructor's "Show this design" all go through
:func:`check`, so an input accepts the same values wherever it comes from, and a refusal
names the input and its range the same way (``"settling_time must be a finite number in
[1e-06, 1e+06] s (got 0)"``). The panels draw their widgets from the same rows (labels,
units, slider ranges, dropdown choices).

Bounds are where the mathematics needs them, not arbitrary: e.g. the settling time's lower
bound keeps w_n = 4/(zeta_d t_s) (corrected 176.16) below the analysis' 1e9 rad/s for every
overshoot the studio accepts (M_p <= 60 % gives zeta_d >= 0.16); the motor constants' bounds
are those of :class:`robolab.Motor` (a test keeps the two equal).

Pure data and parsing: no viser, no numpy. Values a student types stay text in the session
(the text box shows what was typed); :func:`parse_number` and :func:`check` turn them into
numbers only when they are used. Nothing is ever evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

from .errors import ParameterError, check_number

if TYPE_CHECKING:
    from .arm import Robot

__all__ = [
    "ARM_CHOICES",
    "ARM_INPUTS",
    "INPUTS",
    "MAX_JOINTS",
    "MOTOR_FIELDS",
    "TEXT_LIMIT",
    "Input",
    "canonical",
    "check",
    "label_of",
    "parse_number",
    "target_key",
    "target_range",
    "target_unit",
]

Kind = Literal["number", "choice", "flag"]

TEXT_LIMIT = 64
"""Longest text accepted for any input [characters] (a number never needs more)."""

MOTOR_FIELDS = ("J_m", "J_l", "r", "B", "R", "L", "K_t", "K_b")
"""Motor constants in panel order (names as in :class:`robolab.Motor`)."""

MAX_JOINTS = 12
"""Joint-target inputs target_1 .. target_12 exist (robots with more joints hold the rest)."""

_BIG = 1e9  # robolab.core.motor's bound on every motor constant


@dataclass(frozen=True)
class Input:
    """One row of the table."""

    name: str
    """Key in the session's inputs, lesson blocks, ``--set`` and shared designs."""
    kind: Kind
    """"number", "choice" (one of :attr:`choices`) or "flag" (true/false)."""
    label: str
    """What the panel shows."""
    unit: str = ""
    """Unit of a number, as messages write it (ASCII, as :mod:`robolab.core` does)."""
    shown_unit: str = ""
    """Unit as the panel shows it, when it differs from :attr:`unit` (``Ω`` for ``Ohm``)."""
    low: float | None = None
    """Lowest accepted number (None: unbounded)."""
    high: float | None = None
    """Highest accepted number (None: unbounded)."""
    low_open: bool = False
    """Whether :attr:`low` itself is refused."""
    high_open: bool = False
    """Whether :attr:`high` itself is refused."""
    choices: tuple[tuple[str, str], ...] = ()
    """(key, label) pairs of a choice; lessons and files may give either."""
    default: Any = None
    """Value of a new session (numbers typed in a text box are kept as text)."""
    text: bool = False
    """Whether the panel shows a text box (exact value, scientific notation) with a log10
    slider beside it, rather than a plain slider."""
    exponents: tuple[int, int] | None = None
    """Decades the log10 slider of a text field spans (10**lo .. 10**hi)."""
    step: float | None = None
    """Step of a plain slider."""
    hint: str = ""
    """The panel's hover help."""
    arm: bool = False
    """Whether the input belongs to the multi-joint (arm) panels."""

    def interval(self) -> str:
        """The accepted set as messages write it, e.g. ``(0, 1e+09] Ohm``."""
        lo = "(" if (self.low is None or self.low_open) else "["
        hi = ")" if (self.high is None or self.high_open) else "]"
        a = "-inf" if self.low is None else f"{self.low:g}"
        b = "inf" if self.high is None else f"{self.high:g}"
        return f"{lo}{a}, {b}{hi}" + (f" {self.unit}" if self.unit else "")

    @property
    def display_unit(self) -> str:
        """Unit the panel shows."""
        return self.shown_unit or self.unit

    @property
    def keys(self) -> tuple[str, ...]:
        """Choice keys in order."""
        return tuple(k for k, _ in self.choices)

    @property
    def labels(self) -> tuple[str, ...]:
        """Choice labels in order (what a dropdown offers)."""
        return tuple(lab for _, lab in self.choices)


def parse_number(text: object) -> object:
    """``float(text)`` when the text is a number, else ``text`` unchanged.

    A decimal comma is read as a point when there is no point (``"0,5"``), as many students
    type it. The checks then reject the leftovers with a message naming the field and its
    range, e.g. ``"R must be a finite number in (0, 1e+09] Ohm (got 'abc')"``. Only
    ``float()`` ever sees the text: nothing the browser sends is evaluated.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return float(text)
    if isinstance(text, str):
        s = text.strip()
        if len(s) > TEXT_LIMIT:
            return s[:TEXT_LIMIT] + "…"
        if "," in s and "." not in s:
            s = s.replace(",", ".")
        try:
            return float(s)
        except ValueError:
            return text.strip()
    return text


# -- choices ----------------------------------------------------------------------------------

CONTROLLER_CHOICES = (("P", "P"), ("PD", "PD"), ("PID", "PID"))
GAIN_MODE_CHOICES = (("from specs", "from specs"), ("manual", "manual"))
P_MATCH_CHOICES = (("w_nd (176.22)", "w_nd (176.22)"), ("zeta_d", "zeta_d"))
PRESET_CHOICES = (
    ("handbook", "Handbook worked example (K_m = 2, T_m = 0.5)"),
    ("ctms", "CTMS DC motor"),
    ("qube", "Quanser QUBE-Servo 2 with inertia disk"),
)
"""Motor presets (robolab.app.presets holds their numbers; a test keeps the two equal)."""

ARM_CHOICES: Mapping[str, tuple[tuple[str, str], ...]] = MappingProxyType(
    {
        "arm_controller": (
            ("independent_joint", "Independent joint (P/PD/PID)"),
            ("computed_torque", "Computed torque"),
            ("cartesian", "Cartesian"),
        ),
        "ij_structure": CONTROLLER_CHOICES,
        "ct_mode": (
            ("inverse_dynamics", "inverse dynamics (176.50-176.51)"),
            ("feedforward", "feedforward (176.49)"),
        ),
        "cart_inverse": (
            ("sr", "SR inverse (damped near singularities)"),
            ("dls", "damped least squares"),
            ("pinv", "pseudo-inverse"),
            ("inverse", "inverse J⁻¹ (square J only)"),
        ),
        "position_error": (
            ("p_d - p", "e_p = p_d − p (errata)"),
            ("theta_d - theta", "e_p = θ_d − θ (as printed)"),
        ),
        "target_mode": (("joints", "joint sliders"), ("gizmo", "3D gizmo (end effector)")),
        "path": (
            ("quintic", "point to point, quintic in joint space"),
            ("line", "straight line in Cartesian space"),
            ("step", "step (set point jumps)"),
        ),
    }
)
"""The arm dropdowns by input key, each a tuple of (key, label) choices."""


def _number(name: str, label: str, unit: str, low: float | None, high: float | None, **kw: Any):
    return Input(name, "number", label, unit=unit, low=low, high=high, **kw)


def _choice(name: str, label: str, choices: tuple[tuple[str, str], ...], default: str, **kw: Any):
    return Input(name, "choice", label, choices=choices, default=default, **kw)


def _motor(name: str, unit: str, exps: tuple[int, int], hint: str, *, zero_ok: bool = False):
    ascii_unit = unit.replace("²", "^2").replace("Ω", "Ohm")
    return _number(
        name,
        name,
        ascii_unit,
        0.0,
        1.0 if name == "r" else _BIG,
        low_open=not zero_ok,
        text=True,
        exponents=exps,
        hint=hint,
        shown_unit=unit if unit != ascii_unit else "",
    )


def _target(i: int) -> Input:
    return _number(
        f"target_{i}",
        f"joint {i} target",
        "° or m",
        None,
        None,
        arm=True,
        hint="Target of one joint, within its URDF limits (degrees; metres if prismatic).",
    )


_ROWS: tuple[Input, ...] = (
    # -- single joint: motor (176.1-176.8) --------------------------------------------------
    _choice("preset", "Preset", PRESET_CHOICES, "handbook"),
    Input("full", "flag", "Full model (with L)", default=True),
    _motor("J_m", "kg m²", (-8, 0), "Rotor inertia of the motor."),
    _motor(
        "J_l",
        "kg m²",
        (-8, 0),
        "Link (load) inertia about the joint; referred to the motor as r² J_l (176.1).",
        zero_ok=True,
    ),
    _motor(
        "r",
        "",
        (-3, 0),
        "Gear ratio r = link speed / motor speed (≤ 1); a 10:1 reduction is r = 0.1.",
    ),
    _motor(
        "B", "N m s/rad", (-9, -1), "Viscous damping referred to the motor shaft.", zero_ok=True
    ),
    _motor("R", "Ω", (-2, 3), "Armature resistance."),
    _motor(
        "L", "H", (-7, -1), "Armature inductance; it adds the fast electrical pole.", zero_ok=True
    ),
    _motor("K_t", "N m/A", (-4, 1), "Torque constant (torque per ampere)."),
    _motor(
        "K_b", "V s/rad", (-4, 1), "Back-EMF constant (volts per rad/s); equals K_t in SI units."
    ),
    # -- specs (176.12-176.17) ----------------------------------------------------------------
    _number(
        "overshoot_pct",
        "Overshoot M_p",
        "%",
        0.0,
        60.0,
        low_open=True,
        default=5.0,
        step=0.1,
        hint="Largest allowed overshoot, in percent of the final value (176.13).",
    ),
    _number(
        "settling_time",
        "t_s",
        "s",
        1e-6,
        1e6,
        text=True,
        exponents=(-3, 2),
        hint="2 % settling time, read as t_s = 4/(ζ_d ω_nd) (176.14).",
    ),
    # -- controller (176.18-176.48) -----------------------------------------------------------
    _choice("controller", "Structure", CONTROLLER_CHOICES, "PD"),
    _choice("gain_mode", "Gains", GAIN_MODE_CHOICES, "from specs"),
    _number(
        "d_ratio",
        "Extra pole d / (ζ_d ω_nd)",
        "",
        0.5,
        20.0,
        default=5.0,
        step=0.1,
        hint="PID: the third target pole sits at s = -d (176.48); the chapter's rule wants it "
        "at least 3x further left than the dominant poles.",
    ),
    _choice("p_match", "P matches", P_MATCH_CHOICES, "w_nd (176.22)"),
    _number(
        "Kp",
        "K_p",
        "V/rad",
        -1e12,
        1e12,
        default="1",
        text=True,
        exponents=(-3, 4),
        hint="Proportional gain.",
    ),
    _number(
        "Kd",
        "K_D",
        "V s/rad",
        -1e12,
        1e12,
        default="0",
        text=True,
        exponents=(-4, 3),
        hint="Derivative gain.",
    ),
    _number(
        "Ki",
        "K_I",
        "V/(rad s)",
        -1e12,
        1e12,
        default="0",
        text=True,
        exponents=(-2, 6),
        hint="Integral gain.",
    ),
    Input(
        "pd_terms",
        "flag",
        "Split PD response (176.39 + 176.42)",
        default=False,
        hint="Draw the PD step response as the proportional term r_1(t) (176.39) plus the "
        "derivative term (176.42) that the zero adds (Figure 176.8).",
    ),
    # -- simulation ---------------------------------------------------------------------------
    _number(
        "V_max",
        "V_max",
        "V",
        0.0,
        1e6,
        low_open=True,
        default="12",
        text=True,
        exponents=(0, 3),
        hint="Amplifier limit: the largest voltage it delivers.",
    ),
    _number(
        "step",
        "θ_d step",
        "rad",
        0.0,
        1e3,
        low_open=True,
        default="1",
        text=True,
        exponents=(-2, 1),
        hint="Size of the step command (motor angle).",
    ),
    Input(
        "saturation",
        "flag",
        "Simulate saturation",
        default=False,
        hint="Clip e_m to ±V_max (and let a PID integrator wind up); the chapter ignores "
        "saturation.",
    ),
    Input(
        "anti_windup",
        "flag",
        "Anti-windup (PID)",
        default=False,
        hint="Hold the integrator while the amplifier is saturated and the error pushes "
        "further into the limit (clamping).",
    ),
    # -- robot and arm (176.4-176.6) ----------------------------------------------------------
    Input(
        "robot",
        "choice",
        "Robot",
        default="single_link",
        hint="A catalogue robot by name (the choices depend on the studio).",
    ),
    _choice(
        "arm_controller",
        "Arm controller",
        ARM_CHOICES["arm_controller"],
        ARM_CHOICES["arm_controller"][0][1],
        arm=True,
    ),
    _choice("ij_structure", "Joint loops", CONTROLLER_CHOICES, "PD", arm=True),
    _choice(
        "ct_mode",
        "Computed-torque form",
        ARM_CHOICES["ct_mode"],
        ARM_CHOICES["ct_mode"][0][1],
        arm=True,
    ),
    _number(
        "payload_error_pct",
        "Model error: payload",
        "%",
        -90.0,
        200.0,
        default=0.0,
        step=1.0,
        arm=True,
    ),
    _number(
        "inertia_error_pct",
        "Model error: all links",
        "%",
        -90.0,
        200.0,
        default=0.0,
        step=1.0,
        arm=True,
    ),
    _choice(
        "cart_inverse",
        "Jacobian inverse",
        ARM_CHOICES["cart_inverse"],
        ARM_CHOICES["cart_inverse"][0][1],
        arm=True,
    ),
    _number("damping", "Damping λ", "", 0.0, 0.5, default=0.05, step=0.005, arm=True),
    _choice(
        "position_error",
        "Position error",
        ARM_CHOICES["position_error"],
        ARM_CHOICES["position_error"][0][1],
        arm=True,
    ),
    _number(
        "arm_overshoot_pct", "Error dynamics M_p", "%", 0.5, 40.0, default=5.0, step=0.1, arm=True
    ),
    _number(
        "arm_settling_time",
        "Error dynamics t_s",
        "s",
        1e-3,
        1e3,
        default="0.2",
        text=True,
        exponents=(-2, 1),
        arm=True,
    ),
    _number(
        "gear_ratio",
        "Gear ratio N",
        "",
        1.0,
        1e5,
        default="100",
        text=True,
        exponents=(0, 3),
        arm=True,
    ),
    Input("saturate", "flag", "Saturate at effort limits", default=True, arm=True),
    _choice(
        "target_mode",
        "Target",
        ARM_CHOICES["target_mode"],
        ARM_CHOICES["target_mode"][0][1],
        arm=True,
    ),
    _choice("path", "Trajectory", ARM_CHOICES["path"], ARM_CHOICES["path"][0][1], arm=True),
    _number("move_time", "Move time", "s", 0.2, 10.0, default=2.0, step=0.1, arm=True),
    _number("speed", "Playback speed", "", 0.05, 2.0, default=1.0, step=0.05, arm=True),
    *(_target(i) for i in range(1, MAX_JOINTS + 1)),
)

INPUTS: Mapping[str, Input] = MappingProxyType({row.name: row for row in _ROWS})
"""Every studio input by name, in panel order."""

ARM_INPUTS: tuple[str, ...] = tuple(row.name for row in _ROWS if row.arm)
"""Inputs of the arm panels (besides ``robot`` and the gizmo pose)."""


def canonical(name: str, value: object) -> str:
    """The key of a choice given its key or its label (KeyError if it is neither)."""
    text = str(value).strip()
    for k, label in INPUTS[name].choices:
        if text in (k, label):
            return k
    raise KeyError(text)


def label_of(name: str, value: object) -> str:
    """The label of a choice given its key or its label (KeyError if it is neither)."""
    return dict(INPUTS[name].choices)[canonical(name, value)]


def target_key(j: int) -> str:
    """Input name of joint j's target slider (j from 0)."""
    return f"target_{j + 1}"


def target_unit(robot: Robot, j: int) -> tuple[str, float]:
    """(unit shown, factor to SI) of joint j's target slider: degrees, or metres."""
    return ("m", 1.0) if robot.joint_kinds[j] == "prismatic" else ("°", math.pi / 180.0)


def target_range(robot: Robot, j: int) -> tuple[float, float]:
    """Slider range of joint j's target in slider units (its limits, or +/-180 degrees)."""
    _unit, f = target_unit(robot, j)
    lo, hi = float(robot.lower[j]), float(robot.upper[j])
    if not math.isfinite(lo) or not math.isfinite(hi):
        lo, hi = -math.pi, math.pi
    return lo / f, hi / f


def _refuse(row: Input, value: object, what: str) -> ParameterError:
    shown = value
    if isinstance(value, str) and len(value) > TEXT_LIMIT:
        shown = value[:TEXT_LIMIT] + "…"
    elif not isinstance(value, (str, int, float, bool, type(None))):
        shown = f"a {type(value).__name__}"
        return ParameterError(f"{row.name} must be {what} (got {shown})", row.name)
    return ParameterError(f"{row.name} must be {what} (got {shown!r})", row.name)


def check(name: str, value: object, *, robot: Robot | None = None, choices: tuple[str, ...] = ()):
    """``value`` as input ``name`` accepts it, or :class:`ParameterError` naming the input.

    Numbers come back as floats (text is parsed with :func:`parse_number`), flags as bools
    (also "true"/"false", "on"/"off", "yes"/"no", 1/0), choices as their key. A joint
    target is checked against ``robot``'s limits when ``robot`` is given. ``choices``
    replaces a choice's allowed keys when they depend on the studio (the ``robot`` menu).
    Unknown names are refused too.
    """
    row = INPUTS.get(name)
    if row is None:
        raise ParameterError(
            f"unknown studio input {name!r}", name if isinstance(name, str) else None
        )
    if row.kind == "flag":
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUTH:
            return _TRUTH[value.strip().lower()]
        raise _refuse(row, value, "true or false")
    if row.kind == "choice":
        allowed = choices or row.keys
        if isinstance(value, str) and len(value) <= 4 * TEXT_LIMIT:
            text = value.strip()
            if not row.choices:
                if text in allowed:
                    return text
            else:
                for k, label in row.choices:
                    if text in (k, label) and k in allowed:
                        return k
        shown = ", ".join(k for k in (row.keys or allowed) if k in allowed)
        raise _refuse(row, value, f"one of {shown}" if shown else "one of the studio's choices")
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise _refuse(row, value, f"a finite number in {row.interval()}")
    x = parse_number(value)
    low, high, unit = row.low, row.high, row.unit
    if robot is not None and name.startswith("target_"):
        j = int(name.split("_")[1]) - 1
        if j >= robot.nv:
            raise ParameterError(
                f"{name} is not an input of {robot.name!r} ({robot.nv} joints)", name
            )
        low, high = target_range(robot, j)
        unit = target_unit(robot, j)[0]
    return check_number(
        name,
        x,
        unit=unit,
        low=low,
        high=high,
        low_open=row.low_open,
        high_open=row.high_open,
    )


_TRUTH = {
    "true": True,
    "false": False,
    "on": True,
    "off": False,
    "yes": True,
    "no": False,
    "1": True,
    "0": False,
}
