"""Every input of the studio in one table: what it is, its unit, what it accepts, its default.

A student's slider or text box, a lesson's ``set`` / ``solution`` block, ``robolab shot
--set``, a shared design file and the instructor's "Show this design" all go through
:func:`check`, so an input accepts the same values wherever it comes from, and a refusal
names the input and its range the same way (``"settling_time must be a finite number in
[1e-06, 1e+06] s (got 0)"``). The panels draw their widgets from the same rows (labels,
units, slider ranges, dropdown choices, hints).

Bounds are where the mathematics needs them: e.g. the settling time's lower bound keeps
w_n = 4/(zeta_d t_s) (corrected 176.16) far below the analysis' 1e9 rad/s for every overshoot
the studio accepts (M_p <= 60 % gives zeta_d >= 0.16); the motor constants' bounds are those
of :class:`robolab.Motor` (a test keeps the two equal). Sliders span exactly what is accepted.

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
    "joint_of",
    "label_of",
    "parse_number",
    "target_key",
    "target_range",
    "target_unit",
]

Kind = Literal["number", "choice", "flag"]

TEXT_LIMIT = 64
"""Longest text kept from any input [characters] (a number never needs more)."""

MOTOR_FIELDS = ("J_m", "J_l", "r", "B", "R", "L", "K_t", "K_b")
"""Motor constants in panel order (names as in :class:`robolab.Motor`)."""

MAX_JOINTS = 12
"""Joint-target inputs target_1 .. target_12 exist (robots with more joints hold the rest)."""


@dataclass(frozen=True)
class Input:
    """One row of the table."""

    name: str
    """Key in the session's inputs, lesson blocks, ``--set`` and shared designs."""
    kind: Kind
    """"number", "choice" (one of :attr:`choices`) or "flag" (true/false)."""
    label: str
    """What the panel shows."""
    panel: str
    """Panel whose message line reports a refusal: "motor", "specs", "controller",
    "simulation", "robot", "arm" or "target" ("plots" for the plot choices)."""
    unit: str = ""
    """Unit of a number as messages write it (ASCII, as :mod:`robolab.core` does)."""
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
    field: str = ""
    """Name messages use when it reads better than :attr:`name` ("gear ratio N")."""
    hint: str = ""
    """The panel's hover help."""

    @property
    def arm(self) -> bool:
        """Whether the input belongs to the multi-joint (arm) panels."""
        return self.panel in ("arm", "target")

    @property
    def what(self) -> str:
        """The input's name in messages."""
        return self.field or self.name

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
    """``float(text)`` when the text is a number, else ``text`` unchanged (stripped, and cut
    to :data:`TEXT_LIMIT` characters).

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


def _same(*keys: str) -> tuple[tuple[str, str], ...]:
    return tuple((k, k) for k in keys)


CONTROLLER_CHOICES = _same("P", "PD", "PID")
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


# -- the table ---------------------------------------------------------------------------------


def _num(name: str, panel: str, label: str, unit: str, low: float, high: float, **kw: Any):
    return Input(name, "number", label, panel, unit=unit, low=low, high=high, **kw)


def _text(name: str, panel: str, label: str, unit: str, low: float, high: float, exps, **kw):
    return _num(name, panel, label, unit, low, high, text=True, exponents=exps, **kw)


def _pick(name: str, panel: str, label: str, choices, default: str | None = None, **kw: Any):
    return Input(
        name, "choice", label, panel, choices=choices, default=default or choices[0][1], **kw
    )


def _flag(name: str, panel: str, label: str, default: bool, **kw: Any):
    return Input(name, "flag", label, panel, default=default, **kw)


def _motor(name: str, shown: str, exps: tuple[int, int], hint: str, zero_ok: bool = False):
    unit = shown.replace("²", "^2").replace("Ω", "Ohm")
    high = 1.0 if name == "r" else 1e9  # robolab.core.motor's bounds
    return _text(
        name,
        "motor",
        name,
        unit,
        0.0,
        high,
        exps,
        low_open=not zero_ok,
        hint=hint,
        shown_unit=shown if shown != unit else "",
    )


def _target(i: int) -> Input:
    return _num(
        f"target_{i}",
        "target",
        f"joint {i} target",
        "° or m",
        -math.inf,
        math.inf,
        hint="Target of one joint, within its URDF limits (degrees; metres if prismatic).",
    )


# The rows are kept one per line or two (ruff format would spread each over ten lines).
# fmt: off
_ROWS: tuple[Input, ...] = (
    # -- single joint: motor (176.1-176.8) ------------------------------------------------
    _pick("preset", "motor", "Preset", PRESET_CHOICES, "handbook"),
    _flag("full", "motor", "Full model (with L)", True,
          hint="Analyse the third-order model with the armature inductance (corrected 176.3) "
          "instead of the reduced K_m/(s(T_m s+1)) of 176.8. The design always uses the reduced "
          "model, as the chapter does."),
    _motor("J_m", "kg m²", (-8, 0), "Rotor inertia of the motor."),
    _motor("J_l", "kg m²", (-8, 0), "Link (load) inertia about the joint; referred to the motor "
           "as r² J_l (176.1).", zero_ok=True),
    _motor("r", "", (-3, 0), "Gear ratio r = link speed / motor speed (≤ 1); a 10:1 reduction "
           "is r = 0.1."),
    _motor("B", "N m s/rad", (-9, -1), "Viscous damping referred to the motor shaft.", True),
    _motor("R", "Ω", (-2, 3), "Armature resistance."),
    _motor("L", "H", (-7, -1), "Armature inductance; it adds the fast electrical pole.", True),
    _motor("K_t", "N m/A", (-4, 1), "Torque constant (torque per ampere)."),
    _motor("K_b", "V s/rad", (-4, 1), "Back-EMF constant (volts per rad/s); equals K_t in SI "
           "units."),
    # -- specs (176.12-176.17) --------------------------------------------------------------
    _num("overshoot_pct", "specs", "Overshoot M_p", "%", 0.0, 60.0, low_open=True, default=5.0,
         step=0.1, field="overshoot",
         hint="Largest allowed overshoot, in percent of the final value (176.13)."),
    _text("settling_time", "specs", "t_s", "s", 1e-6, 1e6, (-3, 2), default="1",
          hint="2 % settling time, read as t_s = 4/(ζ_d ω_nd) (176.14)."),
    # -- controller (176.18-176.48) ---------------------------------------------------------
    _pick("controller", "controller", "Structure", CONTROLLER_CHOICES, "PD"),
    _pick("gain_mode", "controller", "Gains", _same("from specs", "manual")),
    _num("d_ratio", "controller", "Extra pole d / (ζ_d ω_nd)", "", 0.5, 20.0, default=5.0,
         step=0.1, field="extra pole ratio",
         hint="PID: the third target pole sits at s = -d (176.48); the chapter's rule wants it "
         "at least 3x further left than the dominant poles."),
    _pick("p_match", "controller", "P matches", _same("w_nd (176.22)", "zeta_d")),
    _text("Kp", "controller", "K_p", "V/rad", -1e12, 1e12, (-3, 4), default="1",
          hint="Proportional gain."),
    _text("Kd", "controller", "K_D", "V s/rad", -1e12, 1e12, (-4, 3), default="0",
          hint="Derivative gain."),
    _text("Ki", "controller", "K_I", "V/(rad s)", -1e12, 1e12, (-2, 6), default="0",
          hint="Integral gain."),
    _flag("pd_terms", "plots", "Show the PD response's two terms (176.39 + 176.42)", False,
          hint="Draw the step response of a PD loop as the proportional term r_1(t) (176.39) plus "
          "the derivative term the zero adds (176.42), as Figure 176.8 does."),
    _flag("voltage_plots", "plots", "Show motor voltage and load disturbance", False,
          hint="Add the motor command e_m(t) against the amplifier limit (176.11) and the "
          "response to a step load torque below the step response."),
    _flag("present", "plots", "Presentation mode (projector)", False,
          hint="Large type, thick lines and markers, darker colours: for the back row of a "
          "lecture room. The page's own setting; a lesson or a shared design may carry it."),
    # -- simulation -------------------------------------------------------------------------
    _text("V_max", "simulation", "V_max", "V", 0.0, 1e6, (0, 3), low_open=True, default="12",
          hint="Amplifier limit: the largest voltage it delivers."),
    _text("step", "simulation", "θ_d step", "rad", 0.0, 1e3, (-2, 1), low_open=True,
          default="1", hint="Size of the step command (motor angle)."),
    _flag("saturation", "simulation", "Simulate saturation", False,
          hint="Clip e_m to ±V_max (and let a PID integrator wind up); the chapter ignores "
          "saturation."),
    _flag("anti_windup", "simulation", "Anti-windup (PID)", False,
          hint="Hold the integrator while the amplifier is saturated and the error pushes "
          "further into the limit (clamping)."),
    # -- robot and arm (176.4-176.6) --------------------------------------------------------
    Input("robot", "choice", "Robot", "robot", default="single_link",
          hint="The robot in the 3D view: a catalogue robot by name (the studio's menu)."),
    _pick("arm_controller", "arm", "Arm controller", ARM_CHOICES["arm_controller"],
          field="arm controller"),
    _pick("ij_structure", "arm", "Joint loops", CONTROLLER_CHOICES, "PD",
          field="independent-joint structure"),
    _pick("ct_mode", "arm", "Computed-torque form", ARM_CHOICES["ct_mode"],
          field="computed-torque form"),
    _num("payload_error_pct", "arm", "Model error: payload", "%", -90.0, 200.0, default=0.0,
         step=1.0, field="payload error"),
    _num("inertia_error_pct", "arm", "Model error: all links", "%", -90.0, 200.0, default=0.0,
         step=1.0, field="inertia error"),
    _pick("cart_inverse", "arm", "Jacobian inverse", ARM_CHOICES["cart_inverse"],
          field="Jacobian inverse"),
    _num("damping", "arm", "Damping λ", "", 0.0, 0.5, default=0.05, step=0.005),
    _pick("position_error", "arm", "Position error", ARM_CHOICES["position_error"],
          field="position error"),
    _num("arm_overshoot_pct", "arm", "Error dynamics M_p", "%", 0.5, 40.0, default=5.0,
         step=0.1, field="arm overshoot"),
    _text("arm_settling_time", "arm", "Error dynamics t_s", "s", 1e-3, 1e3, (-2, 1),
          default="0.2", field="arm settling time"),
    _text("gear_ratio", "arm", "Gear ratio N", "", 1.0, 1e5, (0, 3), default="100",
          field="gear ratio N"),
    _flag("saturate", "arm", "Saturate at effort limits", True),
    _pick("target_mode", "target", "Target", ARM_CHOICES["target_mode"], field="target mode"),
    _pick("path", "target", "Trajectory", ARM_CHOICES["path"], field="path"),
    _num("move_time", "target", "Move time", "s", 0.2, 10.0, default=2.0, step=0.1,
         field="move time"),
    _num("speed", "target", "Playback speed", "", 0.05, 2.0, default=1.0, step=0.05,
         field="playback speed"),
    *(_target(i) for i in range(1, MAX_JOINTS + 1)),
)
# fmt: on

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


def joint_of(name: str) -> int | None:
    """Joint index (from 0) of a joint-target input name (``target_3`` -> 2), else None."""
    head, _, tail = name.partition("_")
    return int(tail) - 1 if head == "target" and tail.isdigit() else None


def target_unit(robot: Robot, j: int) -> tuple[str, float]:
    """(unit shown, factor to SI) of joint j's target slider: degrees, or metres."""
    return ("m", 1.0) if robot.joint_kinds[j] == "prismatic" else ("°", math.pi / 180.0)


