"""Every readout the studio writes, in one place: numbers and messages to Markdown/HTML.

Pure functions of robolab's results (no viser). Each names the chapter equation it shows.
The readouts of a motor, a spec and gains are memoised (frozen, hashable inputs): a drag of
one slider rewrites only the readout it changes.
Everything a student typed, a robot file named or a simulation reported is escaped here
(:func:`esc`): viser's Markdown renders raw HTML.
"""

from __future__ import annotations

import functools
import html
import math
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from ..arm import Drive, Robot
    from ..core.analysis import Analysis
    from ..core.design import Gains
    from ..core.motor import Motor
    from ..core.specs import Spec

__all__ = [
    "STATUS_ID",
    "arm_result_md",
    "controller_md",
    "esc",
    "fmt",
    "gains_md",
    "inertia_live_md",
    "inertia_table_md",
    "live_md",
    "mark",
    "message_md",
    "motor_md",
    "pole",
    "result_md",
    "spec_md",
    "speed_text",
    "status_html",
]

STATUS_ID = "robolab-status"
"""DOM id of the readiness element: ``data-state`` ("starting" | "ready" | "error" |
"closed"), ``data-frame`` (frames pushed so far) and ``data-robot`` ("1" once the 3D robot
is drawn). Screenshot tools and browser tests wait on it."""


@functools.cache
def tex(source: str) -> str:
    """Inline MathML of the LaTeX ``source`` (the lesson pane's typesetting,
    :func:`robolab.lessons.mathml.tex_to_mathml`); the readouts' formulas are fixed strings,
    so each is converted once."""
    from ..lessons.mathml import tex_to_mathml

    return tex_to_mathml(source)


# The readouts' formulas (fixed: LaTeX cannot sit inside an f-string's braces in 3.11).
_ZETA_D = r"\zeta_d"
_OMEGA_ND = r"\omega_{nd}"
_SIGMA = r"\zeta_d \omega_{nd} = 4 / t_s"
_OMEGA_D = r"\omega_d"
_ZETA = r"\zeta"
_KP_CT = r"K_P = \omega_{nd}^2"
_KD_CT = r"K_D = 2 \zeta_d \omega_{nd}"
_DII = r"D_{ii}(\theta) + N^2 J_m"


def esc(text: str) -> str:
    """``text`` safe inside Markdown that renders raw HTML."""
    return html.escape(text, quote=False)


def fmt(x: float, digits: int = 6) -> str:
    """Number as the studio writes it into a text box: ``digits`` significant digits."""
    return f"{x:.{digits}g}"


def message_md(msg: str) -> str:
    """A panel's warning line ("⚠ ..."), escaped; empty for no message."""
    return f"⚠ {esc(msg)}" if msg else ""


def pole(p: complex) -> str:
    """A pole or zero as a readout writes it (``-3 ± 2.5j``)."""
    if math.isinf(p.real):
        return "none (L = 0)"
    if abs(p.imag) < 1e-12 * max(1.0, abs(p.real)):
        return f"{p.real:.5g}"
    return f"{p.real:.5g} ± {abs(p.imag):.5g}j"


# -- single joint ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=256)
def motor_md(m: Motor) -> str:
    """Motor readouts: J (176.1), T_m (176.5), K_m (176.6), poles, the 3x rule."""
    ratio = m.dominant_pole_ratio
    lines = [
        "| | |",
        "|---|---|",
        f"| {tex('J = J_m + r^2 J_l')} (176.1) | {m.J:.5g} kg m² |",
        f"| {tex(r'T_m = J R / (R B + K_t K_b)')} (176.5) | {m.T_m:.5g} s |",
        f"| {tex(r'K_m = K_t / (R B + K_t K_b)')} (176.6) | {m.K_m:.5g} rad/(V s) |",
        f"| mechanical pole | {pole(m.mechanical_pole)} 1/s |",
        f"| electrical pole | {pole(m.electrical_pole)} 1/s |",
        f"| dominant-pole ratio | {'∞' if math.isinf(ratio) else f'{ratio:.4g}'} |",
    ]
    md = "\n".join(lines)
    if not m.reduced_model_valid:
        md += (
            f"\n\n⚠ **3x rule fails**: the electrical pole is only {ratio:.3g}x as far left as "
            f"the mechanical one, so the reduced model {tex(r'K_m / (s (T_m s + 1))')} "
            "misleads; tick *full model (with L)*."
        )
    return md


