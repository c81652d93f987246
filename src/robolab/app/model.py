"""The studio's pure step for the single joint: newest inputs in, one :class:`Frame` out.

:func:`compute_single` checks what the student typed against the input table
(:mod:`robolab.inputs`), builds :class:`~robolab.Motor`, :class:`~robolab.Spec` and
:class:`~robolab.Gains` (by :func:`~robolab.design` or by hand), calls
:func:`~robolab.core.analysis.analyze`, writes the readouts (:mod:`robolab.app.format`) and
arranges the plot data (:mod:`robolab.app.plots`). :func:`compute` adds the multi-joint part
(:mod:`robolab.app.arm_preview`) for robots with two or more joints. Neither touches viser,
so they are tested directly; the session's worker calls them and its panes push the frame.
Every :class:`~robolab.errors.RobolabError` stops at the panel it belongs to
(``Frame.errors``); the studio then keeps the last good plots.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ..core.analysis import Analysis, analyze
from ..core.design import CONTROLLERS, Gains, design
from ..core.motor import Motor
from ..core.specs import Spec
from ..errors import RobolabError
from ..inputs import INPUTS, MOTOR_FIELDS, check, parse_number
from . import format as fm
from . import plots
from .presets import PRESETS, preset_by_name

if TYPE_CHECKING:
    from ..arm import Robot
    from .arm_preview import ArmFrame

__all__ = [
    "CONTROLLERS",
    "DEFAULTS",
    "GAIN_MODES",
    "MOTOR_FIELDS",
    "P_MATCH",
    "SINGLE_KEYS",
    "Frame",
    "compute",
    "compute_single",
    "fmt",
    "inputs_from_preset",
    "parse_number",
]

GAIN_MODES: tuple[str, ...] = INPUTS["gain_mode"].keys
"""How the gains are set: pole placement from the specs, or typed/slid by hand."""

P_MATCH: tuple[str, ...] = INPUTS["p_match"].keys
"""What a P design matches: the chapter's w_nd (176.22) or the damping zeta_d."""

fmt = fm.fmt

_NUMERIC_FAILURES = (ArithmeticError, np.linalg.LinAlgError, ValueError)
"""What numpy/scipy raise on extreme but admissible values (overflow, NaN matrices)."""

_log = logging.getLogger("robolab.app")

# Fields the core's constructors name that are not studio inputs.
_CORE_PANEL = {"overshoot": "specs", "zeta": "specs", "wn": "specs", "extra_pole": "controller"}


def _panel_of(exc: RobolabError, default: str) -> str:
    name = getattr(exc, "field", None) or ""
    row = INPUTS.get(name)
    return row.panel if row is not None else _CORE_PANEL.get(name, default)


def _numeric_message(stage: str, exc: BaseException) -> str:
    # Admissible but extreme inputs (R = 1e-235) can overflow inside the math; the student
    # gets a plain message and the log a line to report, never a traceback.
    _log.warning("robolab: %s failed numerically: %s: %s", stage, type(exc).__name__, exc)
    return (
        f"cannot compute the {stage} with these values ({type(exc).__name__}: {exc}); "
        "try values closer to a real motor"
    )


def inputs_from_preset(preset: int | str = 0) -> dict[str, Any]:
    """Panel values of a preset, by index or key/name: motor constants and its suggested spec."""
    p = PRESETS[preset] if isinstance(preset, int) else preset_by_name(preset)
    out: dict[str, Any] = {name: fmt(getattr(p.motor, name)) for name in MOTOR_FIELDS}
    out["overshoot_pct"] = round(100.0 * p.overshoot, 3)
    out["settling_time"] = fmt(p.settling_time)
    return out


SINGLE_KEYS: tuple[str, ...] = tuple(
    row.name for row in INPUTS.values() if row.panel not in ("arm", "target", "robot")
)
"""Inputs the single-joint studio computes from (what :func:`compute_single` depends on;
the plot choices too, since a lean frame leaves out the charts not shown)."""

DEFAULTS: dict[str, Any] = {
    **{k: INPUTS[k].default for k in SINGLE_KEYS},
    "preset": PRESETS[0].key,
    **inputs_from_preset(0),
}
"""Initial panel values of a new session (the first preset, PD from specs)."""


