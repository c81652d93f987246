"""The studio's pure step: newest panel values in, one :class:`Frame` to draw out.

:func:`compute` parses what the student typed, builds :class:`~robolab.Motor`,
:class:`~robolab.Spec` and :class:`~robolab.Gains` (by :func:`~robolab.design` or by
hand), calls :func:`~robolab.core.analysis.analyze` and arranges the result with
:mod:`robolab.app.plots`. It never touches viser, so it is tested directly; the session's
worker calls it and pushes the frame. Every :class:`~robolab.errors.RobolabError` stops at
the panel it belongs to (``Frame.errors``); the studio then keeps the last good plots.
"""

from __future__ import annotations

import html
import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.analysis import Analysis, analyze
from ..core.design import CONTROLLERS, Gains, design
from ..core.motor import Motor
from ..core.specs import Spec
from ..errors import ParameterError, RobolabError, check_number
from . import plots
from .arm_model import ArmFrame, compute_arm, is_arm, robot_by_name
from .presets import PRESETS, preset_by_name

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = [
    "CONTROLLERS",
    "DEFAULTS",
    "GAIN_MODES",
    "MOTOR_FIELDS",
    "P_MATCH",
    "Frame",
    "compute",
    "compute_single",
    "fmt",
    "inputs_from_preset",
    "parse_number",
]

MOTOR_FIELDS = ("J_m", "J_l", "r", "B", "R", "L", "K_t", "K_b")
"""Motor constants in panel order (names as in :class:`~robolab.Motor`)."""

GAIN_MODES = ("from specs", "manual")
"""How the gains are set: pole placement from the specs, or typed/slid by hand."""

P_MATCH = ("w_nd (176.22)", "zeta_d")
"""What a P design matches: the chapter's w_nd (176.22) or the damping zeta_d."""

_NUMERIC_FAILURES = (ArithmeticError, np.linalg.LinAlgError, ValueError)
"""What numpy/scipy raise on extreme but admissible values (overflow, NaN matrices)."""

_log = logging.getLogger("robolab.app")


def _numeric_message(stage: str, exc: BaseException) -> str:
    # Admissible but extreme inputs (R = 1e-235) can overflow inside the math; the student
    # gets a plain message and the log a line to report, never a traceback.
    _log.warning("robolab: %s failed numerically: %s: %s", stage, type(exc).__name__, exc)
    return (
        f"cannot compute the {stage} with these values ({type(exc).__name__}: {exc}); "
        "try values closer to a real motor"
    )


# Which panel shows an error about which input.
_PANEL_OF = {name: "motor" for name in MOTOR_FIELDS} | {
    "overshoot": "specs",
    "settling_time": "specs",
    "Kp": "controller",
    "Kd": "controller",
    "Ki": "controller",
    "extra_pole": "controller",
    "extra pole ratio": "controller",
    "V_max": "simulation",
    "step": "simulation",
}


def fmt(x: float, digits: int = 6) -> str:
    """Number as the studio writes it into a text box: ``digits`` significant digits."""
    return f"{x:.{digits}g}"


def parse_number(text: object) -> object:
    """``float(text)`` when the text is a number, else ``text`` unchanged.

    The constructors (``Motor``, ``Spec``, ``check_number``) then reject the leftovers with
    a message naming the field and its range, e.g. ``"R must be a finite number in (0,
    1e+09] Ohm (got 'abc')"``. Only ``float()`` ever sees the text: nothing the browser sends
    is evaluated.
    """
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return float(text)
    if isinstance(text, str):
        s = text.strip()
        if "," in s and "." not in s:  # a decimal comma, as many students type it
            s = s.replace(",", ".")
        try:
            return float(s)
        except ValueError:
            return text.strip()
    return text


def inputs_from_preset(preset: int | str = 0) -> dict[str, Any]:
    """Panel values of a preset, by index or key/name: motor constants and its suggested spec."""
    p = PRESETS[preset] if isinstance(preset, int) else preset_by_name(preset)
    out: dict[str, Any] = {name: fmt(getattr(p.motor, name)) for name in MOTOR_FIELDS}
    out["overshoot_pct"] = round(100.0 * p.overshoot, 3)
    out["settling_time"] = fmt(p.settling_time)
    return out


