"""The studio's panes: each region of a student's page is one module of the same shape.

A pane is built on the session's GUI (its widgets, registered in the session's
:class:`~robolab.app.widgets.Panels`), and then, for every frame the session's worker
computes:

1. ``view(frame, inputs, ctx) -> part``: a *pure* function (no viser) from the frame
   (:class:`robolab.app.model.Frame`), the inputs it was computed from and a small
   :class:`Context` to the pane's part: a frozen dataclass of exactly what the pane shows.
   Unit-testable, comparable, picklable.
2. ``push(part, previous)``: sends what differs from the part pushed last (``None`` the
   first time). All panes push inside one ``atomic()`` block, so a student sees one
   consistent frame.

The session owns the inputs, their version and the worker; it asks each pane in turn and
knows nothing pane-specific. Panes reach the session only through :class:`Host` (record an
input, apply settings, switch robot, report a bug). See ARCHITECTURE.md for the rooms.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

if TYPE_CHECKING:
    import viser

    from ...arm import Robot
    from ..model import Frame
    from ..widgets import Echo, Panels

__all__ = ["Context", "Host", "Pane", "changed"]


@dataclass(frozen=True)
class Context:
    """What a view may know besides the frame and the inputs."""

    frame_no: int
    """Number of this frame (frames pushed before it + 1)."""
    robot: Robot | None
    """The session's robot (None: no 3D robot)."""
    robot_drawn: bool
    """Whether the robot is drawn in 3D."""
    robot_error: str = ""
    """Why the robot could not be drawn, or empty."""


class Host(Protocol):
    """What a pane may ask of its session (implemented by :class:`robolab.app.session.Session`)."""

    target: Any
    """The client (``.gui``, ``.scene``, ``.atomic()``, ``.camera``)."""
    echo: Echo
    """Marks the studio's own widget assignments."""
    panels: Panels
    """The registry of every widget of the session."""

    @property
    def gui(self) -> viser.GuiApi:
        """The session's GUI."""

    def safe(self, fn: Callable[..., None], *, inline: bool = False) -> Callable[..., None]:
        """Wrap a widget callback so no exception reaches viser's log; ``inline``: it never
        blocks and runs where the browser's event arrives (:mod:`robolab.app.callbacks`)."""

    def record(self, key: str, value: Any) -> None:
        """Record the newest value of input ``key`` and wake the worker."""

    def set_quiet(self, key: str, value: Any, *, expect: Any = ...) -> bool:
        """Record ``value`` for ``key`` without a recomputation (designed gains); with
        ``expect``, only while ``key`` still holds ``expect``. Whether it was recorded."""

    def refresh(self) -> None:
        """Compute and push one more frame from the same inputs."""

    def values(self) -> dict[str, Any]:
        """A copy of the newest inputs."""

    def apply(self, settings: Mapping[str, Any]) -> None:
        """Set several inputs at once (a lesson step, "Show me", a preset)."""

    def switch_robot(self, name: str) -> None:
        """Show another catalogue robot."""

    def internal_error(self, where: str, exc: BaseException) -> None:
        """Keep and show an unexpected exception (a bug)."""

    def pane(self, key: str) -> Any:
        """Another pane of the session, by key (KeyError when absent)."""


class Pane(Protocol):
    """One region of the studio (see the module docstring)."""

    key: str
    """Name of the pane in the session ("specs", "motion", ...)."""

    def view(self, frame: Frame, inputs: Mapping[str, Any], ctx: Context) -> Any:
        """The pane's part of ``frame`` (pure)."""

    def push(self, part: Any, previous: Any | None) -> None:
        """Send ``part`` (only what differs from ``previous``)."""

    def close(self) -> None:
        """Stop what the pane runs (threads) and forget its widgets."""


def changed(part: Any, previous: Any | None, name: str) -> bool:
    """Whether field ``name`` of ``part`` differs from the previous part's (always True
    for the first part). Fields holding None mean "keep what is shown" and never count."""
    value = getattr(part, name)
    if value is None:
        return False
    if previous is None:
        return True
    old = getattr(previous, name)
    if old is value:
        return False
    try:
        return bool(old != value)
    except ValueError:  # numpy arrays: compare by identity above, else send
        return True
