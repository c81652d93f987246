"""The arm: controller, targets, live simulation and its 3D goal, gizmo and paths.

For a robot with two or more joints this pane builds the arm widgets
(:mod:`.arm_widgets`) in the Controller's "Arm: all joints" folder and the 3D arm's "Arm
motion" folder, draws the goal, the gizmo and the paths (:class:`robolab.app.scene.ArmScene`)
and runs the student's live 1 kHz simulation (:class:`robolab.app.arm_runner.ArmRunner`).

Two threads meet here. The session's worker computes the arm's plan and preview; as soon as
the plan exists (:meth:`ArmPane.early`, before the preview's hundreds of milliseconds) it is
submitted to the runner, so the live arm follows a target at once; the worker then pushes
the readouts and the preview (:meth:`ArmPane.push`). The runner's ticks (on the arm ticker's
threads, shared by every session of the process) push animation frames
(:meth:`ArmPane.push_tick`) and never take the session's value lock: the worker may hold it
while a robot switch closes this runner, and ``close`` waits for the runner's last tick (a
push_tick that blocked would also hold a ticker thread the other sessions' arms share).
The tracking-error chart is drawn by both, under the pane's chart lock.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ...arm import R_to_quat
from ...inputs import MAX_JOINTS, canonical, target_key, target_unit
from .. import format as fm
from ..arm_plan import ArmFrame, is_arm, is_gizmo_mode
from ..arm_preview import CHART_SCALE, error_labels
from ..model import GAIN_MODES, MOTOR_FIELDS, Frame
from ..send import set_uplot
from . import Context, Host, changed
from .arm_widgets import ArmPanels, apply_visibility, build_arm_panels, chart_series
from .fields import show_message

if TYPE_CHECKING:
    from ...arm import Robot
    from ..arm_runner import ArmRunner, Tick
    from ..scene import ArmScene

__all__ = ["LIVE_EVERY", "ArmPane", "ArmPart", "view"]

LIVE_EVERY = 5
"""Animation frames per update of the live readout (6 per second)."""


@dataclass(frozen=True)
class ArmPart:
    """What the arm widgets and the 3D goal show for one frame."""

    arm_message: str
    """Why a controller or drive input is refused, or empty."""
    target_message: str
    """Why a target or the path is refused, or why the run or the preview stopped."""
    frame: ArmFrame | None
    """The arm frame (plan, readouts, preview), None for a single joint."""
    gizmo: bool
    """Whether the target is set with the 3D gizmo."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context, failure: str = "") -> ArmPart:
    """The arm's messages and its frame; ``failure`` is the live run's divergence, if any."""
    af = frame.arm
    errors = af.errors if af is not None else {}
    target = errors.get("target", "") or failure
    if not target and af is not None and af.failure:
        target = f"the preview of this move: {af.failure}"
    return ArmPart(
        arm_message=errors.get("arm", ""),
        target_message=target,
        frame=af,
        gizmo=is_gizmo_mode(inputs.get("target_mode")),
    )


