"""Widget helpers the panes share: echo suppression, the text + log-slider field, the registry.

- :class:`Echo` marks the studio's own widget assignments, so their callbacks skip them.
- :class:`LogField` is a text box with the exact value and a log10 slider beside it, for
  values that span decades (motor constants, gains, the settling time).
- :class:`Panels` is the registry of one session's widgets that panes fill in as they
  build: every input by name (so the session records and applies inputs without knowing
  which pane owns them), every panel's message line, and the handles tools and tests read.
- :func:`input_widget` builds a plain input from its row of :mod:`robolab.inputs`.

Type checking: viser 1.1 defines a method between the getter of ``_GuiInputHandle.value``
and its ``@value.setter``, so mypy does not see the setter and reports the property as
read-only ("Property "value" defined in "_GuiInputHandle" is read-only" [misc]), although
assigning ``handle.value`` is viser's documented way to update a widget and works. In
robolab.app, ``# type: ignore[misc]`` marks such assignments, for this reason and no other.
"""

from __future__ import annotations

import contextlib
import io
import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, SupportsFloat, SupportsIndex

import numpy as np
import viser

from ..inputs import INPUTS, parse_number
from .format import fmt

__all__ = ["Echo", "LogField", "Panels", "empty_plot", "input_widget", "make_server"]


def make_server(
    host: str, port: int, *, label: str, brand_color: tuple[int, int, int]
) -> viser.ViserServer:
    """A viser server on ``host:port`` in robolab's theme: no share button (an internet
    tunnel), no logo, wide controls, ``brand_color``. viser's own banner (a localhost URL) is
    swallowed: the commands print robolab's addresses."""
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
    server.gui.configure_theme(
        show_share_button=False, show_logo=False, control_width="large", brand_color=brand_color
    )
    return server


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

    @classmethod
    def of(cls, gui: viser.GuiApi, key: str, initial: object, echo: Echo) -> LogField:
        """The field of input ``key`` as its row in :mod:`robolab.inputs` describes it."""
        row = INPUTS[key]
        assert row.exponents is not None, key
        return cls(
            gui,
            key,
            row.label,
            row.display_unit,
            str(initial),
            row.exponents,
            hint=row.hint,
            echo=echo,
        )

    def _position(self, text: object) -> float:
        # On the slider's 0.01 grid: a value the design rewrites on every frame (a designed
        # gain) moves the slider, and sends a message, only when the position does.
        x = parse_number(text)
        if isinstance(x, float) and math.isfinite(x) and x > 0:
            return round(float(min(max(math.log10(x), self.lo), self.hi)), 2)
        return self.lo

    @property
    def value(self) -> str:
        """The exact value (text)."""
        return self.text.value

    def set(self, text: str) -> None:
        """Show ``text`` in the box and move the slider to it, without echo callbacks."""
        with self._echo.suppressed():
            self.text.value = text  # type: ignore[misc]
            self.slider.value = self._position(text)  # type: ignore[misc]

    def set_text(self, text: str) -> None:
        """Show ``text`` in the box only (the slider follows at :meth:`slider_from_text`):
        a disabled field the design rewrites on every frame needs no slider message."""
        with self._echo.suppressed():
            self.text.value = text  # type: ignore[misc]

    def text_from_slider(self) -> str:
        """Copy the slider's position into the text box; return the new text."""
        pos = float(self.slider.value)
        # The slider's own number box accepts typed exponents; keep them on the track
        # (10**400 would overflow), and let a NaN through as "nan" for the panel message.
        text = "nan" if math.isnan(pos) else fmt(10.0 ** min(max(pos, self.lo), self.hi), 4)
        with self._echo.suppressed():
            self.text.value = text  # type: ignore[misc]
        return text

    def slider_from_text(self) -> str:
        """Move the slider to the typed value; return the text."""
        text = self.text.value
        pos = self._position(text)
        with self._echo.suppressed():
            self.slider.value = pos  # type: ignore[misc]
        return text

    @property
    def handles(self) -> tuple[Any, Any]:
        """The text box and the slider."""
        return (self.text, self.slider)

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


def input_widget(gui: viser.GuiApi, key: str, value: object, **kw: Any) -> Any:
    """A slider, dropdown or checkbox for input ``key``, from its row of the input table."""
    row = INPUTS[key]
    hint = kw.pop("hint", row.hint) or None
    label = kw.pop("label", row.label)
    if row.kind == "flag":
        return gui.add_checkbox(label, bool(value), hint=hint, **kw)
    if row.kind == "choice":
        opts = row.labels
        try:
            from ..inputs import label_of

            init = label_of(key, value)
        except KeyError:
            init = opts[0]
        return gui.add_dropdown(label, opts, initial_value=init, hint=hint, **kw)
    assert row.low is not None and row.high is not None and row.step is not None, key
    unit = f" [{row.display_unit}]" if row.display_unit else ""
    number = row.low
    # What float() takes (concrete types first: isinstance stops at the first match).
    if isinstance(
        value, (float, int, str, bytes, bytearray, memoryview, SupportsFloat, SupportsIndex)
    ):
        with contextlib.suppress(TypeError, ValueError):
            number = float(value)
    number = min(max(number, row.low), row.high) if math.isfinite(number) else row.low
    return gui.add_slider(f"{label}{unit}", row.low, row.high, row.step, number, hint=hint, **kw)


@dataclass
class Panels:
    """The registry of one session's widgets (panes add theirs as they build them)."""

    fields: dict[str, LogField] = field(default_factory=dict)
    """Text + log-slider inputs by input name."""
    inputs: dict[str, Any] = field(default_factory=dict)
    """Plain inputs (sliders, dropdowns, checkboxes) by input name."""
    messages: dict[str, Any] = field(default_factory=dict)
    """Each panel's message line ("robot", "arm", "target", "motor", "specs",
    "controller", "simulation", "result")."""
    handles: dict[str, Any] = field(default_factory=dict)
    """Other named handles (readouts, plots, buttons, folders) by name."""

    def __getattr__(self, name: str) -> Any:
        # Named handles read as attributes (panels.locus, panels.status): tools and tests
        # use the names the panes registered.
        handles = self.__dict__.get("handles", {})
        if name in handles:
            return handles[name]
        raise AttributeError(name)

    def add(self, name: str, handle: Any) -> Any:
        """Register ``handle`` under ``name``; returns it."""
        self.handles[name] = handle
        return handle

    def message(self, gui: viser.GuiApi, name: str) -> Any:
        """Add the (hidden) message line of panel ``name`` here."""
        h = gui.add_markdown("", visible=False)
        self.messages[name] = h
        return h

    def forget(self, keys: Any) -> None:
        """Drop inputs, fields and handles named in ``keys`` (their pane removed them)."""
        for k in keys:
            self.fields.pop(k, None)
            self.inputs.pop(k, None)
            self.handles.pop(k, None)


def empty_plot(series: tuple[Any, ...]) -> tuple[np.ndarray, ...]:
    """Placeholder data until the first frame: two samples, no NaN (an auto range needs
    numbers)."""
    return tuple(np.array([0.0, 1.0]) if i == 0 else np.zeros(2) for i in range(len(series)))