@functools.lru_cache(maxsize=256)
def spec_md(s: Spec) -> str:
    """Spec readouts: zeta_d, w_nd (corrected 176.15-176.16), sigma (176.14), w_d (176.41)."""
    return "\n".join(
        [
            "| | |",
            "|---|---|",
            f"| {tex(_ZETA_D)} (176.15, corrected) | {s.zeta:.5g} |",
            f"| {tex(_OMEGA_ND)} (176.16, corrected) | {s.wn:.5g} rad/s |",
            f"| {tex(_SIGMA)} (176.14) | {s.sigma:.5g} 1/s |",
            f"| {tex(_OMEGA_D)} (176.41) | {s.wd:.5g} rad/s |",
            f"| target's true 2 % settling | {s.true_settling_time:.4g} s |",
        ]
    )


@functools.lru_cache(maxsize=256)
def gains_md(g: Gains, designed: bool) -> str:
    """Controller readouts: gains, zeros of K(s), the PID's extra pole, zeta reached."""
    rows = ["| | |", "|---|---|", f"| {tex('K_p')} | {g.Kp:.6g} V/rad |"]
    if g.controller in ("PD", "PID"):
        rows.append(f"| {tex('K_D')} | {g.Kd:.6g} V s/rad |")
    if g.controller == "PID":
        rows.append(f"| {tex('K_I')} | {g.Ki:.6g} V/(rad s) |")
    zs = g.zeros
    if zs:
        rows.append(f"| zeros of {tex('K(s)')} | {', '.join(pole(z) for z in zs)} |")
    if g.extra_pole is not None:
        rows.append(f"| extra pole d | {g.extra_pole:.5g} 1/s |")
    if g.zeta_reached is not None:
        rows.append(f"| {tex(_ZETA)} reached (176.23) | {g.zeta_reached:.4g} |")
    head = "Gains by pole placement:" if designed else "Gains set by hand:"
    return head + "\n\n" + "\n".join(rows)


def mark(ok: bool | None) -> str:
    """Met / not met as a glyph *and* words (never by colour alone)."""
    if ok is None:
        return "–"
    # Plain glyphs in colour: emoji fonts are often missing (headless Chromium has none).
    if ok:
        return '<span style="color:#2ca02c">✓ met</span>'
    return '<span style="color:#d62728">✗ not met</span>'


def result_md(spec: Spec | None, a: Analysis, warnings: Sequence[str]) -> str:
    """Spec against actual (overshoot, 2 % settling) with marks, then every warning."""
    m = a.metrics
    os_ok: bool | None = None
    ts_ok: bool | None = None
    os_txt = "–"
    ts_txt = "–"
    if a.stable and math.isfinite(m.overshoot):
        os_txt = f"{100 * m.overshoot:.3g} %"
        if spec is not None:
            os_ok = m.overshoot <= spec.overshoot * (1 + 1e-9)
    if a.stable and math.isfinite(m.settling_time):
        ts_txt = f"{m.settling_time:.4g} s"
        if spec is not None:
            ts_ok = m.settling_time <= spec.settling_time * (1 + 1e-9)
    if not a.stable:
        os_ok = ts_ok = False
    sp_os = f"{100 * spec.overshoot:.3g} %" if spec else "–"
    sp_ts = f"{spec.settling_time:.4g} s" if spec else "–"
    lines = [
        "| | spec | actual | |",
        "|---|---|---|---|",
        f"| overshoot | ≤ {sp_os} | {os_txt} | {mark(os_ok)} |",
        f"| 2 % settling | ≤ {sp_ts} | {ts_txt} | {mark(ts_ok)} |",
    ]
    if a.stable and math.isfinite(m.peak_time):
        lines.append(f"| peak time | | {m.peak_time:.4g} s | |")
    if a.stable and math.isfinite(m.steady_state_error):
        lines.append(f"| steady-state error | | {m.steady_state_error:.3g} | |")
    md = "\n".join(lines)
    if warnings:
        md += "\n\n" + "\n".join(f"- ⚠ {esc(w)}" for w in warnings)
    return md


def speed_text(rate: float) -> str:
    """How fast an animation plays relative to real time."""
    if abs(rate - 1.0) < 0.05:
        return "real time"
    if rate < 1.0:
        return f"1/{1.0 / rate:.3g} speed (slowed down)"
    return f"{rate:.3g}x speed"