class ArmPane:
    """The multi-joint robot's widgets, scene objects and live simulation."""

    key = "arm"

    def __init__(self, host: Host) -> None:
        self._host = host
        self.widgets: ArmPanels | None = None
        """The arm widgets (multi-joint robots), else None."""
        self.scene: ArmScene | None = None
        """Goal, gizmo and paths in 3D (multi-joint robots drawn), else None."""
        self.runner: ArmRunner | None = None
        """The live arm simulation (multi-joint robots), else None."""
        self._frame: ArmFrame | None = None
        self._chart_lock = threading.Lock()  # the worker (preview) and the runner (live) draw
        self._live_ticks = 0
        self._live_warnings: list[str] = []

    # -- robot ----------------------------------------------------------------------------

    def set_robot(self, robot: Robot | None, drawn: bool) -> None:
        """Build the arm for ``robot`` (nothing for a single joint); ``drawn``: its 3D view
        exists (the goal, gizmo and paths go with it)."""
        from ..arm_runner import ArmRunner
        from ..scene import ArmScene

        self.clear()
        if not is_arm(robot):
            return
        assert robot is not None
        h, p = self._host, self._host.panels
        values = h.values()
        self.scene = ArmScene(h.target, robot) if drawn else None
        self.widgets = ap = build_arm_panels(
            h.gui,
            h.echo,
            values,
            robot,
            p.handles["arm_folder"],
            p.handles["motion_folder"],
            self._labels_for(robot, values),
        )
        self._wire(ap)
        p.inputs.update(ap.inputs)
        p.fields.update(ap.fields)
        self.runner = ArmRunner(self, name=f"robolab-arm-{getattr(h, 'name', 'session')}")
        self.runner.on_state = self._on_state

    def clear(self) -> None:
        """Remove the arm widgets, scene objects and stop the runner."""
        if self.runner is not None:
            self.runner.close()
            self.runner = None
        if self.widgets is not None:
            self._host.panels.forget([*self.widgets.inputs, *self.widgets.fields])
            self.widgets.remove()
            self.widgets = None
        if self.scene is not None:
            self.scene.remove()
            self.scene = None
        self._frame = None
        self._live_warnings = []

    def _wire(self, ap: ArmPanels) -> None:
        h = self._host
        for key, w in ap.inputs.items():
            w.on_update(h.safe(lambda _e, k=key: self.on_input(k)))
        for fld in ap.fields.values():
            fld.text.on_update(h.safe(lambda _e, f=fld: self._on_field(f, True)))
            fld.slider.on_update(h.safe(lambda _e, f=fld: self._on_field(f, False)))
        ap.design_joint.on_update(h.safe(lambda _e: self.on_design_joint()))
        ap.play.on_click(h.safe(lambda _e: self.on_play()))
        ap.reset.on_click(h.safe(lambda _e: self.on_reset()))
        apply_visibility(ap, h.values())
        if self.scene is not None:

            def gizmo(event: Any) -> None:
                g = event.target
                self.on_gizmo(g.position, g.wxyz)

            self.scene.gizmo.on_update(h.safe(gizmo))
            self.scene.set_gizmo(is_gizmo_mode(h.values().get("target_mode")))

    # -- handlers -------------------------------------------------------------------------

    def _on_field(self, f: Any, from_text: bool) -> None:
        if self._host.echo.active:
            return
        self._host.record(f.key, f.slider_from_text() if from_text else f.text_from_slider())

    def on_input(self, key: str) -> None:
        """An arm input (dropdown, slider, checkbox, joint target) changed: record it."""
        ap = self.widgets
        if self._host.echo.active or ap is None or key not in ap.inputs:
            return
        value = ap.inputs[key].value
        if key == "target_mode":
            self.target_mode_changed(value)
        self._host.record(key, value)

    def target_mode_changed(self, value: Any) -> None:
        """Gizmo mode starts at the current goal; back in joint mode the sliders keep what
        the gizmo's inverse kinematics put there."""
        ap, scene = self.widgets, self.scene
        if ap is None:
            return
        try:
            gizmo = canonical("target_mode", value) == "gizmo"
        except KeyError:
            return
        plan = self._frame.plan if self._frame is not None else None
        if gizmo and plan is not None:
            self._host.set_quiet("gizmo_position", tuple(float(x) for x in plan.p_goal))
            self._host.set_quiet("gizmo_wxyz", R_to_quat(plan.R_goal))
            if scene is not None:
                scene.set_gizmo(True, plan.p_goal, plan.R_goal)
        elif not gizmo:
            for j in range(min(ap.robot.nv, MAX_JOINTS)):
                k = target_key(j)
                self._host.set_quiet(k, ap.inputs[k].value)
            if scene is not None:
                scene.set_gizmo(False)

    def on_gizmo(self, position: Any, wxyz: Any) -> None:
        """The 3D gizmo moved: record its pose (the worker solves the inverse kinematics)."""
        if self.widgets is None:
            return
        # Recorded as sent; plan_arm checks them (a message, never an exception).
        self._host.set_quiet("gizmo_wxyz", tuple(wxyz))
        self._host.record("gizmo_position", tuple(position))

    def on_design_joint(self) -> None:
        """Load the chosen joint's plant and the arm's spec into the Motor and Specs panels.

        The plant is :func:`robolab.arm.motor_for_joint` at the start configuration with the
        arm's drive (J_l = D_ii(theta), r = 1/N, L = 0), the structure the arm's joint loops
        use and gains from the specs: the Design tab then analyses the loop the
        independent-joint controller runs on that joint (176.4).
        """
        h = self._host
        ap, frame = self.widgets, self._frame
        if h.echo.active or ap is None:
            return
        name = str(ap.design_joint.value)
        if name not in ap.robot.joint_names:
            return
        plan = frame.plan if frame is not None else None
        if plan is None or plan.robot is not ap.robot:
            msg = h.panels.messages["arm"]
            msg.content = "⚠ fix the arm inputs first: the joint's plant needs its drive"
            msg.visible = True
            return
        from ...arm import motor_for_joint

        j = ap.robot.joint_names.index(name)
        motor = motor_for_joint(ap.robot, j, plan.start, plan.drives[j])
        v = h.values()
        settings: dict[str, Any] = {f: fm.fmt(getattr(motor, f)) for f in MOTOR_FIELDS}
        settings["overshoot_pct"] = float(v.get("arm_overshoot_pct", 5.0))
        settings["settling_time"] = str(v.get("arm_settling_time", "0.2"))
        settings["controller"] = str(v.get("ij_structure", "PD")).upper()
        settings["gain_mode"] = GAIN_MODES[0]
        settings["full"] = True
        h.apply(settings)
        h.pane("motor").set_note(
            f"<small>Joint {fm.esc(name)} of {fm.esc(ap.robot.name)}: its drive "
            f"(N = {plan.drives[j].gear_ratio:g}, J_m, B_m, K_t, K_b, R) with J_l = D_ii(θ) = "
            f"{motor.J_l:.4g} kg m² at home, L = 0 (176.1, 176.5-176.8).</small>"
        )

    def on_play(self) -> None:
        """Play or pause the arm's live simulation."""
        r = self.runner
        if r is None:
            return
        if not r.toggle() and r.failure:
            self._on_state(False, r.failure)

    def on_reset(self) -> None:
        """Put the arm back at home, time 0 (clears a divergence)."""
        r = self.runner
        if r is None:
            return
        self._live_warnings = []
        r.reset()
        # The preview of the current plan is what Play will run again: show it.
        frame = self._frame
        if frame is not None:
            with self._host.target.atomic():
                self._show_preview(frame)
                self._host.panels.messages["target"].visible = bool(frame.errors.get("target"))

    def _on_state(self, playing: bool, failure: str) -> None:
        ap = self.widgets
        if ap is None:
            return
        import viser

        with contextlib.suppress(Exception):  # the page may be gone
            ap.play.label = "Pause" if playing else "Play"
            ap.play.icon = viser.Icon.PLAYER_PAUSE if playing else viser.Icon.PLAYER_PLAY
            ap.play.disabled = bool(failure)

    def inputs_changed(self, inputs: Mapping[str, Any]) -> None:
        """Show only the widgets of the chosen controller, inverse and target mode, at once."""
        if self.widgets is not None:
            apply_visibility(self.widgets, dict(inputs))

    # -- frames (the worker's thread) -------------------------------------------------------

    def early(self, af: ArmFrame) -> None:
        """The plan of a new frame is ready (its preview follows): the live arm follows it."""
        r, ap = self.runner, self.widgets
        if af.plan is not None and r is not None and ap is not None and af.plan.robot is ap.robot:
            r.submit(af.plan)

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ArmPart:
        r = self.runner
        return view(frame, inputs, ctx, r.failure if r is not None else "")

    def push(self, part: ArmPart, previous: ArmPart | None) -> None:
        p = self._host.panels
        if "arm" in p.messages:
            show_message(
                p.messages["arm"], part.arm_message, previous.arm_message if previous else None
            )
        if "target" in p.messages:
            show_message(
                p.messages["target"],
                part.target_message,
                previous.target_message if previous else None,
            )
        ap, af = self.widgets, part.frame
        if ap is None or af is None or (af.plan is not None and af.plan.robot is not ap.robot):
            return  # a single joint, or computed for the robot shown before a switch
        if not changed(part, previous, "frame"):
            return
        self._frame = af
        if af.controller_md:
            ap.controller_readout.content = af.controller_md
        if af.inertia_md:
            ap.inertia_readout.content = af.inertia_md
        if af.plan is None:
            return
        ap.result.content = af.result_md
        scene = self.scene
        if scene is not None:
            scene.show_goal(af.plan.p_goal)
            if part.gizmo and self._host.values().get("gizmo_position") is None:
                # Gizmo mode chosen before any plan existed: start it at the goal.
                self._host.set_quiet("gizmo_position", tuple(float(x) for x in af.plan.p_goal))
                self._host.set_quiet("gizmo_wxyz", R_to_quat(af.plan.R_goal))
                scene.set_gizmo(True, af.plan.p_goal, af.plan.R_goal)
            elif scene.gizmo.visible != part.gizmo:
                scene.set_gizmo(part.gizmo)
        if part.gizmo:
            # The sliders show the joint target the inverse kinematics found.
            with self._host.echo.suppressed():
                for j in range(min(ap.robot.nv, MAX_JOINTS)):
                    _unit, f = target_unit(ap.robot, j)
                    h = ap.inputs[target_key(j)]
                    v = float(af.plan.theta_goal[j]) / f
                    h.value = min(max(round(v, 3), h.min), h.max)
        r = self.runner
        if r is not None and r.fresh:
            self._show_preview(af)

    def _show_preview(self, af: ArmFrame) -> None:
        if af.plot is not None:
            self._set_chart(af.plot, af.labels)
        scene = self.scene
        if scene is not None and af.desired_path is not None:
            scene.set_desired(af.desired_path)
            scene.set_trail(np.zeros((0, 3)))
        ap = self.widgets
        if ap is not None and af.plan is not None:
            w = af.names.get("min_manipulability")
            thr = ap.robot.info.singularity_warning
            ap.live.content = fm.live_md(0.0, None, w, False, thr, [])

    @staticmethod
    def _labels_for(robot: Robot, values: Mapping[str, Any]) -> tuple[str, ...]:
        from ...arm import Cartesian

        try:
            kind = canonical("arm_controller", values.get("arm_controller"))
        except KeyError:
            kind = "independent_joint"
        labels = Cartesian().task_axes(robot) if kind == "cartesian" else robot.joint_names
        return error_labels(kind, labels)

    def _set_chart(self, data: tuple[np.ndarray, ...], labels: tuple[str, ...]) -> None:
        """Show ``data`` in the tracking-error chart, rebuilding it if its series changed."""
        ap = self.widgets
        if ap is None or not labels or len(data) != len(labels) + 1:
            return
        with self._chart_lock:
            if labels != ap.chart_labels:
                # uPlot's series are fixed when the chart is made: a new chart in the same
                # place (same folder and order) replaces the old one.
                old = ap.chart
                with self._host.panels.handles["motion_folder"]:
                    new = self._host.gui.add_uplot(
                        data,
                        chart_series(labels),
                        title=old.title,
                        scales=old.scales,
                        aspect=old.aspect,
                        order=old.order,
                    )
                old.remove()
                ap.handles[ap.handles.index(old)] = new
                ap.chart = new
                ap.chart_labels = labels
            else:
                set_uplot(ap.chart, tuple(np.asarray(a, dtype=float) for a in data))

    # -- live arm (the runner's ticks) ----------------------------------------------------

    def push_tick(self, tick: Tick) -> None:
        """Show one animation frame of the live simulation (called in the runner's tick).

        Never takes the session's value lock (see the module docstring).
        """
        ap, scene = self.widgets, self.scene
        view = self._host.pane("scene").robot
        if ap is None or getattr(self._host, "closed", False):
            return
        self._live_ticks += 1
        if tick.warnings:
            # Design notes are in the preview already; the live readout lists run events
            # (saturation, joint limits, singularity).
            known = set(self._frame.warnings) if self._frame is not None else set()
            fresh = [w for w in tick.warnings if w not in known]
            self._live_warnings = [*self._live_warnings, *fresh][-4:]
        with self._host.target.atomic():
            if view is not None:
                view.set_theta(tick.theta)
            if scene is not None:
                if tick.desired is not None:
                    scene.set_desired(tick.desired)
                if tick.trail is not None:
                    scene.set_trail(tick.trail)
            if tick.chart is not None:
                self._set_chart(tick.chart, tick.labels)
            if tick.effective_inertia is not None:
                ap.inertia_live.content = fm.inertia_live_md(
                    ap.robot.joint_names, tick.t, tick.effective_inertia
                )
            live_due = self._live_ticks % LIVE_EVERY == 0 or not tick.playing or tick.warnings
            if live_due:
                ap.live.content = fm.live_md(
                    tick.t,
                    tick.error,
                    tick.manipulability,
                    tick.near_singular,
                    ap.robot.info.singularity_warning,
                    self._live_warnings,
                    labels=tick.labels,
                    scale=CHART_SCALE,
                )
            if tick.failure:
                msg = self._host.panels.messages["target"]
                msg.content = f"⚠ {fm.esc(tick.failure)} Press Reset."
                msg.visible = True

    def close(self) -> None:
        # The tab is gone: stop the simulation; the widgets went with the page.
        if self.runner is not None:
            self.runner.close()
