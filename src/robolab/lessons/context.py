"""The names a lesson check can read, built from what the studio computed.

Every value is a plain float, int, bool or str under a dotted key ("spec.zeta",
"result.overshoot"), so a check (see :mod:`robolab.lessons.checks`) reads numbers only.
A value that does not exist right now (no valid design yet) is ``None``: a check that
needs it simply does not pass yet.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..core.analysis import Analysis
from ..core.design import Gains
from ..core.motor import Motor
from ..core.specs import Spec

__all__ = ["ARM_NAMES", "NAMES", "namespace"]

_MOTOR = (
    "J_m",
    "J_l",
    "r",
    "B",
    "R",
    "L",
    "K_t",
    "K_b",
    "J",
    "T_m",
    "K_m",
    "dominant_pole_ratio",
    "reduced_model_valid",
)
_SPEC = ("overshoot", "settling_time", "zeta", "wn", "sigma", "wd", "true_settling_time")
_GAINS = ("Kp", "Kd", "Ki", "feasible", "extra_pole", "zeta_reached")
_RESULT = (
    "overshoot",
    "peak_time",
    "settling_time",
    "rise_time",
    "steady_state_error",
    "final_value",
)
_INPUTS = ("controller", "gain_mode", "full", "saturation", "preset")
ARM_NAMES: tuple[str, ...] = (
    "robot",
    "controller",
    "structure",
    "ct_mode",
    "inverse",
    "position_error",
    "path",
    "target_mode",
    "payload_error",
    "inertia_error",
    "gear_ratio",
    "Kp",
    "Kd",
    "max_error",
    "final_error",
    "rms_error",
    "max_ee_error",
    "final_ee_error",
    "diverged",
    "saturated",
    "min_manipulability",
    "near_singular",
    "inertia_ratio",
    "n_warnings",
    "ok",
)
"""Names of the multi-joint studio's preview run, read as ``arm.<name>`` (see
:func:`robolab.app.arm_model.compute_arm`): strings for the choices (controller
"independent_joint" | "computed_torque" | "cartesian", ct_mode "inverse_dynamics" |
"feedforward", inverse "sr" | "dls" | "pinv" | "inverse", position_error "p_d - p" |
"theta_d - theta", path "quintic" | "line" | "step"), percentages for the model errors, the
preview's tracking errors [rad, or m and rad under Cartesian control] and end-effector errors
[m], and booleans."""

NAMES: frozenset[str] = frozenset(
    [f"motor.{n}" for n in _MOTOR]
    + [f"spec.{n}" for n in _SPEC]
    + [f"gains.{n}" for n in _GAINS]
    + ["gains.n_warnings", "gains.zeros_complex", "gains.min_zero_ratio"]
    + [f"result.{n}" for n in _RESULT]
    + [
        "result.stable",
        "result.max_pole_real",
        "result.voltage_peak",
        "result.voltage_impulse",
        "result.disturbance_error",
        "result.n_warnings",
    ]
    + list(_INPUTS)
    + [f"arm.{n}" for n in ARM_NAMES]
)
"""Every dotted name a check may use."""


def _num(x: Any) -> Any:
    if isinstance(x, complex):
        return None
    return x


def namespace(
    inputs: Mapping[str, Any] | None = None,
    motor: Motor | None = None,
    spec: Spec | None = None,
    gains: Gains | None = None,
    analysis: Analysis | None = None,
    arm: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Dotted name -> value for :data:`NAMES`; missing values are None.

    ``arm`` holds the multi-joint studio's values by :data:`ARM_NAMES` (``ArmFrame.names``).
    """
    ns: dict[str, Any] = dict.fromkeys(NAMES)
    if arm is not None:
        for n in ARM_NAMES:
            v = arm.get(n)
            if isinstance(v, float) and not math.isfinite(v):
                v = None
            ns[f"arm.{n}"] = v if v is None or isinstance(v, (bool, int, float, str)) else None
    for key in _INPUTS:
        if inputs is not None and key in inputs:
            v = inputs[key]
            ns[key] = v if isinstance(v, (bool, int, float)) else str(v)
    if motor is not None:
        for n in _MOTOR:
            ns[f"motor.{n}"] = _num(getattr(motor, n))
    if spec is not None:
        for n in _SPEC:
            ns[f"spec.{n}"] = getattr(spec, n)
    if gains is not None:
        for n in _GAINS:
            ns[f"gains.{n}"] = getattr(gains, n)
        ns["gains.n_warnings"] = len(gains.warnings)
        zs = gains.zeros
        ns["gains.zeros_complex"] = any(abs(z.imag) > 0 for z in zs)
        if zs and spec is not None:
            ns["gains.min_zero_ratio"] = min(-z.real for z in zs) / spec.sigma
        if ns.get("controller") is None:
            ns["controller"] = gains.controller
    if analysis is not None:
        m = analysis.metrics
        for n in _RESULT:
            v = getattr(m, n)
            ns[f"result.{n}"] = v if math.isfinite(v) else None
        ns["result.stable"] = analysis.stable
        ns["result.max_pole_real"] = max(p.real for p in analysis.poles)
        ns["result.voltage_peak"] = analysis.voltage.peak
        ns["result.voltage_impulse"] = analysis.voltage.impulse
        ns["result.disturbance_error"] = analysis.disturbance.steady_state_error
        ns["result.n_warnings"] = len(analysis.warnings)
    return ns