def status_html(state: str, frames: int, robot: bool, message: str = "") -> str:
    """The readiness element (see :data:`STATUS_ID`) plus a one-line human summary."""
    dot = {"ready": "#2ca02c", "error": "#d62728"}.get(state, "#999")
    text = {
        "starting": "computing…",
        "ready": "ready",
        "error": "input needs attention",
        "closed": "closed",
    }.get(state, state)
    extra = f" · {html.escape(message)}" if message else ""
    return (
        f'<div id="{STATUS_ID}" data-state="{state}" data-frame="{frames}" '
        f'data-robot="{1 if robot else 0}" style="font-size:0.8rem;padding:2px 4px;">'
        f'<span style="color:{dot};">●</span> {text} · frame {frames}{extra}</div>'
    )


# -- arm ---------------------------------------------------------------------------------------


def controller_md(kind: str, robot: Robot, law: Any, info: dict[str, Any], spec: Spec) -> str:
    """The arm law with its gains: 176.4, 176.49-176.51 or 176.52-176.53."""
    from ..inputs import ARM_CHOICES

    lines: list[str] = []
    if kind == "independent_joint":
        lines.append(
            f"**Independent joint {info['structure']}** (176.4): each joint designed as the "
            "single-joint plant of the Design tab with J_l = D_ii(θ) at the start, "
            "e_m = N K(s) (θ_d − θ); coupling acts as a disturbance."
        )
        lines += [
            "",
            "| joint | K_p [V/rad] | K_D [V s/rad] | K_I [V/(rad s)] |",
            "|---|---|---|---|",
        ]
        for name, g in zip(robot.joint_names, law.gains, strict=True):
            lines.append(f"| {esc(name)} | {g.Kp:.4g} | {g.Kd:.4g} | {g.Ki:.4g} |")
        lines.append("")
        lines.append("<small>Gains act on the motor angle θ_m = N θ (176.1).</small>")
        return "\n".join(lines)
    kp, kd = spec.wn**2, 2.0 * spec.zeta * spec.wn
    if kind == "computed_torque":
        if info["ct_mode"] == "inverse_dynamics":
            lines.append(
                "**Computed torque, inverse dynamics** (176.50): τ = D(θ) v + C + G + F with "
                "v = θ_d'' + K_D ė + K_P e, so ë + K_D ė + K_P e = 0 (176.51) if the model is "
                "exact."
            )
        else:
            lines.append(
                "**Computed torque, feedforward** (176.49 on the desired path): "
                "τ = D(θ_d) θ_d'' + C(θ_d, θ_d') + G(θ_d) + F(θ_d') + D̄ (K_P e + K_D ė)."
            )
    else:
        inv = dict(ARM_CHOICES["cart_inverse"])[info["inverse"]]
        pe = dict(ARM_CHOICES["position_error"])[info["position_error"]]
        lines.append(
            "**Cartesian control** (176.52-176.53): θ'' = J# [ẍ_d + K_D ė + K_P e − J̇ θ̇], "
            f"τ = D θ'' + C + G + F, with {esc(pe)} and e_o = ½(n×n_d + s×s_d + a×a_d); "
            f"J# = {esc(inv)}."
        )
        if info["position_error"] == "theta_d - theta":
            lines.append(
                "\n⚠ The printed e_p = θ_d − θ subtracts joint angles from a position: the "
                "arm does not converge to the goal (errata)."
            )
    lines += [
        "",
        "| | |",
        "|---|---|",
        f"| {tex(_KP_CT)} | {kp:.5g} 1/s² |",
        f"| {tex(_KD_CT)} | {kd:.5g} 1/s |",
        f"| model error: payload / all links | {info['payload_error']:+.3g} % / "
        f"{info['inertia_error']:+.3g} % |",
    ]
    return "\n".join(lines)


def inertia_table_md(
    robot: Robot,
    drives: Sequence[Drive],
    at_start: np.ndarray,
    at_goal: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
) -> str:
    """Effective joint inertia D_ii(theta) + N^2 J_m at home and target, its range over the
    configurations and the rotor's share (176.1 at each joint)."""
    rows = [
        f"Effective joint inertia {tex(_DII)} (176.1 at the joint) [kg m²]:",
        "",
        "| joint | home | target | range over θ | max/min | rotor N² J_m |",
        "|---|---|---|---|---|---|",
    ]
    for j, name in enumerate(robot.joint_names):
        rot = drives[j].reflected_inertia
        ratio = hi[j] / lo[j] if lo[j] > 0 else math.inf
        rows.append(
            f"| {esc(name)} | {at_start[j]:.4g} | {at_goal[j]:.4g} | {lo[j]:.4g} … {hi[j]:.4g} | "
            f"{ratio:.3g} | {100 * rot / hi[j]:.3g} % |"
        )
    worst = float(np.max(hi / np.maximum(lo, 1e-300)))
    rows.append("")
    rows.append(
        f"<small>The independent-joint design treats each D_ii as constant; the largest "
        f"variation here is {worst:.3g}x. A high gear ratio N hides it behind the rotor's "
        "N² J_m; a low one lets the coupling act as a large disturbance.</small>"
    )
    return "\n".join(rows)