DEFAULTS: dict[str, Any] = {
    "preset": PRESETS[0].key,
    **inputs_from_preset(0),
    "full": True,
    "controller": "PD",
    "gain_mode": GAIN_MODES[0],
    "d_ratio": 5.0,
    "p_match": P_MATCH[0],
    "Kp": "1",
    "Kd": "0",
    "Ki": "0",
    "V_max": "12",
    "step": "1",
    "saturation": False,
    "anti_windup": False,
}
"""Initial panel values of a new session (the first preset, PD from specs)."""


@dataclass(frozen=True)
class Frame:
    """Everything one recomputation produced, ready to push to a session's widgets."""

    motor: Motor | None = None
    """The motor, or None when a motor constant is invalid."""
    spec: Spec | None = None
    """The spec, or None when it is invalid."""
    gains: Gains | None = None
    """The gains analysed (designed or manual), or None."""
    analysis: Analysis | None = None
    """The analysis, or None when any input was invalid."""
    errors: dict[str, str] = field(default_factory=dict)
    """Panel name ("motor", "specs", "controller", "simulation", "result") -> message."""
    motor_md: str = ""
    """Motor readouts (J, T_m, K_m, poles, dominant-pole ratio) as markdown."""
    spec_md: str = ""
    """Spec readouts (zeta_d, w_nd, ...) as markdown."""
    gains_md: str = ""
    """Controller readouts (gains, zeros, target poles) as markdown."""
    gain_text: dict[str, str] = field(default_factory=dict)
    """Designed gains as text for the manual boxes ("Kp", "Kd", "Ki"); empty in manual mode."""
    result_md: str = ""
    """Result panel: spec vs actual with met / not met marks, and all warnings."""
    locus: plots.FigureDict | None = None
    """Root-locus figure."""
    step: plots.PlotData | None = None
    """Step-response chart data (None: keep the last good one)."""
    voltage: plots.PlotData | None = None
    """Motor-voltage chart data."""
    disturbance: plots.PlotData | None = None
    """Load-disturbance chart data."""
    link_angle: tuple[np.ndarray, np.ndarray] | None = None
    """(t [s], link angle [rad]) that the 3D arm plays."""
    stable: bool = False
    """Whether the analysed loop is stable (time plots are only replaced when it is)."""
    setpoint: float = math.nan
    """Commanded link angle r * step [rad] (the green line in 3D)."""
    arm: ArmFrame | None = None
    """The multi-joint part (:func:`robolab.app.arm_model.compute_arm`): plan, preview,
    readouts; None for a single-joint robot."""

    @property
    def ok(self) -> bool:
        """True when the frame carries a full analysis and no input error."""
        return self.analysis is not None and not self.errors


def _esc(text: str) -> str:
    # Messages can quote what the student typed; markdown in viser renders raw HTML.
    return html.escape(text, quote=False)


def _pole(p: complex) -> str:
    if math.isinf(p.real):
        return "none (L = 0)"
    if abs(p.imag) < 1e-12 * max(1.0, abs(p.real)):
        return f"{p.real:.5g}"
    return f"{p.real:.5g} ± {abs(p.imag):.5g}j"


def _motor_md(m: Motor) -> str:
    ratio = m.dominant_pole_ratio
    lines = [
        "| | |",
        "|---|---|",
        f"| J = J_m + r² J_l (176.1) | {m.J:.5g} kg m² |",
        f"| T_m = J R/(R B + K_t K_b) (176.5) | {m.T_m:.5g} s |",
        f"| K_m = K_t/(R B + K_t K_b) (176.6) | {m.K_m:.5g} rad/(V s) |",
        f"| mechanical pole | {_pole(m.mechanical_pole)} 1/s |",
        f"| electrical pole | {_pole(m.electrical_pole)} 1/s |",
        f"| dominant-pole ratio | {'∞' if math.isinf(ratio) else f'{ratio:.4g}'} |",
    ]
    md = "\n".join(lines)
    if not m.reduced_model_valid:
        md += (
            f"\n\n⚠ **3x rule fails**: the electrical pole is only {ratio:.3g}x as far left as "
            "the mechanical one, so the reduced model K_m/(s(T_m s+1)) misleads; tick "
            "*full model (with L)*."
        )
    return md


def _spec_md(s: Spec) -> str:
    return "\n".join(
        [
            "| | |",
            "|---|---|",
            f"| ζ_d (176.15, corrected) | {s.zeta:.5g} |",
            f"| ω_nd (176.16, corrected) | {s.wn:.5g} rad/s |",
            f"| ζ_d ω_nd = 4/t_s (176.14) | {s.sigma:.5g} 1/s |",
            f"| ω_d (176.41) | {s.wd:.5g} rad/s |",
            f"| target's true 2 % settling | {s.true_settling_time:.4g} s |",
        ]
    )


