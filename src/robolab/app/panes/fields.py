"""Wiring shared by the panes whose widgets are studio inputs (text fields, plain inputs)."""

from __future__ import annotations

from typing import Any

from ..callbacks import local_only
from ..format import message_md
from ..widgets import LogField, input_widget
from . import Host

__all__ = ["add_field", "add_input", "show_message"]


def add_field(host: Host, key: str, values: dict[str, Any]) -> LogField:
    """A text + log-slider field for input ``key``, registered and wired to the session."""
    f = LogField.of(host.gui, key, values.get(key), host.echo)
    host.panels.fields[key] = f
    # inline: recording a value never blocks (robolab.app.callbacks)
    f.text.on_update(host.safe(lambda _e: _from_field(host, f, True), inline=True))
    f.slider.on_update(host.safe(lambda _e: _from_field(host, f, False), inline=True))
    local_only(f.text)
    local_only(f.slider)
    return f


def _from_field(host: Host, f: LogField, from_text: bool) -> None:
    if host.echo.active:
        return
    host.record(f.key, f.slider_from_text() if from_text else f.text_from_slider())


def add_input(host: Host, key: str, values: dict[str, Any], **kw: Any) -> Any:
    """A slider, dropdown or checkbox for input ``key``, registered and wired to the session."""
    h = input_widget(host.gui, key, values.get(key), **kw)
    host.panels.inputs[key] = h

    def changed(_e: Any) -> None:
        if not host.echo.active:
            host.record(key, h.value)

    h.on_update(host.safe(changed, inline=True))
    local_only(h)
    return h


def show_message(handle: Any, message: str, previous: str | None) -> None:
    """Show (or hide) a panel's message line when it changed."""
    if previous is None or message != previous:
        handle.content = message_md(message)
        handle.visible = bool(message)
