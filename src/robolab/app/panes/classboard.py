"""The dashboard's Class panel: every student live, one s-plane, "Show this design".

Built beside an instructor's own studio session (:mod:`robolab.app.dashboard`). Its part is
made from the class's snapshots (:class:`robolab.classroom.Snapshot`, read from the class
directory twice a second), not from a frame: :func:`table_md` and :func:`splane_figure` are
pure, and :meth:`ClassBoard.update` pushes what changed. Names are the students' own text:
everything shown is escaped (a student called ``<script>`` is shown as that text).
"""

from __future__ import annotations

import html
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ...errors import RobolabError
from ..plots import FigureDict, region_trace

if TYPE_CHECKING:
    from ...classroom import Snapshot
    from . import Host

__all__ = ["PALETTE", "BoardPart", "ClassBoard", "board_part", "splane_figure", "table_md"]

PALETTE = (
    "#0072b2",
    "#e69f00",
    "#009e73",
    "#cc79a7",
    "#56b4e9",
    "#d55e00",
    "#000000",
    "#f0e442",
)
"""Per-student colours (Okabe-Ito, told apart under the common colour-vision deficiencies);
each student also has a marker symbol, so no one is told apart by colour alone."""
SYMBOLS = ("circle", "square", "diamond", "triangle-up", "cross", "x", "star", "pentagon")

NO_STUDENT = "(choose a student)"


def _esc(text: str) -> str:
    return html.escape(str(text), quote=True)


def _mark(ok: bool | None) -> str:
    return "–" if ok is None else ("✓" if ok else "✗")


def _gains(s: Snapshot) -> str:
    if s.gains is None:
        return "–"
    kp, kd, ki = s.gains
    parts = [f"{kp:.3g}"]
    if s.controller in ("PD", "PID"):
        parts.append(f"{kd:.3g}")
    if s.controller == "PID":
        parts.append(f"{ki:.3g}")
    return " / ".join(parts)


def _label(s: Snapshot) -> str:
    return s.name or s.session_key


