"""Putting a pane's part on the wire: the few places robolab goes past viser's setters.

viser 1.1's ``GuiUplotHandle.data`` setter casts every series to float64 numpy (8 bytes per
sample, sent raw and uncompressed); :func:`set_uplot` sends the compact form of
:mod:`robolab.app.wire` (float32 arrays, lists with None for gaps) as it is. It sets the
handle's stored props and queues the same ``GuiUpdateMessage`` the setter would, so the
handle reads back what the browser got. Checked against viser 1.1.1 (pinned <1.2).
"""

from __future__ import annotations

from typing import Any

__all__ = ["set_if_changed", "set_uplot"]


def set_uplot(handle: Any, data: tuple[Any, ...]) -> None:
    """Show ``data`` (x, series...) in a uPlot chart without viser's float64 cast."""
    impl = handle._impl
    if impl.removed:
        return
    impl.props.data = data
    handle._queue_update("data", data)


def set_if_changed(handle: Any, name: str, value: Any) -> bool:
    """Assign ``handle.<name> = value`` unless it already holds ``value``; True if sent.

    viser skips equal hashable props itself; this also skips the setter's work (and the
    property lookups) for the common case of an unchanged readout.
    """
    if getattr(handle, name) == value:
        return False
    setattr(handle, name, value)
    return True