@dataclass(frozen=True)
class Frame:
    """Everything one recomputation produced, ready to push to a session's panes."""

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
    pd_terms: plots.PlotData | None = None
    """The PD step response split into its two terms (Figure 176.8), for PD designs."""
    link_angle: tuple[np.ndarray, np.ndarray] | None = None
    """(t [s], link angle [rad]) that the 3D arm plays."""
    stable: bool = False
    """Whether the analysed loop is stable (time plots are only replaced when it is)."""
    setpoint: float = math.nan
    """Commanded link angle r * step [rad] (the green line in 3D)."""
    arm: ArmFrame | None = None
    """The multi-joint part (:func:`robolab.app.arm_preview.compute_arm`): plan, preview,
    readouts; None for a single-joint robot."""

    @property
    def ok(self) -> bool:
        """True when the frame carries a full analysis and no input error."""
        return self.analysis is not None and not self.errors


def _manual_gains(inputs: Mapping[str, Any], controller: str) -> Gains:
    kp = check("Kp", inputs.get("Kp"))
    kd = check("Kd", inputs.get("Kd")) if controller in ("PD", "PID") else 0.0
    ki = check("Ki", inputs.get("Ki")) if controller == "PID" else 0.0
    return Gains(kp, kd, ki, controller=controller)