def _gains_md(g: Gains, mode: str) -> str:
    rows = ["| | |", "|---|---|", f"| K_p | {g.Kp:.6g} V/rad |"]
    if g.controller in ("PD", "PID"):
        rows.append(f"| K_D | {g.Kd:.6g} V s/rad |")
    if g.controller == "PID":
        rows.append(f"| K_I | {g.Ki:.6g} V/(rad s) |")
    zs = g.zeros
    if zs:
        rows.append(f"| zeros of K(s) | {', '.join(_pole(z) for z in zs)} |")
    if g.extra_pole is not None:
        rows.append(f"| extra pole d | {g.extra_pole:.5g} 1/s |")
    if g.zeta_reached is not None:
        rows.append(f"| ζ reached (176.23) | {g.zeta_reached:.4g} |")
    head = "Gains by pole placement:" if mode == GAIN_MODES[0] else "Gains set by hand:"
    return head + "\n\n" + "\n".join(rows)


def _mark(ok: bool | None) -> str:
    if ok is None:
        return "–"
    # Plain glyphs in colour: emoji fonts are often missing (headless Chromium has none).
    if ok:
        return '<span style="color:#2ca02c">✓ met</span>'
    return '<span style="color:#d62728">✗ not met</span>'


def _result_md(frame_spec: Spec | None, a: Analysis, warnings: list[str]) -> str:
    m = a.metrics
    os_ok: bool | None = None
    ts_ok: bool | None = None
    os_txt = "–"
    ts_txt = "–"
    if a.stable and math.isfinite(m.overshoot):
        os_txt = f"{100 * m.overshoot:.3g} %"
        if frame_spec is not None:
            os_ok = m.overshoot <= frame_spec.overshoot * (1 + 1e-9)
    if a.stable and math.isfinite(m.settling_time):
        ts_txt = f"{m.settling_time:.4g} s"
        if frame_spec is not None:
            ts_ok = m.settling_time <= frame_spec.settling_time * (1 + 1e-9)
    if not a.stable:
        os_ok = ts_ok = False
    sp_os = f"{100 * frame_spec.overshoot:.3g} %" if frame_spec else "–"
    sp_ts = f"{frame_spec.settling_time:.4g} s" if frame_spec else "–"
    lines = [
        "| | spec | actual | |",
        "|---|---|---|---|",
        f"| overshoot | ≤ {sp_os} | {os_txt} | {_mark(os_ok)} |",
        f"| 2 % settling | ≤ {sp_ts} | {ts_txt} | {_mark(ts_ok)} |",
    ]
    if a.stable and math.isfinite(m.peak_time):
        lines.append(f"| peak time | | {m.peak_time:.4g} s | |")
    if a.stable and math.isfinite(m.steady_state_error):
        lines.append(f"| steady-state error | | {m.steady_state_error:.3g} | |")
    md = "\n".join(lines)
    if warnings:
        md += "\n\n" + "\n".join(f"- ⚠ {_esc(w)}" for w in warnings)
    return md


def _number(name: str, raw: object, *, unit: str = "", high: float = 1e9) -> float:
    return check_number(name, parse_number(raw), unit=unit, high=high)


def _gain(name: str, raw: object, unit: str) -> float:
    return check_number(name, parse_number(raw), unit=unit, low=-1e12, low_open=False, high=1e12)


def _manual_gains(inputs: Mapping[str, Any], controller: str) -> Gains:
    kp = _gain("Kp", inputs.get("Kp"), "V/rad")
    kd = _gain("Kd", inputs.get("Kd"), "V s/rad") if controller in ("PD", "PID") else 0.0
    ki = _gain("Ki", inputs.get("Ki"), "V/(rad s)") if controller == "PID" else 0.0
    return Gains(kp, kd, ki, controller=controller)


def _design(inputs: Mapping[str, Any], motor: Motor, spec: Spec, controller: str) -> Gains:
    if controller == "PID":
        ratio = check_number("extra pole ratio", parse_number(inputs.get("d_ratio")), high=1e6)
        return design(motor, spec, "PID", extra_pole=ratio * spec.sigma)
    if controller == "P":
        match = "zeta" if str(inputs.get("p_match")) == P_MATCH[1] else "wn"
        return design(motor, spec, "P", p_match=match)
    return design(motor, spec, controller)


