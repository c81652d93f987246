"""The studio's widgets: Motor, Specs, Controller, Simulation, Result panels and the plots.

:func:`build_panels` lays out one student's GUI on a ``GuiApi`` (``client.gui``) and
returns the handles; it attaches no callbacks (the :class:`~robolab.app.session.Session`
does). Values that span decades are a :class:`LogField`: a text box holding the exact
value (scientific notation welcome) with a log10 slider beside it.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import viser

from . import plots
from .model import CONTROLLERS, DEFAULTS, GAIN_MODES, P_MATCH, fmt, parse_number
from .presets import PRESETS, preset_by_name

__all__ = ["STATUS_ID", "Echo", "LogField", "Panels", "build_panels", "status_html"]

STATUS_ID = "robolab-status"
"""DOM id of the readiness element: ``data-state`` ("starting" | "ready" | "error" |
"closed"), ``data-frame`` (frames pushed so far) and ``data-robot`` ("1" once the 3D robot
is drawn). Screenshot tools and browser tests wait on it."""


class Echo:
    """Marks assignments the studio itself makes to widgets, so their callbacks skip them.

    viser runs a widget's callbacks synchronously on the thread that assigns
    ``handle.value``; a thread-local flag set around such assignments tells those nested
    callbacks "this is us, not the student" (browser events arrive on other threads).
    """

    def __init__(self) -> None:
        self._local = threading.local()

    @property
    def active(self) -> bool:
        """True inside :meth:`suppressed` on the current thread."""
        return getattr(self._local, "depth", 0) > 0

    @contextlib.contextmanager
    def suppressed(self) -> Iterator[None]:
        """Context in which widget callbacks on this thread see :attr:`active`."""
        self._local.depth = getattr(self._local, "depth", 0) + 1
        try:
            yield
        finally:
            self._local.depth -= 1


class LogField:
    """A text box with the exact value and a log10 slider beside it, kept in step.

    The text is the value the studio uses; the slider sets it to ``10**position`` (four
    significant digits) and follows typed values. Zero or negative text leaves the
    slider at its left end (a slider cannot show them; the text can, and the panel
    explains why the value is refused).
    """

    def __init__(
        self,
        gui: viser.GuiApi,
        key: str,
        label: str,
        unit: str,
        initial: str,
        exp_range: tuple[int, int],
        *,
        hint: str = "",
        echo: Echo,
    ) -> None:
        lo, hi = exp_range
        self.key = key
        """Input name in the session's values."""
        self.lo = float(lo)
        """Slider's lowest exponent."""
        self.hi = float(hi)
        """Slider's highest exponent."""
        self._echo = echo
        unit_txt = f" [{unit}]" if unit else ""
        self.text = gui.add_text(f"{label}{unit_txt}", initial, hint=hint or None)
        """Text box with the exact value."""
        mid = (lo + hi) // 2
        marks = tuple((float(e), f"1e{e}") for e in (lo, mid, hi))
        self.slider = gui.add_slider(
            f"log₁₀ {label}",
            self.lo,
            self.hi,
            0.01,
            self._position(initial),
            marks=marks,
            hint=f"Drag to scale {label} by decades; the box above holds the exact value.",
        )
        """log10 slider."""

    def _position(self, text: object) -> float:
        x = parse_number(text)
        if isinstance(x, float) and math.isfinite(x) and x > 0:
            return float(min(max(math.log10(x), self.lo), self.hi))
        return self.lo

    @property
    def value(self) -> str:
        """The exact value (text)."""
        return self.text.value

    def set(self, text: str) -> None:
        """Show ``text`` in the box and move the slider to it, without echo callbacks."""
        with self._echo.suppressed():
            self.text.value = text
            self.slider.value = self._position(text)

    def text_from_slider(self) -> str:
        """Copy the slider's position into the text box; return the new text."""
        pos = float(self.slider.value)
        # The slider's own number box accepts typed exponents; keep them on the track
        # (10**400 would overflow), and let a NaN through as "nan" for the panel message.
        text = "nan" if math.isnan(pos) else fmt(10.0 ** min(max(pos, self.lo), self.hi), 4)
        with self._echo.suppressed():
            self.text.value = text
        return text

    def slider_from_text(self) -> str:
        """Move the slider to the typed value; return the text."""
        text = self.text.value
        pos = self._position(text)
        with self._echo.suppressed():
            self.slider.value = pos
        return text

    @property
    def visible(self) -> bool:
        """Whether the field is shown."""
        return self.text.visible

    @visible.setter
    def visible(self, v: bool) -> None:
        self.text.visible = v
        self.slider.visible = v

    @property
    def disabled(self) -> bool:
        """Whether the field is read-only."""
        return self.text.disabled

    @disabled.setter
    def disabled(self, v: bool) -> None:
        self.text.disabled = v
        self.slider.disabled = v