def arm_result_md(
    kind: str,
    robot: Robot,
    move_time: float,
    settle_time: float,
    names: dict[str, Any],
    failure: str,
    warnings: Sequence[str],
) -> str:
    """The preview's tracking errors, manipulability, divergence and warnings."""
    unit = "m or rad" if kind == "cartesian" else "rad"
    lines = [
        f"Preview: Reset then Play runs this move from home ({move_time:g} s + "
        f"{settle_time:g} s hold).",
        "",
        "| | |",
        "|---|---|",
        f"| largest tracking error | {names['max_error']:.3g} {unit} |",
        f"| final tracking error | {names['final_error']:.3g} {unit} |",
        f"| end-effector error (largest / final) | {names['max_ee_error']:.3g} m / "
        f"{names['final_ee_error']:.3g} m |",
        f"| smallest manipulability on the way | {names['min_manipulability']:.3g} |",
    ]
    if failure:
        lines.append(f"\n⚠ **{esc(failure)}**")
    if names["near_singular"]:
        lines.append(
            "\n⚠ **Near a singularity**: the manipulability falls below "
            f"{robot.info.singularity_warning:g} on this move; the Jacobian is losing "
            "rank (use the SR inverse or damped least squares)."
        )
    if warnings:
        lines.append("")
        lines += [f"- ⚠ {esc(w)}" for w in warnings[:8]]
        if len(warnings) > 8:
            lines.append(f"- … and {len(warnings) - 8} more")
    return "\n".join(lines)


_SERIES_LABEL = re.compile(r"(.+) \[([^\]]+)\]")
"""A chart series label: "name [unit]"."""


def live_md(
    t: float,
    error: np.ndarray | None,
    w: float | None,
    near: bool,
    threshold: float,
    warnings: Sequence[str],
    labels: Sequence[str] = (),
    scale: float = 1.0,
) -> str:
    """The live arm readout: time, largest error, manipulability, singularity, run events.

    ``labels`` are the tracking-error chart's series labels ("shoulder [mrad]"), one per
    component of ``error``, and ``scale`` the factor from ``error``'s units (rad, m) to
    theirs: the largest component is then shown in the chart's unit with its name, so the
    number matches the curve beside it. Without them it is shown as it is (no unit)."""
    err = "–"
    if error is not None and error.size and np.all(np.isfinite(error)):
        mag = np.abs(np.asarray(error, dtype=float)).ravel()
        i = int(mag.argmax())
        m = _SERIES_LABEL.fullmatch(labels[i]) if len(labels) == mag.size else None
        if m is not None:
            err = f"{float(mag[i]) * scale:.3g} {esc(m.group(2))} ({esc(m.group(1))})"
        else:
            err = f"{float(mag[i]):.3g}"
    w_txt = f"{w:.3g}" if w is not None and math.isfinite(w) else "–"
    lines = [f"t = {t:.2f} s · largest |e| = {err} · manipulability w = {w_txt}"]
    if near:
        lines.append(
            f"\n⚠ **singularity ahead**: w = {w_txt} < {threshold:g}, the Jacobian is losing rank"
        )
    elif w is not None and math.isfinite(w) and w < 2 * threshold:
        lines.append(f"\n⚠ approaching a singularity (w = {w_txt}, warning level {threshold:g})")
    for msg in warnings:
        lines.append(f"\n<small>⚠ {esc(msg)}</small>")
    return "\n".join(lines)


def inertia_live_md(joint_names: Sequence[str], t: float, inertia: np.ndarray) -> str:
    """The effective inertia at the arm's current configuration."""
    cells = ", ".join(f"{esc(n)} {v:.4g}" for n, v in zip(joint_names, inertia, strict=True))
    return f"<small>Now, at t = {t:.2f} s: {cells} kg m²</small>"