SATURATION_SAMPLES = 500
"""Samples of the clipped-amplifier simulation (its cost grows with them: ~50 ms for a PID)."""


def _saturation(
    motor: Motor, gains: Gains, v_max: float, step: float, full: bool, anti_windup: bool
) -> tuple[plots.Saturated, tuple[str, ...]]:
    """Clipped-amplifier simulation (:func:`robolab.core.saturation.simulate_saturated`) on
    its own time grid (a clipped motor may need longer), angle per unit of step."""
    from ..core.saturation import simulate_saturated

    sim = simulate_saturated(
        motor,
        gains,
        v_max=v_max,
        step=step,
        n_samples=SATURATION_SAMPLES,
        anti_windup=anti_windup,
        full=full,
    )
    out = plots.Saturated(
        t=np.asarray(sim.t, dtype=float),
        theta=np.asarray(sim.theta, dtype=float) / step,
        e_m=np.asarray(sim.e_m, dtype=float),
    )
    return out, tuple(sim.warnings)


def compute(inputs: Mapping[str, Any], robot: Robot | None = None) -> Frame:
    """One frame from the newest panel values (see :data:`DEFAULTS` for the keys).

    Never raises a :class:`~robolab.errors.RobolabError`: each one becomes a message in
    ``Frame.errors`` under the panel it belongs to, and the stages after it are skipped.

    For a multi-joint robot -- ``robot``, or else the catalogue robot named by
    ``inputs["robot"]`` -- ``Frame.arm`` holds :func:`~robolab.app.arm_model.compute_arm` of
    the same inputs (its errors stay in ``Frame.arm.errors``). An unknown robot name is a
    message in ``Frame.errors["robot"]``.
    """
    frame = compute_single(inputs)
    if robot is None and inputs.get("robot") not in (None, ""):
        try:
            robot = robot_by_name(str(inputs["robot"]))
        except RobolabError as exc:
            return replace(frame, errors={**frame.errors, "robot": str(exc)})
    if is_arm(robot):
        assert robot is not None
        return replace(frame, arm=compute_arm(inputs, robot))
    return frame