def status_html(state: str, frames: int, robot: bool, message: str = "") -> str:
    """The readiness element (see :data:`STATUS_ID`) plus a one-line human summary."""
    import html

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


_MOTOR_HINTS = {
    "J_m": "Rotor inertia of the motor.",
    "J_l": "Link (load) inertia about the joint; referred to the motor as r² J_l (176.1).",
    "r": "Gear ratio r = link speed / motor speed (≤ 1); a 10:1 reduction is r = 0.1.",
    "B": "Viscous damping referred to the motor shaft.",
    "R": "Armature resistance.",
    "L": "Armature inductance; it adds the fast electrical pole.",
    "K_t": "Torque constant (torque per ampere).",
    "K_b": "Back-EMF constant (volts per rad/s); equals K_t in SI units.",
}
_MOTOR_UNITS = {
    "J_m": "kg m²",
    "J_l": "kg m²",
    "r": "",
    "B": "N m s/rad",
    "R": "Ω",
    "L": "H",
    "K_t": "N m/A",
    "K_b": "V s/rad",
}
_MOTOR_EXPS = {
    "J_m": (-8, 0),
    "J_l": (-8, 0),
    "r": (-3, 0),
    "B": (-9, -1),
    "R": (-2, 3),
    "L": (-7, -1),
    "K_t": (-4, 1),
    "K_b": (-4, 1),
}


@dataclass
class Panels:
    """Handles of one student's studio."""

    status: viser.GuiHtmlHandle
    """Readiness line (see :data:`STATUS_ID`)."""
    messages: dict[str, viser.GuiMarkdownHandle]
    """Per panel ("robot", "arm", "target", "motor", "specs", "controller", "simulation",
    "result"): error text."""
    fields: dict[str, LogField]
    """LogFields by input name (motor constants, settling_time, Kp, Kd, Ki, V_max, step)."""
    inputs: dict[str, Any]
    """Other inputs by name: preset, full, overshoot_pct, controller, gain_mode, d_ratio,
    p_match, saturation, anti_windup."""
    motor_readout: viser.GuiMarkdownHandle
    """J, T_m, K_m, poles, dominant-pole ratio."""
    preset_note: viser.GuiMarkdownHandle
    """Where the preset's numbers come from."""
    spec_readout: viser.GuiMarkdownHandle
    """zeta_d, w_nd, ..."""
    gains_readout: viser.GuiMarkdownHandle
    """Gains, zeros, target poles."""
    result: viser.GuiMarkdownHandle
    """Spec vs actual table with met / not met marks and warnings."""
    locus: viser.GuiPlotlyHandle
    """Root-locus plot."""
    step: viser.GuiUplotHandle
    """Step-response chart."""
    voltage: viser.GuiUplotHandle
    """Motor-voltage chart."""
    disturbance: viser.GuiUplotHandle
    """Load-disturbance chart."""
    play: viser.GuiButtonHandle
    """Play / pause the 3D arm."""
    loop: viser.GuiCheckboxHandle
    """Loop the animation."""
    anim_note: viser.GuiMarkdownHandle
    """Playback speed note."""
    lesson_folder: viser.GuiFolderHandle | None = None
    """Folder of the lesson pane (hidden until a lesson pane fills it)."""
    extra: dict[str, Any] = field(default_factory=dict)
    """Room for later panels."""
    robot_choice: Any = None
    """Robot dropdown (catalogue names; hidden when the session has no robot)."""
    robot_note: viser.GuiMarkdownHandle | None = None
    """The chosen robot's description."""
    robot_folder: viser.GuiFolderHandle | None = None
    """Folder of the robot dropdown."""
    arm_folder: viser.GuiFolderHandle | None = None
    """Folder inside Controller that holds the multi-joint controller (hidden for a single
    joint; filled by :func:`robolab.app.arm_panels.build_arm_panels`)."""
    motion_folder: viser.GuiFolderHandle | None = None
    """Folder inside 3D arm that holds targets, Play / Pause / Reset and the live chart."""
    single_note: viser.GuiMarkdownHandle | None = None
    """Note above the single-joint controller widgets (multi-joint robots only)."""


