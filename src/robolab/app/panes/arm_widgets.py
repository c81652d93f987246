"""The multi-joint robot's widgets: arm controller, targets, Play / Pause / Reset, live chart.

:func:`build_arm_panels` lays them out for one robot inside two folders the studio made for
them (``arm_folder`` in the Controller folder, ``motion_folder`` in the 3D arm folder) and
returns the handles as :class:`ArmPanels`; it attaches no callbacks (the arm pane,
:mod:`robolab.app.panes.arm`, does). Switching robots removes them (:meth:`ArmPanels.remove`)
and builds them again: the joint sliders and the chart's series depend on the robot. Labels,
ranges and choices come from the input table (:mod:`robolab.inputs`).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import viser
import viser.uplot as vu

from ...inputs import MAX_JOINTS, canonical, target_key, target_range, target_unit
from .. import plots
from ..arm_plan import is_gizmo_mode
from ..widgets import Echo, LogField, empty_plot, input_widget

if TYPE_CHECKING:
    from ...arm import Robot

__all__ = [
    "ARM_Y_LABEL",
    "CHART_TITLE",
    "DESIGN_MOTOR_PANEL",
    "ArmPanels",
    "build_arm_panels",
    "chart_axes",
    "chart_series",
]

CHART_TITLE = "Tracking error e(t)"
"""Title of the arm's tracking-error chart."""
DESIGN_MOTOR_PANEL = "the Motor panel's motor"
"""First entry of the "Design tab shows" dropdown (the Motor panel as typed)."""

ARM_Y_LABEL = "-88,888"
"""The longest y tick label the tracking-error chart is sized for: its series change with the
robot and the controller (radians, metres) and its data arrive 30 times a second from the
live run, so its y axis is sized once for seven characters ("-0.005" and "-12,500" fit)."""