def target_range(robot: Robot, j: int) -> tuple[float, float]:
    """Range of joint j's target in slider units (its URDF limits, or +/-180 degrees),
    rounded to the slider's 4 decimals inward so that both ends are accepted."""
    _unit, f = target_unit(robot, j)
    lo, hi = float(robot.lower[j]), float(robot.upper[j])
    if not math.isfinite(lo) or not math.isfinite(hi):
        lo, hi = -math.pi, math.pi
    return math.ceil(lo / f * 1e4) / 1e4, math.floor(hi / f * 1e4) / 1e4


def _shown(value: object) -> str:
    if isinstance(value, str):
        return repr(value if len(value) <= TEXT_LIMIT else value[:TEXT_LIMIT] + "…")
    if isinstance(value, (int, float, bool, type(None))):
        return repr(value)
    return f"a {type(value).__name__}"


_TRUTH = {"true": True, "false": False, "on": True, "off": False, "yes": True, "no": False}


def check(
    name: str, value: object, *, robot: Robot | None = None, choices: tuple[str, ...] = ()
) -> Any:
    """``value`` as input ``name`` accepts it, or :class:`ParameterError` naming the input.

    Numbers come back as floats (text is parsed with :func:`parse_number`), flags as bools
    (also "true"/"false", "on"/"off", "yes"/"no", 1/0), choices as their key. A joint
    target is checked against ``robot``'s limits when ``robot`` is given. ``choices``
    narrows a choice to the keys this studio offers (the ``robot`` menu). Unknown names are
    refused too. The error's ``field`` is the input's name.
    """
    row = INPUTS.get(name) if isinstance(name, str) else None
    if row is None:
        raise ParameterError(f"unknown studio input {name!r}", None)
    if row.kind == "flag":
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        if isinstance(value, str) and value.strip().lower() in _TRUTH:
            return _TRUTH[value.strip().lower()]
        raise ParameterError(f"{row.what} must be true or false (got {_shown(value)})", name)
    if row.kind == "choice":
        return _check_choice(row, value, choices)
    what, unit, low, high = row.what, row.unit, row.low, row.high
    j = joint_of(name)
    if j is not None:
        low = high = None
        if robot is not None:
            if j >= robot.nv:
                raise ParameterError(
                    f"{name!r} is not an input of {robot.name!r} ({robot.nv} joints)", name
                )
            what = f"target of joint {robot.joint_names[j]!r}"
            unit = target_unit(robot, j)[0]
            low, high = target_range(robot, j)
    raw = value if isinstance(value, (int, float, str)) else _shown(value)
    try:
        return check_number(
            what,
            parse_number(raw),
            unit=unit,
            low=low,
            high=high,
            low_open=row.low_open,
            high_open=row.high_open,
        )
    except ParameterError as exc:
        raise ParameterError(str(exc), name) from None


def _check_choice(row: Input, value: object, choices: tuple[str, ...]) -> str:
    allowed = choices or row.keys
    if isinstance(value, str) and len(value) <= 4 * TEXT_LIMIT:
        text = value.strip()
        for k, label in row.choices or tuple((c, c) for c in allowed):
            if text in (k, label) and k in allowed:
                return k
    if row.choices and row.labels != row.keys:
        listed = "one of: " + ", ".join(lab for k, lab in row.choices if k in allowed)
    elif allowed:
        listed = "one of " + ", ".join(allowed)
    else:
        listed = "one of the studio's choices"
    raise ParameterError(f"{row.what} must be {listed} (got {_shown(value)})", row.name)