def empty_plot(series: tuple[Any, ...]) -> tuple[np.ndarray, ...]:
    """Placeholder data until the first frame: two samples, no NaN (an auto range needs
    numbers)."""
    return tuple(np.array([0.0, 1.0]) if i == 0 else np.zeros(2) for i in range(len(series)))


def build_panels(
    gui: viser.GuiApi,
    echo: Echo,
    values: dict[str, Any] | None = None,
    robots: tuple[str, ...] = (),
) -> Panels:
    """Lay out the studio on ``gui`` with the initial ``values`` (default :data:`DEFAULTS`).

    ``robots``: names offered in the robot dropdown (none: no dropdown); ``values["robot"]``
    is the one selected. The multi-joint folders start hidden and empty.
    """
    v = dict(DEFAULTS if values is None else values)
    fields: dict[str, LogField] = {}
    inputs: dict[str, Any] = {}
    messages: dict[str, viser.GuiMarkdownHandle] = {}

    def message(name: str) -> None:
        messages[name] = gui.add_markdown("", visible=False)

    def log_field(key: str, label: str, unit: str, exps: tuple[int, int], hint: str) -> None:
        fields[key] = LogField(gui, key, label, unit, str(v[key]), exps, hint=hint, echo=echo)

    status = gui.add_html(status_html("starting", 0, False))
    # Filled by robolab.app.lesson_panel when lessons exist; placed here so it comes first.
    lesson_folder = gui.add_folder("Lesson", expand_by_default=False, visible=False)
    robot_folder = gui.add_folder("Robot", expand_by_default=False, visible=bool(robots))
    with robot_folder:
        message("robot")
        current = str(v.get("robot") or "")
        options = robots if robots else ("(none)",)
        robot_choice = gui.add_dropdown(
            "Robot",
            options,
            initial_value=current if current in options else options[0],
            hint="The robot in the 3D view: robolab's own single link and planar 2R arm, or "
            "an example-robot-data arm. Single link: the single-joint studio; two or more "
            "joints: independent-joint, computed-torque and Cartesian control.",
        )
        robot_note = gui.add_markdown("")

    specs_folder = gui.add_folder("Specs")
    with specs_folder:
        message("specs")
        inputs["overshoot_pct"] = gui.add_slider(
            "Overshoot M_p [%]",
            0.0,
            60.0,
            0.1,
            float(v["overshoot_pct"]),
            hint="Largest allowed overshoot, in percent of the final value (176.13).",
        )
        log_field(
            "settling_time",
            "t_s",
            "s",
            (-3, 2),
            "2 % settling time, read as t_s = 4/(ζ_d ω_nd) (176.14).",
        )
        spec_readout = gui.add_markdown("")

    controller_folder = gui.add_folder("Controller")
    with controller_folder:
        arm_folder = gui.add_folder("Arm: all joints", visible=False)
        with arm_folder:
            message("arm")
        single_note = gui.add_markdown(
            "<small><b>Single-joint design</b> (the Design tab): the motor of the Motor panel "
            "under P/PD/PID.</small>",
            visible=False,
        )
        message("controller")
        inputs["controller"] = gui.add_dropdown(
            "Structure", CONTROLLERS, initial_value=str(v["controller"])
        )
        multi_hint = gui.add_markdown(
            "<small>Computed torque and Cartesian control come with multi-joint robots "
            "(<code>--robot planar_2r</code>, or the Robot menu).</small>"
        )
        inputs["gain_mode"] = gui.add_dropdown(
            "Gains", GAIN_MODES, initial_value=str(v["gain_mode"])
        )
        inputs["d_ratio"] = gui.add_slider(
            "Extra pole d / (ζ_d ω_nd)",
            0.5,
            20.0,
            0.1,
            float(v["d_ratio"]),
            hint="PID: the third target pole sits at s = -d (176.48); the chapter's rule "
            "wants it at least 3x further left than the dominant poles.",
        )
        inputs["p_match"] = gui.add_dropdown("P matches", P_MATCH, initial_value=str(v["p_match"]))
        log_field("Kp", "K_p", "V/rad", (-3, 4), "Proportional gain.")
        log_field("Kd", "K_D", "V s/rad", (-4, 3), "Derivative gain.")
        log_field("Ki", "K_I", "V/(rad s)", (-2, 6), "Integral gain.")
        gains_readout = gui.add_markdown("")

    motor_folder = gui.add_folder("Motor")
    with motor_folder:
        message("motor")
        preset = preset_by_name(str(v["preset"]))
        inputs["preset"] = gui.add_dropdown(
            "Preset", tuple(p.name for p in PRESETS), initial_value=preset.name
        )
        preset_note = gui.add_markdown(f"<small>{preset.source}</small>")
        inputs["full"] = gui.add_checkbox(
            "Full model (with L)",
            bool(v["full"]),
            hint="Analyse the third-order model with the armature inductance (corrected "
            "176.3) instead of the reduced K_m/(s(T_m s+1)) of 176.8. The design always uses "
            "the reduced model, as the chapter does.",
        )
        for name in ("J_m", "J_l", "r", "B", "R", "L", "K_t", "K_b"):
            log_field(name, name, _MOTOR_UNITS[name], _MOTOR_EXPS[name], _MOTOR_HINTS[name])
        motor_readout = gui.add_markdown("")

    simulation_folder = gui.add_folder("Simulation", expand_by_default=False)
    with simulation_folder:
        message("simulation")
        log_field(
            "V_max", "V_max", "V", (0, 3), "Amplifier limit: the largest voltage it delivers."
        )
        log_field("step", "θ_d step", "rad", (-2, 1), "Size of the step command (motor angle).")
        inputs["saturation"] = gui.add_checkbox(
            "Simulate saturation",
            bool(v["saturation"]),
            hint="Clip e_m to ±V_max (and let a PID integrator wind up); the chapter ignores "
            "saturation.",
        )
        inputs["anti_windup"] = gui.add_checkbox(
            "Anti-windup (PID)",
            bool(v.get("anti_windup", False)),
            hint="Hold the integrator while the amplifier is saturated and the error pushes "
            "further into the limit (clamping).",
        )

    arm3d_folder = gui.add_folder("3D arm")
    with arm3d_folder:
        motion_folder = gui.add_folder("Arm motion", visible=False)
        with motion_folder:
            message("target")
        play = gui.add_button("Play step response", icon=viser.Icon.PLAYER_PLAY)
        loop = gui.add_checkbox("Loop", True)
        anim_note = gui.add_markdown("")

    panel = gui.add_panel()
    with panel.add_tab("Design", viser.Icon.CHART_DOTS):
        message("result")
        result = gui.add_markdown("")
        locus = gui.add_plotly(
            plots.FigureDict(  # type: ignore[arg-type]
                data=[], layout={"margin": {"autoexpand": False}, "showlegend": False}
            ),
            aspect=0.78,
        )
        step = gui.add_uplot(
            empty_plot(plots.STEP_SERIES),
            plots.STEP_SERIES,
            title="Step response",
            scales=plots.SCALES,
            bands=(viser.uplot.Band(series=(5, 6), fill="rgba(44,160,44,0.12)"),),
            aspect=1.5,
        )
    with panel.add_tab("Voltage & load", viser.Icon.BOLT):
        voltage = gui.add_uplot(
            empty_plot(plots.VOLTAGE_SERIES),
            plots.VOLTAGE_SERIES,
            title="Motor command e_m(t) (176.11)",
            scales=plots.SCALES,
            aspect=1.5,
        )
        disturbance = gui.add_uplot(
            empty_plot(plots.DISTURBANCE_SERIES),
            plots.DISTURBANCE_SERIES,
            title="Step load torque of 1 N m at the motor shaft",
            scales=plots.SCALES,
            aspect=1.5,
        )
    gui.main_panel.dock_left()
    gui.main_panel.set_width(400)
    panel.dock_right()
    panel.set_width(520)
    return Panels(
        status=status,
        messages=messages,
        fields=fields,
        inputs=inputs,
        motor_readout=motor_readout,
        preset_note=preset_note,
        spec_readout=spec_readout,
        gains_readout=gains_readout,
        result=result,
        locus=locus,
        step=step,
        voltage=voltage,
        disturbance=disturbance,
        play=play,
        loop=loop,
        anim_note=anim_note,
        lesson_folder=lesson_folder,
        extra={
            "multi_hint": multi_hint,
            "folders": {
                "specs": specs_folder,
                "controller": controller_folder,
                "motor": motor_folder,
                "simulation": simulation_folder,
                "3d": arm3d_folder,
            },
        },
        robot_choice=robot_choice,
        robot_note=robot_note,
        robot_folder=robot_folder,
        arm_folder=arm_folder,
        motion_folder=motion_folder,
        single_note=single_note,
    )


def on_any_update(handle: Any, fn: Callable[[], None]) -> None:
    """Attach ``fn`` (no arguments) as an update callback of ``handle``."""

    @handle.on_update
    def _(_event: Any) -> None:
        fn()