def table_md(snaps: Sequence[Snapshot]) -> str:
    """The class as a Markdown table (escaped): who, where in which lesson, which design,
    met / not met."""
    live = [s for s in snaps if s.connected]
    gone = [s for s in snaps if not s.connected]
    head = f"**{len(live)} connected**" + (f", {len(gone)} left" if gone else "")
    if not snaps:
        return head + "\n\n<small>No student yet: they appear here as they open the studio.</small>"
    rows = [
        head,
        "",
        "| | student | lesson · step | checks | robot | ctrl | K_p / K_D / K_I | M_p | t_s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for s in snaps:
        lesson = f"{_esc(s.lesson_title or s.lesson_id)} · {s.step + 1}" if s.lesson_id else "–"
        rows.append(
            f"| {'●' if s.connected else '○'} | {_esc(_label(s))} | {lesson} | {s.checks_passed} "
            f"| {_esc(s.robot or '–')} | {_esc(s.controller or '–')} | {_gains(s)} "
            f"| {_mark(s.overshoot_met)} | {_mark(s.settling_met)} |"
        )
    return "\n".join(rows)


def _common_region(snaps: Sequence[Snapshot]) -> tuple[float, float] | None:
    regions = [s.spec_region for s in snaps if s.connected and s.spec_region is not None]
    if not regions:
        return None
    return max(set(regions), key=regions.count)


def splane_figure(snaps: Sequence[Snapshot]) -> FigureDict:
    """Every connected student's closed-loop poles in one s-plane, a colour and a marker per
    student, with the region of the spec most students have shaded."""
    live = [s for s in snaps if s.connected and s.poles]
    pts = [p for s in live for p in s.poles if math.isfinite(p[0]) and math.isfinite(p[1])]
    region = _common_region(snaps)
    ref = max([abs(x) for x, _y in pts] + [abs(y) for _x, y in pts] + [1.0])
    if region is not None:
        ref = max(ref, 2.0 * region[1])
    # The dominant poles matter: far electrical poles would squash the plot (clipped).
    near = sorted(abs(complex(*p)) for p in pts)
    if near:
        ref = min(ref, 10.0 * max(near[len(near) // 2], 1e-9))
    x0, x1, y1 = -1.2 * ref, 0.25 * ref, 1.2 * ref
    traces: list[dict[str, Any]] = []
    if region is not None:
        shaded = region_trace(
            region[0],
            region[1],
            x0,
            y1,
            name=f"spec (ζ ≥ {region[0]:.3g}, Re s ≤ {-region[1]:.3g})",
            fill="rgba(44,160,44,0.13)",
            line="rgba(44,160,44,0.55)",
            width=1,
        )
        if shaded is not None:
            traces.append(shaded)
    for i, s in enumerate(live):
        xs = [min(max(p[0], x0), x1) for p in s.poles]
        ys = [min(max(p[1], -y1), y1) for p in s.poles]
        traces.append(
            dict(
                type="scatter",
                x=xs,
                y=ys,
                mode="markers",
                marker=dict(
                    color=PALETTE[i % len(PALETTE)],
                    symbol=SYMBOLS[(i // len(PALETTE)) % len(SYMBOLS)],
                    size=10,
                    line=dict(width=1, color="white"),
                ),
                name=_esc(_label(s)),
                hovertemplate=f"{_esc(_label(s))}: %{{x:.3g}} %{{y:+.3g}}j<extra></extra>",
            )
        )
    layout = dict(
        title=dict(text="Everyone's closed-loop poles", font=dict(size=14)),
        margin=dict(l=55, r=10, t=36, b=60, autoexpand=False),
        xaxis=dict(title=dict(text="Re s  [1/s]"), range=[x0, x1], zeroline=True),
        yaxis=dict(title=dict(text="Im s  [rad/s]"), range=[-y1, y1], zeroline=True),
        showlegend=True,
        legend=dict(orientation="h", y=-0.15, x=0.0, yanchor="top", font=dict(size=10)),
        plot_bgcolor="white",
        paper_bgcolor="white",
    )
    return FigureDict(data=traces, layout=layout, config={"displaylogo": False})


@dataclass(frozen=True)
class BoardPart:
    """What the Class panel shows."""

    table: str
    """The class table (Markdown, escaped)."""
    figure: FigureDict
    """The class s-plane."""
    choices: tuple[str, ...]
    """Students offered by "Show this design" (labels)."""


def board_part(snaps: Sequence[Snapshot]) -> BoardPart:
    """The Class panel's part of the class's snapshots (pure)."""
    labels = tuple(dict.fromkeys(_label(s) for s in snaps if s.connected and s.design))
    return BoardPart(table_md(snaps), splane_figure(snaps), labels)


class ClassBoard:
    """The Class panel of one instructor tab."""

    key = "classboard"

    def __init__(self, host: Host, student_urls: Sequence[str] = ()) -> None:
        gui = host.gui
        self._host = host
        self._snaps: dict[str, Snapshot] = {}
        self._previous: BoardPart | None = None
        self.panel = gui.add_panel()
        with self.panel.add_tab("Class"):
            if student_urls:
                from ...classroom.qr import qr_svg

                url = student_urls[0]
                self.qr = gui.add_html(
                    f'<div style="text-align:center">{qr_svg(url, scale=3)}<br>'
                    f"<b>{_esc(url)}</b></div>"
                )
            self.message = gui.add_markdown("", visible=False)
            self.choose = gui.add_dropdown("Student", (NO_STUDENT,), initial_value=NO_STUDENT)
            self.show = gui.add_button("Show this design")
            self.table = gui.add_markdown(table_md(()))
            self.splane = gui.add_plotly(splane_figure(()), aspect=1.0)
        self.panel.dock_right()
        self.panel.set_width(460)
        self.show.on_click(host.safe(lambda _e: self.on_show()))

    def update(self, snaps: Sequence[Snapshot]) -> None:
        """Show the class as ``snaps`` says (called by the dashboard's poll thread)."""
        self._snaps = {s.session_key: s for s in snaps}
        part = board_part(snaps)
        prev = self._previous
        with self._host.target.atomic():
            if prev is None or part.table != prev.table:
                self.table.content = part.table
            if prev is None or part.figure.to_json() != prev.figure.to_json():
                self.splane.figure = part.figure
            if prev is None or part.choices != prev.choices:
                current = self.choose.value
                options = (NO_STUDENT, *part.choices)
                self.choose.options = options
                if current in options:
                    self.choose.value = current  # type: ignore[misc]
        self._previous = part

    def on_show(self) -> None:
        """Load the chosen student's design into this (the instructor's) studio; nothing
        changes on the student's page."""
        from ...classroom import Design
        from .share import apply_design

        label = str(self.choose.value)
        snap = next(
            (s for s in self._snaps.values() if _label(s) == label and s.connected and s.design),
            None,
        )
        if snap is None:
            self._say("choose a connected student first")
            return
        try:
            design = Design.from_json(snap.design)
            apply_design(self._host, design)
        except RobolabError as exc:
            self._say(f"cannot show {label}'s design: {exc}")
            return
        self._say("")

    def _say(self, text: str) -> None:
        self.message.content = f"⚠ {_esc(text)}" if text else ""
        self.message.visible = bool(text)