def chart_series(
    labels: tuple[str, ...], style: plots.Style = plots.NORMAL
) -> tuple[vu.Series, ...]:
    """uPlot series of the tracking-error chart: time, then one per error component, in the
    style's joint colours (the second round of colours dashed, so no two series differ by
    colour alone)."""
    cols = style.palette.joints
    out = [vu.Series(label="t [s]")]
    for i, lab in enumerate(labels):
        series = vu.Series(label=lab, stroke=cols[i % len(cols)], width=style.line - 0.5)
        if (i // len(cols)) % 2 == 1:  # the second round of colours: dashed
            series["dash"] = [6, 3]  # type: ignore[typeddict-item]  # uPlot takes a list
        out.append(series)
    return tuple(out)


def chart_axes(style: plots.Style = plots.NORMAL) -> tuple[vu.Axis, vu.Axis]:
    """uPlot axes of the tracking-error chart: the y axis holds :data:`ARM_Y_LABEL`."""
    need = plots.label_width(ARM_Y_LABEL, style.font_px) + 10 + 5 + 4
    return plots.chart_axes(style, max(40, math.ceil(need / 4.0) * 4))


@dataclass
class ArmPanels:
    """Handles of the arm widgets of one session (one robot)."""

    robot: Robot
    """The robot they were built for."""
    inputs: dict[str, Any]
    """Plain inputs by session key (dropdowns, sliders, checkbox, joint targets)."""
    fields: dict[str, LogField]
    """Text + log-slider inputs: arm_settling_time, gear_ratio."""
    controller_readout: viser.GuiMarkdownHandle
    """Law and gains."""
    inertia_readout: viser.GuiMarkdownHandle
    """Effective joint inertia table."""
    inertia_live: viser.GuiMarkdownHandle
    """Effective inertia at the current configuration (updated while the arm moves)."""
    result: viser.GuiMarkdownHandle
    """Preview results and warnings."""
    design_joint: Any
    """Dropdown that loads a joint's plant into the Motor panel (the Design tab)."""
    live: viser.GuiMarkdownHandle
    """Live readout: time, error, manipulability, singularity warning."""
    play: viser.GuiButtonHandle
    """Play / Pause."""
    reset: viser.GuiButtonHandle
    """Reset to home."""
    chart: viser.GuiUplotHandle
    """Tracking-error chart."""
    chart_labels: tuple[str, ...]
    """Series labels the chart was built with."""
    handles: list[Any] = field(default_factory=list)
    """Every handle built (removed together)."""
    style: plots.Style = plots.NORMAL
    """The chart's style (presentation mode or not)."""

    def __post_init__(self) -> None:
        self._built = True

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        # The arm pane replaces the chart in place when its series change (a new robot or
        # controller): the new chart gets this panel's style and y axis here, under the pane's
        # chart lock, so a rebuilt chart never loses them.
        if name == "chart" and getattr(self, "_built", False):
            self._restyle(value)

    def _restyle(self, chart: Any) -> None:
        labels = tuple(str(s.get("label", "")) for s in chart.series[1:])
        want_series = chart_series(labels, self.style)
        want_axes = chart_axes(self.style)
        if tuple(chart.series) != want_series:
            chart.series = want_series
        if chart.axes != want_axes:
            chart.axes = want_axes
        want_padding = plots.chart_padding(self.style)
        if chart.padding != want_padding:
            chart.padding = want_padding

    def set_style(self, style: plots.Style) -> None:
        """Draw the chart in ``style`` (sent only when it changes)."""
        if style == self.style:
            return
        self.style = style
        self._restyle(self.chart)

    def remove(self) -> None:
        """Remove every widget of these panels."""
        for h in reversed(self.handles):
            with contextlib.suppress(Exception):  # already gone with its folder
                h.remove()
        self.handles.clear()


def build_arm_panels(
    gui: viser.GuiApi,
    echo: Echo,
    values: dict[str, Any],
    robot: Robot,
    arm_folder: viser.GuiFolderHandle,
    motion_folder: viser.GuiFolderHandle,
    labels: tuple[str, ...],
    style: plots.Style | None = None,
) -> ArmPanels:
    """Lay out the arm widgets for ``robot`` with the initial ``values`` (the chart in
    ``style``; default: presentation mode when ``values["present"]`` is set)."""
    if style is None:
        style = plots.style_for(bool(values.get("present")))
    handles: list[Any] = []
    inputs: dict[str, Any] = {}
    fields: dict[str, LogField] = {}

    def keep(h: Any) -> Any:
        handles.append(h)
        return h

    def dropdown(key: str, hint: str) -> None:
        inputs[key] = keep(input_widget(gui, key, values.get(key), hint=hint))

    slider = dropdown

    def log_field(key: str, hint: str) -> None:
        f = LogField.of(gui, key, values.get(key), echo)
        keep(f.text)
        keep(f.slider)
        fields[key] = f

    with arm_folder:
        dropdown(
            "arm_controller",
            "Independent joint: one P/PD/PID loop per motor (176.4). Computed torque: cancel "
            "the dynamics with the model (176.49-176.51). Cartesian: errors in task space "
            "(176.52-176.54).",
        )
        structure = str(values.get("ij_structure", "PD")).strip().upper()
        ij = input_widget(
            gui,
            "ij_structure",
            structure if structure in ("P", "PD", "PID") else "PD",
            hint="Structure of every joint's loop, designed like the single joint of the "
            "Design tab with J_l = D_ii(θ) (176.18-176.48).",
        )
        inputs["ij_structure"] = keep(ij)
        dropdown(
            "ct_mode",
            "176.49 fed forward on the "
            "desired path, or the inverse-dynamics law 176.50 with its error dynamics "
            "176.51.",
        )
        dropdown(
            "cart_inverse",
            "J# of 176.53: the exact inverse needs a square, non-singular J; the others also "
            "work for redundant arms and near singularities.",
        )
        slider(
            "damping",
            "Damped least squares J^T (J J^T + λ² I)^-1; the SR inverse damps with up to λ "
            "only near singularities.",
        )
        dropdown(
            "position_error",
            "The chapter prints e_p = θ_d − θ; the Cartesian error is p_d − p (errata).",
        )
        slider(
            "payload_error_pct",
            "How wrong the controller's model of the last link (the payload) is; the robot "
            "keeps its true masses.",
        )
        slider(
            "inertia_error_pct",
            "How wrong the controller's masses and inertias of every link are.",
        )
        slider(
            "arm_overshoot_pct",
            "Overshoot of the desired error dynamics (176.13); K_P = ω_nd², K_D = 2 ζ_d ω_nd.",
        )
        log_field(
            "arm_settling_time",
            "2 % settling time of the desired error dynamics (176.14).",
        )
        log_field(
            "gear_ratio",
            "N = motor speed / link speed of every joint (r = 1/N). Rotor inertia N² J_m "
            "dominates D_ii(θ) at high N; a low N lets the coupling hurt.",
        )
        dropdown("saturate", "Clip each joint's torque at its URDF effort limit (off: unlimited).")
        controller_readout = keep(gui.add_markdown(""))
        inertia_folder = keep(gui.add_folder("Effective inertia", expand_by_default=False))
        with inertia_folder:
            inertia_readout = keep(gui.add_markdown(""))
            inertia_live = keep(gui.add_markdown(""))
            design_joint = keep(
                gui.add_dropdown(
                    "Design tab shows",
                    (DESIGN_MOTOR_PANEL, *robot.joint_names),
                    initial_value=DESIGN_MOTOR_PANEL,
                    hint="Load a joint's plant (its drive with J_l = D_ii(θ) at home, L = 0) "
                    "and the arm's error-dynamics spec into the Motor and Specs panels: the "
                    "Design tab then shows that joint's single-joint design, root locus and "
                    "step response -- the loop the independent-joint controller runs.",
                )
            )
    with motion_folder:
        play = keep(gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY))
        reset = keep(gui.add_button("Reset", icon=viser.Icon.REFRESH))
        live = keep(gui.add_markdown(""))
        chart = keep(
            gui.add_uplot(
                empty_plot(chart_series(labels)),
                chart_series(labels, style),
                title=CHART_TITLE,
                scales=plots.SCALES,
                axes=chart_axes(style),
                padding=plots.chart_padding(style),
                aspect=1.4,
            )
        )
        slider(
            "speed",
            "Simulated seconds per second: below 1 is slow motion (the simulation stays at 1 kHz).",
        )
        dropdown(
            "target_mode",
            "Set the goal with one slider per joint, or drag the 3D gizmo at the end "
            "effector (inverse kinematics finds the joint target).",
        )
        dropdown(
            "path",
            "Point to point: quintic in joint space (rest to rest). Straight line: the end "
            "effector moves along a line in Cartesian space. Step: the set point jumps.",
        )
        slider("move_time", "Duration of each move.")
        for j in range(min(robot.nv, MAX_JOINTS)):
            unit, _f = target_unit(robot, j)
            lo, hi = target_range(robot, j)
            step = 0.001 if unit == "m" else 0.5
            # Inward to the slider's 3 decimals, so both ends are accepted targets.
            lo, hi = math.ceil(lo * 1e3) / 1e3, math.floor(hi * 1e3) / 1e3
            try:
                init = float(values.get(target_key(j)))  # type: ignore[arg-type]
            except (TypeError, ValueError):
                init = lo
            init = min(max(init, lo), hi) if math.isfinite(init) else lo
            inputs[target_key(j)] = keep(
                gui.add_slider(
                    f"{robot.joint_names[j]} [{unit}]",
                    lo,
                    hi,
                    step,
                    init,
                    hint=f"Target of joint {robot.joint_names[j]!r} (limits of the URDF).",
                )
            )
        result = keep(gui.add_markdown(""))
    return ArmPanels(
        robot=robot,
        inputs=inputs,
        fields=fields,
        controller_readout=controller_readout,
        inertia_readout=inertia_readout,
        inertia_live=inertia_live,
        result=result,
        design_joint=design_joint,
        live=live,
        play=play,
        reset=reset,
        chart=chart,
        chart_labels=labels,
        handles=handles,
        style=style,
    )


def apply_visibility(p: ArmPanels, values: dict[str, Any]) -> None:
    """Show only the widgets of the chosen controller, inverse and target mode."""
    try:
        kind = canonical("arm_controller", values.get("arm_controller"))
    except KeyError:
        kind = ""
    try:
        inv = canonical("cart_inverse", values.get("cart_inverse"))
    except KeyError:
        inv = ""
    gizmo = is_gizmo_mode(values.get("target_mode"))
    i = p.inputs
    i["ij_structure"].visible = kind == "independent_joint"
    i["ct_mode"].visible = kind == "computed_torque"
    for k in ("cart_inverse", "position_error"):
        i[k].visible = kind == "cartesian"
    i["damping"].visible = kind == "cartesian" and inv in ("dls", "sr")
    for k in ("payload_error_pct", "inertia_error_pct"):
        i[k].visible = kind in ("computed_torque", "cartesian")
    for j in range(min(p.robot.nv, MAX_JOINTS)):
        i[target_key(j)].disabled = gizmo