def compute_single(inputs: Mapping[str, Any]) -> Frame:
    """The single-joint part of :func:`compute`: design and analysis of the Motor panel."""
    errors: dict[str, str] = {}

    def fail(exc: RobolabError, default: str) -> None:
        panel = _PANEL_OF.get(getattr(exc, "field", None) or "", default)
        errors.setdefault(panel, str(exc))

    motor: Motor | None = None
    spec: Spec | None = None
    gains: Gains | None = None
    try:
        motor = Motor(**{name: parse_number(inputs.get(name)) for name in MOTOR_FIELDS})
    except RobolabError as exc:
        fail(exc, "motor")
    try:
        pct = check_number(
            "overshoot",
            parse_number(inputs.get("overshoot_pct")),
            unit="%",
            high=100,
            high_open=True,
        )
        spec = Spec(overshoot=pct / 100.0, settling_time=parse_number(inputs.get("settling_time")))
    except RobolabError as exc:
        fail(exc, "specs")
    v_max = step = math.nan
    try:
        v_max = _number("V_max", inputs.get("V_max"), unit="V", high=1e6)
        step = _number("step", inputs.get("step"), unit="rad", high=1e3)
    except RobolabError as exc:
        fail(exc, "simulation")

    controller = str(inputs.get("controller", "PD"))
    mode = str(inputs.get("gain_mode", GAIN_MODES[0]))
    full = bool(inputs.get("full", True))
    motor_md = spec_md = ""
    try:
        motor_md = _motor_md(motor) if motor is not None else ""
    except RobolabError as exc:
        fail(exc, "motor")
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("motor", _numeric_message("motor readouts", exc))
        motor = None
    try:
        spec_md = _spec_md(spec) if spec is not None else ""
    except RobolabError as exc:
        fail(exc, "specs")
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("specs", _numeric_message("spec readouts", exc))
        spec = None
    gain_text: dict[str, str] = {}
    try:
        if controller not in CONTROLLERS:
            raise ParameterError(
                f"controller must be one of P, PD, PID for a single joint (got {controller!r})",
                "controller",
            )
        if mode == GAIN_MODES[1]:
            gains = _manual_gains(inputs, controller)
        elif motor is not None and spec is not None:
            gains = _design(inputs, motor, spec, controller)
            gain_text = {"Kp": fmt(gains.Kp), "Kd": fmt(gains.Kd), "Ki": fmt(gains.Ki)}
    except RobolabError as exc:
        fail(exc, "controller")
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("controller", _numeric_message("design", exc))
        gains = None
    gains_md = ""
    try:
        gains_md = _gains_md(gains, mode) if gains is not None else ""
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("controller", _numeric_message("controller readouts", exc))
        gains = None

    base = dict(
        motor=motor,
        spec=spec,
        gains=gains,
        motor_md=motor_md,
        spec_md=spec_md,
        gains_md=gains_md,
        gain_text=gain_text,
    )
    if motor is None or gains is None or (mode == GAIN_MODES[0] and spec is None):
        return Frame(errors=errors, **base)

    try:
        a = analyze(motor, gains, full=full)
    except RobolabError as exc:
        errors["result"] = f"analysis failed: {exc}"
        return Frame(errors=errors, **base)
    except _NUMERIC_FAILURES as exc:
        errors["result"] = _numeric_message("analysis", exc)
        return Frame(errors=errors, **base)

    warnings: list[str] = []
    if not gains.feasible and gains.reason:
        warnings.append(f"infeasible design: {gains.reason}")
    warnings += list(gains.warnings)
    warnings += [w for w in a.warnings if w not in warnings]
    if not a.stable:
        unstable = [p for p in a.poles if p.real >= 0]
        where = ", ".join(_pole(p) for p in unstable[:3])
        warnings.insert(
            0,
            f"unstable loop: closed-loop pole(s) at {where} 1/s; the time plots keep the last "
            "stable design",
        )
    if motor is not None and not full and not motor.reduced_model_valid:
        warnings.append("the reduced model is not valid for this motor (3x rule fails)")

    saturated: plots.Saturated | None = None
    if a.stable and math.isfinite(step) and math.isfinite(v_max):
        peak_v = step * a.voltage.peak
        if peak_v > v_max:
            warnings.append(
                f"the command needs up to {peak_v:.4g} V for a {step:g} rad step, beyond the "
                f"amplifier limit V_max = {v_max:g} V"
            )
        if a.voltage.impulse != 0.0:
            warnings.append(
                f"the derivative term puts an impulse of {step * a.voltage.impulse:.4g} V s into "
                "e_m at t = 0 (not drawn); no amplifier delivers it (simulate saturation to see "
                "what a real one does)"
            )
        if bool(inputs.get("saturation", False)):
            try:
                saturated, sat_warnings = _saturation(
                    motor, gains, v_max, step, full, bool(inputs.get("anti_windup", False))
                )
                warnings += [f"with saturation: {w}" for w in sat_warnings]
            except RobolabError as exc:
                errors["simulation"] = str(exc)
            except _NUMERIC_FAILURES as exc:
                errors["simulation"] = _numeric_message("saturation simulation", exc)

    try:
        result_md = _result_md(spec, a, warnings)
        if spec is None and errors.get("specs"):
            result_md = "Specs invalid: the result is shown without spec marks.\n\n" + result_md
        locus = plots.locus_figure(a, spec)
        step_pd = voltage_pd = dist_pd = None
        link = None
        if a.stable:
            step_pd = plots.step_plot(a, spec, saturated)
            # An invalid V_max (or step) is reported in its panel; keep the last voltage plot.
            if math.isfinite(v_max) and math.isfinite(step):
                voltage_pd = plots.voltage_plot(a, step, v_max, saturated)
            dist_pd = plots.disturbance_plot(a)
            s = step if math.isfinite(step) else 1.0
            theta = saturated.theta if saturated is not None else np.asarray(a.y, dtype=float)
            tt = saturated.t if saturated is not None else np.asarray(a.t, dtype=float)
            # Angles are motor-shaft angles; the link turns r times as far (176.1).
            link = (np.asarray(tt, dtype=float), motor.r * s * np.asarray(theta, dtype=float))
    except _NUMERIC_FAILURES as exc:
        errors["result"] = _numeric_message("plots", exc)
        return Frame(errors=errors, **base)
    return Frame(
        analysis=a,
        errors=errors,
        result_md=result_md,
        locus=locus,
        step=step_pd,
        voltage=voltage_pd,
        disturbance=dist_pd,
        link_angle=link,
        stable=a.stable,
        setpoint=motor.r * step if math.isfinite(step) else math.nan,
        **base,
    )
