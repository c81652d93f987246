"""The Motor folder: presets, the eight motor constants, the full-model switch, readouts."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from ...inputs import MOTOR_FIELDS
from .. import format as fm
from ..model import Frame, inputs_from_preset
from ..presets import preset_by_name
from . import Context, Host, changed
from .fields import add_field, add_input, show_message

__all__ = ["MotorPane", "MotorPart", "view"]


@dataclass(frozen=True)
class MotorPart:
    """What the Motor folder shows."""

    message: str
    """Why a motor constant is refused, or empty."""
    readout: str | None
    """J, T_m, K_m, poles, the 3x rule (None: keep the last good one)."""


def view(frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> MotorPart:
    """The motor's message and readouts (176.1, 176.5-176.7)."""
    return MotorPart(frame.errors.get("motor", ""), frame.motor_md or None)


class MotorPane:
    """Preset dropdown and its source note, full-model checkbox, constants, readouts."""

    key = "motor"

    def __init__(self, host: Host, values: dict[str, Any]) -> None:
        gui, p = host.gui, host.panels
        self._host = host
        self.folder = p.add("motor_folder", gui.add_folder("Motor"))
        with self.folder:
            self.message = p.message(gui, "motor")
            preset = preset_by_name(str(values["preset"]))
            self.preset = gui.add_dropdown(
                "Preset", tuple(q.name for q in _presets()), initial_value=preset.name
            )
            p.inputs["preset"] = self.preset
            self.note = p.add("preset_note", gui.add_markdown(f"<small>{preset.source}</small>"))
            add_input(host, "full", values)
            for name in MOTOR_FIELDS:
                add_field(host, name, values)
            self.readout = p.add("motor_readout", gui.add_markdown(""))
        self.preset.on_update(host.safe(lambda _e: self.on_preset()))

    def on_preset(self) -> None:
        """A preset was chosen: fill the motor constants and its suggested spec."""
        if self._host.echo.active:
            return
        try:
            preset = preset_by_name(self.preset.value)
        except KeyError:
            return  # not one of ours; the dropdown only offers ours
        self._host.apply({"preset": preset.key})

    def fill(self, key: str) -> dict[str, Any]:
        """The inputs preset ``key`` sets (motor constants and its spec); shows its source."""
        preset = preset_by_name(key)
        with self._host.echo.suppressed():
            self.preset.value = preset.name  # type: ignore[misc]
        self.note.content = f"<small>{fm.esc(preset.source)}</small>"
        return {"preset": preset.key, **inputs_from_preset(preset.key)}

    def set_note(self, markdown: str) -> None:
        """Say where the motor constants come from (e.g. an arm joint's drive)."""
        self.note.content = markdown

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> MotorPart:
        return view(frame, inputs, ctx)

    def push(self, part: MotorPart, previous: MotorPart | None) -> None:
        show_message(self.message, part.message, previous.message if previous else None)
        if changed(part, previous, "readout"):
            self.readout.content = part.readout

    def close(self) -> None:
        pass


def _presets() -> tuple[Any, ...]:
    from ..presets import PRESETS

    return PRESETS
