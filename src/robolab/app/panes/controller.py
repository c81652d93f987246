"""The Controller folder: P, PD or PID, gains from the specs (pole placement) or by hand.

For multi-joint robots the folder also holds the arm's controller (an empty sub-folder the
arm pane fills) above the single-joint design, which then analyses one joint's loop.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ..model import GAIN_MODES, Frame
from . import Context, Host, changed
from .fields import add_field, add_input, show_message

__all__ = ["ControllerPane", "ControllerPart", "view"]


@dataclass(frozen=True)
class ControllerPart:
    """What the Controller folder shows."""

    message: str
    """Why the design is refused, or empty."""
    readout: str | None
    """Gains, zeros, the PID's extra pole (None: keep the last one)."""
    gain_text: tuple[tuple[str, str, Any], ...]
    """Designed gains for the (disabled) manual boxes, as (input, text, the input's value the
    frame was computed from); empty in manual mode."""
    show_kd: bool
    """K_D box shown (PD, PID)."""
    show_ki: bool
    """K_I box shown (PID)."""
    manual: bool
    """Gains typed by hand (boxes enabled)."""
    show_d: bool
    """The PID's extra-pole ratio shown (designed PID)."""
    show_match: bool
    """The P design's match choice shown (designed P)."""
    arm: bool
    """Whether a multi-joint robot is shown (the arm folder and the single-joint note)."""


@dataclass(frozen=True)
class _Visibility:
    show_kd: bool
    show_ki: bool
    manual: bool
    show_d: bool
    show_match: bool


def _visibility(inputs: Mapping[str, Any]) -> _Visibility:
    ctrl = str(inputs.get("controller"))
    manual = str(inputs.get("gain_mode")) == GAIN_MODES[1]
    return _Visibility(
        show_kd=ctrl in ("PD", "PID"),
        show_ki=ctrl == "PID",
        manual=manual,
        show_d=ctrl == "PID" and not manual,
        show_match=ctrl == "P" and not manual,
    )


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ControllerPart:
    """The controller's message, readout, designed gains and which widgets are shown."""
    v = _visibility(inputs)
    text = (
        () if v.manual else tuple((k, t, inputs.get(k)) for k, t in sorted(frame.gain_text.items()))
    )
    return ControllerPart(
        message=frame.errors.get("controller", ""),
        readout=frame.gains_md or None,
        gain_text=text,
        show_kd=v.show_kd,
        show_ki=v.show_ki,
        manual=v.manual,
        show_d=v.show_d,
        show_match=v.show_match,
        arm=ctx.robot is not None and ctx.robot.nv >= 2,
    )


class ControllerPane:
    """Structure, gain mode, extra pole, P match, the three gains, readouts."""

    key = "controller"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self._shown: tuple[bool, ...] | None = None
        self.folder = p.add("controller_folder", gui.add_folder("Controller"))
        with self.folder:
            self.arm_folder = p.add("arm_folder", gui.add_folder("Arm: all joints", visible=False))
            with self.arm_folder:  # the arm pane fills the folder for multi-joint robots
                p.message(gui, "arm")
            self.single_note = p.add(
                "single_note",
                gui.add_markdown(
                    "<small><b>Single-joint design</b> (the Design tab): the motor of the Motor "
                    "panel under P/PD/PID.</small>",
                    visible=False,
                ),
            )
            self.message = p.message(gui, "controller")
            add_input(host, "controller", values)
            self.multi_hint = p.add(
                "multi_hint",
                gui.add_markdown(
                    "<small>Computed torque and Cartesian control come with multi-joint robots "
                    "(<code>--robot planar_2r</code>, or the Robot menu).</small>"
                ),
            )
            add_input(host, "gain_mode", values)
            add_input(host, "d_ratio", values)
            add_input(host, "p_match", values)
            for k in ("Kp", "Kd", "Ki"):
                add_field(host, k, values)
            self.readout = p.add("gains_readout", gui.add_markdown(""))

    def inputs_changed(self, inputs: Mapping[str, Any]) -> None:
        """Show the widgets of the structure and gain mode chosen, at once (not a frame
        later: the student sees K_D appear as PD is picked)."""
        self._show(_visibility(inputs))

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> ControllerPart:
        return view(frame, inputs, ctx)

    def push(self, part: ControllerPart, previous: ControllerPart | None) -> None:
        p = self._host.panels
        show_message(self.message, part.message, previous.message if previous else None)
        if changed(part, previous, "readout"):
            self.readout.content = part.readout
        # Designed gains go into the disabled manual boxes (and the inputs), so switching to
        # manual keeps the current numbers.
        for k, text, seen in part.gain_text:
            # Only over the value the frame was computed from: a gain the student typed
            # meanwhile (the frame is already stale) is kept, and the next frame follows.
            if self._host.set_quiet(k, text, expect=seen) and p.fields[k].value != text:
                p.fields[k].set(text)
        self._show(part)
        if previous is None or part.arm != previous.arm:
            self.arm_folder.visible = part.arm
            self.single_note.visible = part.arm
            self.multi_hint.visible = not part.arm

    def _show(self, v: Any) -> None:
        key = (v.show_kd, v.show_ki, v.manual, v.show_d, v.show_match)
        if key == self._shown:
            return  # every slider event comes here: skip eight unchanged property writes
        self._shown = key
        f, i = self._host.panels.fields, self._host.panels.inputs
        f["Kd"].visible = v.show_kd
        f["Ki"].visible = v.show_ki
        for k in ("Kp", "Kd", "Ki"):
            f[k].disabled = not v.manual
        i["d_ratio"].visible = v.show_d
        i["p_match"].visible = v.show_match

    def close(self) -> None:
        pass