def _design(inputs: Mapping[str, Any], motor: Motor, spec: Spec, controller: str) -> Gains:
    if controller == "PID":
        ratio = check("d_ratio", inputs.get("d_ratio"))
        return design(motor, spec, "PID", extra_pole=ratio * spec.sigma)
    if controller == "P":
        match: Literal["wn", "zeta"] = "zeta" if str(inputs.get("p_match")) == P_MATCH[1] else "wn"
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
    ``inputs["robot"]`` -- ``Frame.arm`` holds :func:`~robolab.app.arm_preview.compute_arm` of
    the same inputs (its errors stay in ``Frame.arm.errors``). An unknown robot name is a
    message in ``Frame.errors["robot"]``.
    """
    from .arm_plan import is_arm, robot_by_name
    from .arm_preview import compute_arm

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


def _readouts(
    motor: Motor | None, spec: Spec | None, errors: dict[str, str]
) -> tuple[Motor | None, Spec | None, str, str]:
    motor_md = spec_md = ""
    try:
        motor_md = fm.motor_md(motor) if motor is not None else ""
    except RobolabError as exc:
        errors.setdefault(_panel_of(exc, "motor"), str(exc))
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("motor", _numeric_message("motor readouts", exc))
        motor = None
    try:
        spec_md = fm.spec_md(spec) if spec is not None else ""
    except RobolabError as exc:
        errors.setdefault(_panel_of(exc, "specs"), str(exc))
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("specs", _numeric_message("spec readouts", exc))
        spec = None
    return motor, spec, motor_md, spec_md


def compute_single(inputs: Mapping[str, Any], *, lean: bool = False) -> Frame:
    """The single-joint part of :func:`compute`: design and analysis of the Motor panel.

    ``lean`` (the studio's own frames) leaves out the plot data of charts the inputs do not
    show: the voltage and disturbance charts without ``voltage_plots``, the PD terms without
    ``pd_terms`` (their warnings and the analysis are the same)."""
    errors: dict[str, str] = {}

    def fail(exc: RobolabError, default: str) -> None:
        errors.setdefault(_panel_of(exc, default), str(exc))

    motor: Motor | None = None
    spec: Spec | None = None
    gains: Gains | None = None
    try:
        # Any: the parsed text may still be a string; Motor's own checks reject it by name.
        constants: dict[str, Any] = {name: parse_number(inputs.get(name)) for name in MOTOR_FIELDS}
        motor = Motor(**constants)
    except RobolabError as exc:
        fail(exc, "motor")
    try:
        pct = check("overshoot_pct", inputs.get("overshoot_pct"))
        spec = Spec(
            overshoot=pct / 100.0, settling_time=check("settling_time", inputs.get("settling_time"))
        )
    except RobolabError as exc:
        fail(exc, "specs")
    v_max = step = math.nan
    try:
        v_max = check("V_max", inputs.get("V_max"))
        step = check("step", inputs.get("step"))
    except RobolabError as exc:
        fail(exc, "simulation")

    mode = str(inputs.get("gain_mode", GAIN_MODES[0]))
    full = bool(inputs.get("full", True))
    motor, spec, motor_md, spec_md = _readouts(motor, spec, errors)
    gain_text: dict[str, str] = {}
    controller = ""
    try:
        controller = check("controller", inputs.get("controller", "PD"))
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
        gains_md = fm.gains_md(gains, mode == GAIN_MODES[0]) if gains is not None else ""
    except _NUMERIC_FAILURES as exc:
        errors.setdefault("controller", _numeric_message("controller readouts", exc))
        gains = None

    # The frame without analysis. It holds ``errors`` itself (not a copy), so the messages the
    # stages below add are in it and in every frame replace() derives from it.
    base = Frame(
        motor=motor,
        spec=spec,
        gains=gains,
        errors=errors,
        motor_md=motor_md,
        spec_md=spec_md,
        gains_md=gains_md,
        gain_text=gain_text,
    )
    if motor is None or gains is None or (mode == GAIN_MODES[0] and spec is None):
        return base

    try:
        a = analyze(motor, gains, full=full)
    except RobolabError as exc:
        errors["result"] = f"analysis failed: {exc}"
        return base
    except _NUMERIC_FAILURES as exc:
        errors["result"] = _numeric_message("analysis", exc)
        return base

    warnings = _warnings(motor, gains, a, full)
    saturated: plots.Saturated | None = None
    if a.stable and math.isfinite(step) and math.isfinite(v_max):
        warnings += _voltage_warnings(a, step, v_max)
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
        result_md = fm.result_md(spec, a, warnings)
        if spec is None and errors.get("specs"):
            result_md = "Specs invalid: the result is shown without spec marks.\n\n" + result_md
        locus = plots.locus_figure(a, spec)
        step_pd = voltage_pd = dist_pd = terms_pd = None
        link = None
        show_voltage = not lean or bool(inputs.get("voltage_plots"))
        if a.stable:
            step_pd = plots.step_plot(a, spec, saturated)
            # An invalid V_max (or step) is reported in its panel; keep the last voltage plot.
            if math.isfinite(v_max) and math.isfinite(step) and show_voltage:
                voltage_pd = plots.voltage_plot(a, step, v_max, saturated)
            if show_voltage:
                dist_pd = plots.disturbance_plot(a)
            if gains.controller == "PD" and (not lean or bool(inputs.get("pd_terms"))):
                plant = motor.plant()
                terms_pd = plots.pd_terms_plot(a, plant.K_m, plant.T_m)
            s = step if math.isfinite(step) else 1.0
            theta = saturated.theta if saturated is not None else np.asarray(a.y, dtype=float)
            tt = saturated.t if saturated is not None else np.asarray(a.t, dtype=float)
            # Angles are motor-shaft angles; the link turns r times as far (176.1).
            link = (np.asarray(tt, dtype=float), motor.r * s * np.asarray(theta, dtype=float))
    except _NUMERIC_FAILURES as exc:
        errors["result"] = _numeric_message("plots", exc)
        return base
    return replace(
        base,
        analysis=a,
        result_md=result_md,
        locus=locus,
        step=step_pd,
        voltage=voltage_pd,
        disturbance=dist_pd,
        pd_terms=terms_pd,
        link_angle=link,
        stable=a.stable,
        setpoint=motor.r * step if math.isfinite(step) else math.nan,
    )


def _warnings(motor: Motor, gains: Gains, a: Analysis, full: bool) -> list[str]:
    warnings: list[str] = []
    if not gains.feasible and gains.reason:
        warnings.append(f"infeasible design: {gains.reason}")
    warnings += list(gains.warnings)
    warnings += [w for w in a.warnings if w not in warnings]
    if not a.stable:
        unstable = [p for p in a.poles if p.real >= 0]
        where = ", ".join(fm.pole(p) for p in unstable[:3])
        warnings.insert(
            0,
            f"unstable loop: closed-loop pole(s) at {where} 1/s; the time plots keep the last "
            "stable design",
        )
    if not full and not motor.reduced_model_valid:
        warnings.append("the reduced model is not valid for this motor (3x rule fails)")
    return warnings


def _voltage_warnings(a: Analysis, step: float, v_max: float) -> list[str]:
    out: list[str] = []
    peak_v = step * a.voltage.peak
    if peak_v > v_max:
        out.append(
            f"the command needs up to {peak_v:.4g} V for a {step:g} rad step, beyond the "
            f"amplifier limit V_max = {v_max:g} V"
        )
    if a.voltage.impulse != 0.0:
        out.append(
            f"the derivative term puts an impulse of {step * a.voltage.impulse:.4g} V s into "
            "e_m at t = 0 (not drawn); no amplifier delivers it (simulate saturation to see "
            "what a real one does)"
        )
    return out
