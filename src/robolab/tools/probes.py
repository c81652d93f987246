"""What a simulated student drags, and how the value shown is read back from the plots.

A :class:`Probe` names one input of the studio page (found by its label, as a student finds
it), prepares it (e.g. switches the gains to manual first), and builds a :class:`Plan`: the
*candidates* -- the values this student may send, index 0 being the value the page started
with -- the order to send them in, and a decoder that reads, from a frame's plot data alone,
which candidate the page shows (never from counters or status text):

- ``overshoot`` (the spec slider "Overshoot M_p [%]"): the angle of the root locus's "desired
  poles" gives zeta, and M_p = exp(-pi zeta / sqrt(1 - zeta^2)) (176.13);
- ``Kp`` (a gain; "Gains" is switched to manual first): the "closed-loop poles (now)" against
  the roots of the characteristic polynomial D_K D_G + N_K N_G for each candidate gain,
  computed here from the plant the page shows (its motor boxes, structure and other gains);
- a motor constant (``R``, ``J_m``, ... : its text box): the "open-loop poles" against the
  roots of the plant's denominator for each candidate value;
- ``arm_target`` (a multi-joint robot's first joint-target slider): the position of the goal
  marker ``/arm/goal`` in the 3D scene against the forward kinematics of each candidate;
- ``arm_play`` (press the arm's Play): no edits; animation frames are the frames that pose
  ``/robot/...`` nodes.

Matching picks the nearest candidate and accepts it within a fraction of the smallest gap
between candidates, so figures rounded to ~4 significant digits (or sent as float32) still
decode to the right value.
"""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import msgspec
import numpy as np

from ..errors import RobolabError
from .wsclient import Changes, View, Widget

__all__ = [
    "INPUTS",
    "MOTOR_CONSTANTS",
    "LoadTestError",
    "Plan",
    "Probe",
    "StudentPage",
    "figure_traces",
    "make_probe",
    "nearest",
    "overshoot_from_poles",
    "set_distance",
    "trace_xy",
]

MOTOR_CONSTANTS = ("J_m", "J_l", "r", "B", "R", "L", "K_t", "K_b")
"""Motor text boxes a student can type into (labels "R [Ω]", "r", ...)."""
INPUTS = ("overshoot", "Kp", *MOTOR_CONSTANTS, "arm_target", "arm_play")
"""Names ``--input`` accepts."""

OVERSHOOT_LABEL = "Overshoot M_p [%]"
"""Label of the spec slider (the default input)."""
GOAL_NODE = "/arm/goal"
"""Scene node of the arm's goal marker."""
ROBOT_PREFIX = "/robot"
"""Scene nodes of the robot's joint frames."""
SWEEP = 300
"""Distinct values per sweep: at 20 edits/s a value comes back after 15 s."""
ACCEPT = 0.4
"""A decoded figure matches a candidate within this fraction of the smallest gap between two
candidates."""


class LoadTestError(RobolabError):
    """The studio page does not offer what the load test needs (a widget, a plot)."""


class StudentPage(Protocol):
    """What a probe may do with a student's page (:class:`robolab.tools.student.Student`)."""

    view: View
    """The page as last received."""

    def set(self, widget: Widget, value: Any) -> Awaitable[None]:
        """Send an edit, as the browser does."""
        ...

    def wait_for(
        self, what: str, pred: Callable[[View, Changes | None], bool], timeout: float
    ) -> Awaitable[None]:
        """Wait until ``pred(view, changes)`` holds (checked now with ``changes=None``, then
        after each frame with what it changed); LoadTestError naming ``what`` on timeout."""
        ...


@dataclass(frozen=True)
class Plan:
    """How one student drives one input and reads it back."""

    widget: Widget
    """The widget the edits go to."""
    candidates: tuple[Any, ...]
    """Values as sent (float for a slider, text for a text box); [0] is the starting value."""
    order: tuple[int, ...]
    """Candidate indices in sending order (a sawtooth, never 0, consecutive ones differ)."""
    decode: Callable[[View, Changes], int | None]
    """Candidate a frame shows, -1 when it shows no candidate, None when the frame did not
    touch the plot this probe reads."""


def figure_traces(json_str: str) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Scatter traces of a plotly figure JSON by name: (x, y) as float arrays (null -> NaN)."""
    try:
        fig = msgspec.json.decode(json_str)
    except msgspec.DecodeError:
        return {}
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    data = fig.get("data") if isinstance(fig, dict) else None
    for tr in data or ():
        if not isinstance(tr, dict) or "name" not in tr:
            continue
        try:
            x = np.array(tr.get("x") or [], dtype=float)
            y = np.array(tr.get("y") or [], dtype=float)
        except (TypeError, ValueError):
            continue
        if x.shape == y.shape and str(tr["name"]) not in out:
            out[str(tr["name"])] = (x, y)
    return out


class _Trace(msgspec.Struct):
    name: Any = msgspec.UNSET  # a trace without a name is passed over, one named null is not
    x: msgspec.Raw = msgspec.Raw(b"null")
    y: msgspec.Raw = msgspec.Raw(b"null")


class _Figure(msgspec.Struct):
    data: list[_Trace] | None = None


_FIGURE = msgspec.json.Decoder(_Figure)
_NUMBERS = msgspec.json.Decoder(list[float | None] | None)


def trace_xy(json_str: str, trace: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(x, y) of the first scatter trace named ``trace`` in a plotly figure JSON, as
    :func:`figure_traces` gives it, or None when the figure has no such trace.

    Only that trace's numbers are read: the others' coordinates are skipped as raw text. A
    studio's root locus arrives in every frame of a spec drag, and reading all of its traces
    was a fifth of the load test's own CPU with 30 students (py-spy ``--gil``), on the cores
    of the studio it measures. A figure this reader does not expect goes the general way."""
    try:
        fig = _FIGURE.decode(json_str)
        for tr in fig.data or ():
            if tr.name is msgspec.UNSET or str(tr.name) != trace:
                continue
            xs, ys = _NUMBERS.decode(tr.x) or [], _NUMBERS.decode(tr.y) or []
            if len(xs) != len(ys):
                break  # skipped for a later trace of that name: the general way does it
            return np.array(xs, dtype=float), np.array(ys, dtype=float)
        else:
            return None
    except (msgspec.DecodeError, msgspec.ValidationError):
        pass
    return figure_traces(json_str).get(trace)


def locus_points(view: View, ch: Changes | None, trace: str) -> np.ndarray | None:
    """Points (complex) of the plotly trace named ``trace`` if this frame updated it
    (``ch``; None: whatever the page shows now)."""
    uuids = ch.plot_uuids if ch is not None else view.widgets.keys()
    for uuid in uuids:
        w = view.widgets.get(uuid)
        if w is None or w.type != "GuiPlotlyMessage":
            continue
        s = w.props.get("_plotly_json_str")
        if not isinstance(s, str) or trace not in s:
            continue
        xy = trace_xy(s, trace)
        if xy is not None:
            x, y = xy
            ok = np.isfinite(x) & np.isfinite(y)
            return x[ok] + 1j * y[ok]
    return None


def overshoot_from_poles(poles: np.ndarray) -> float | None:
    """M_p [%] of the complex pair among ``poles`` (176.13), None without one."""
    pair = [p for p in poles if p.imag > 0 and p.real < 0]
    if not pair:
        return None
    p = pair[0]
    zeta = -p.real / abs(p)
    if not 0.0 < zeta < 1.0:
        return None
    return 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta * zeta))


def set_distance(table: np.ndarray, shown: np.ndarray) -> np.ndarray:
    """Distance of the point set ``shown`` to each row of ``table`` (candidates x points).

    Symmetric (every point of either set near one of the other), each point measured relative
    to its own size, with a floor for points at 0: so a stiff pole at -1e5 and a mechanical
    one at -2 count alike, and rounding to 4 significant digits is a distance of <= 5e-4.
    """
    if table.ndim != 2 or shown.size == 0 or table.shape[1] != shown.size:
        return np.full(table.shape[0], np.inf)
    floor = 1e-6 * max(float(np.max(np.abs(table))), 1e-300)
    diff = np.abs(table[:, :, None] - shown[None, None, :])  # (N, n, n)
    a = np.min(diff / np.maximum(np.abs(table), floor)[:, :, None], axis=2).max(axis=1)
    b = np.min(diff / np.maximum(np.abs(shown), floor)[None, None, :], axis=1).max(axis=1)
    return np.maximum(a, b)


def nearest(distances: np.ndarray, tolerance: float) -> int:
    """Index of the smallest distance if it is within ``tolerance``, else -1."""
    if distances.size == 0:
        return -1
    i = int(np.argmin(distances))
    return i if distances[i] <= tolerance else -1


def _min_gap(table: np.ndarray) -> float:
    """Smallest distance between two candidates' signatures (rows of ``table``)."""
    gaps = [float(np.min(np.delete(set_distance(table, row), i))) for i, row in enumerate(table)]
    return min(gaps) if gaps else math.inf


def _sawtooth(n: int, phase: int) -> tuple[int, ...]:
    """Candidate indices 1..n starting at ``phase``: each value comes back after n edits."""
    return tuple(1 + (phase + k) % n for k in range(n))


def _number(w: Widget, what: str) -> float:
    try:
        x = float(str(w.value).replace(",", "."))
    except (TypeError, ValueError):
        raise LoadTestError(f"{what} ({w.label!r}) holds {w.value!r}, not a number") from None
    if not math.isfinite(x):
        raise LoadTestError(f"{what} ({w.label!r}) holds {w.value!r}, not a finite number")
    return x


def _text_box(view: View, name: str) -> Widget:
    """The text box labelled ``name`` or ``name [unit]``."""
    for w in view.find_all(("GuiTextMessage",)):
        if w.label == name or w.label.startswith(name + " ["):
            return w
    raise LoadTestError(f"the page has no text box labelled {name!r} (or {name + ' [unit]'!r})")


def _widget(view: View, label: str, kind: str, types: Sequence[str]) -> Widget:
    w = view.find(label, types)
    if w is None:
        raise LoadTestError(f"the page has no {kind} labelled {label!r}")
    return w


def _geometric(v0: float, lo: float, hi: float, n: int, digits: int = 5) -> list[str]:
    """n texts of distinct values v0*lo .. v0*hi, geometric, ``digits`` significant digits,
    none equal to v0's text."""
    start = f"{v0:.{digits}g}"
    out: list[str] = []
    for f in np.geomspace(lo, hi, n):
        s = f"{v0 * f:.{digits}g}"
        if s != start and s not in out:
            out.append(s)
    return out


# -- the plant the page shows --------------------------------------------------------------


@dataclass(frozen=True)
class PagePlant:
    """The single-joint loop as the page's widgets describe it (SI units)."""

    motor: dict[str, float]
    """Motor constants J_m, J_l, r, B, R, L, K_t, K_b."""
    full: bool
    """Whether the full model with L is analysed (the "Full model" checkbox)."""
    controller: str
    """"P", "PD" or "PID" (the "Structure" dropdown)."""
    Kd: float
    """Derivative gain of the K_D box [V s/rad] (0 unless PD or PID)."""
    Ki: float
    """Integral gain of the K_I box [V/(rad s)] (0 unless PID)."""

    @classmethod
    def read(cls, view: View) -> PagePlant:
        """Read the motor boxes, the model checkbox, the structure and the other gains."""
        motor = {k: _number(_text_box(view, k), f"motor constant {k}") for k in MOTOR_CONSTANTS}
        full_box = next(
            (w for w in view.find_all(("GuiCheckboxMessage",)) if w.label.startswith("Full model")),
            None,
        )
        structure = _widget(view, "Structure", "dropdown", ("GuiDropdownMessage",))
        controller = str(structure.value)
        kd = _number(_text_box(view, "K_D"), "gain K_D") if controller in ("PD", "PID") else 0.0
        ki = _number(_text_box(view, "K_I"), "gain K_I") if controller == "PID" else 0.0
        return cls(motor, bool(full_box.value) if full_box else True, controller, kd, ki)

    def plant(self, **override: float) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of G(s) = theta_m/e_m, highest power first (176.1-176.8)."""
        m = {**self.motor, **override}
        J = m["J_m"] + m["r"] ** 2 * m["J_l"]
        c = m["R"] * m["B"] + m["K_t"] * m["K_b"]
        if not self.full:  # K_m / (s (T_m s + 1))
            return np.array([m["K_t"] / c]), np.array([J * m["R"] / c, 1.0, 0.0])
        if m["L"] == 0.0:
            return np.array([m["K_t"]]), np.array([J * m["R"], c, 0.0])
        return np.array([m["K_t"]]), np.array([J * m["L"], J * m["R"] + m["B"] * m["L"], c, 0.0])

    def controller_tf(self, Kp: float) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) of K(s) for proportional gain ``Kp`` (176.18-176.48)."""
        if self.controller == "PID":
            return np.array([self.Kd, Kp, self.Ki]), np.array([1.0, 0.0])
        return np.array([self.Kd, Kp]), np.array([1.0])

    def closed_loop_poles(self, Kp: float) -> np.ndarray:
        """Roots of D_K D_G + N_K N_G."""
        n_g, d_g = self.plant()
        n_k, d_k = self.controller_tf(Kp)
        return np.roots(np.polyadd(np.polymul(d_k, d_g), np.polymul(n_k, n_g)))

    def open_loop_poles(self, **override: float) -> np.ndarray:
        """Roots of D_K D_G (the plant's poles, and the PID's integrator)."""
        _n, d_g = self.plant(**override)
        _nk, d_k = self.controller_tf(1.0)
        return np.roots(np.polymul(d_k, d_g))


def _table(rows: list[np.ndarray]) -> np.ndarray:
    n = max(len(r) for r in rows)
    if any(len(r) != n for r in rows):
        raise LoadTestError("the candidates' poles differ in number (a degenerate plant)")
    return np.array([np.sort_complex(r) for r in rows])


def _pole_decoder(trace: str, table: np.ndarray) -> Callable[[View, Changes], int | None]:
    """Decoder of the candidate whose poles (a row of ``table``) the trace shows."""
    tol = ACCEPT * _min_gap(table)

    def decode(view: View, ch: Changes) -> int | None:
        pts = locus_points(view, ch, trace)
        if pts is None:
            return None
        return nearest(set_distance(table, pts), tol)

    return decode


# -- probes --------------------------------------------------------------------------------


class Probe:
    """One input of the page (see the module docstring). Subclasses fill :meth:`plan`."""

    name = ""
    """Key of ``--input``."""
    edits = True
    """False for a probe that sends no edits (arm_play)."""

    def describe(self) -> str:
        """What the student does, for the report."""
        return self.name

    async def prepare(self, page: StudentPage, timeout: float) -> None:
        """Put the page in the state the edits need (default: nothing)."""

    def plan(self, view: View, student: int, students: int) -> Plan:
        """Candidates, order (phase shifted per student) and decoder for this page."""
        raise NotImplementedError

    async def during(self, page: StudentPage, until: float, timeout: float) -> None:
        """What the student does through the window besides edits (default: nothing);
        ``until`` is the window's end on ``time.perf_counter``."""

    def is_push(self, ch: Changes) -> bool:
        """Whether a frame carries what this probe reads (a plot update, or a pose)."""
        return bool(ch.plot_uuids)

    def first_plot(self, view: View) -> bool:
        """Whether the page shows its first root locus (closed-loop poles drawn)."""
        pts = locus_points(view, None, "closed-loop poles (now)")
        return pts is not None and pts.size > 0


class OvershootProbe(Probe):
    """Drag the overshoot spec slider (read back from the desired poles' angle)."""

    name = "overshoot"

    def describe(self) -> str:
        return f"spec slider {OVERSHOOT_LABEL!r}"

    def plan(self, view: View, student: int, students: int) -> Plan:
        w = _widget(view, OVERSHOOT_LABEL, "slider", ("GuiSliderMessage",))
        v0 = _number(w, "the overshoot slider")
        step = float(w.props.get("step") or 0.1)
        lo = max(float(w.props.get("min", 0.0)), 2.0)
        k0 = math.ceil(lo / step - 1e-9)
        values: list[float] = []
        k = k0
        while len(values) < SWEEP and k * step <= float(w.props.get("max", 60.0)) - step:
            v = round(k * step, 6)
            if abs(v - v0) > 0.5 * step:
                values.append(v)
            k += 1
        if len(values) < 10:
            raise LoadTestError(f"the overshoot slider's range {w.props} leaves too few values")
        cands = np.array([v0, *values])
        tol = ACCEPT * step

        def decode(view: View, ch: Changes) -> int | None:
            pts = locus_points(view, ch, "desired poles")
            if pts is None:
                return None
            mp = overshoot_from_poles(pts)
            if mp is None:
                return -1
            return nearest(np.abs(cands - mp), tol)

        n = len(values)
        return Plan(w, (v0, *values), _sawtooth(n, student * n // max(students, 1)), decode)


class GainProbe(Probe):
    """Type K_p into its box after switching the gains to manual (closed-loop poles)."""

    name = "Kp"

    def describe(self) -> str:
        return "gain text box 'K_p' (Gains switched to manual)"

    async def prepare(self, page: StudentPage, timeout: float) -> None:
        mode = _widget(page.view, "Gains", "dropdown", ("GuiDropdownMessage",))
        options = [str(o) for o in mode.props.get("options", ())]
        manual = next((o for o in options if "manual" in o.lower()), None)
        if manual is None:
            raise LoadTestError(f"the Gains dropdown offers no manual mode ({options})")
        box = _text_box(page.view, "K_p")
        await page.set(mode, manual)
        await page.wait_for(
            "the K_p box to become editable after Gains = manual",
            lambda v, _ch: not v.widgets[box.uuid].props.get("disabled", False),
            timeout,
        )

    def plan(self, view: View, student: int, students: int) -> Plan:
        box = _text_box(view, "K_p")
        kp0 = _number(box, "gain K_p")
        if kp0 <= 0:
            raise LoadTestError(f"K_p is {kp0:g}: the sweep needs a positive starting gain")
        plant = PagePlant.read(view)
        texts = _geometric(kp0, 0.6, 1.8, 200)
        cands = [str(box.value), *texts]
        table = _table([plant.closed_loop_poles(float(t)) for t in cands])
        decode = _pole_decoder("closed-loop poles (now)", table)
        n = len(texts)
        return Plan(box, tuple(cands), _sawtooth(n, student * n // max(students, 1)), decode)


class MotorProbe(Probe):
    """Type a motor constant into its box (read back from the open-loop poles)."""

    def __init__(self, name: str) -> None:
        self.name = name

    def describe(self) -> str:
        return f"motor text box {self.name!r}"

    def plan(self, view: View, student: int, students: int) -> Plan:
        box = _text_box(view, self.name)
        v0 = _number(box, f"motor constant {self.name}")
        if v0 <= 0:
            raise LoadTestError(
                f"motor constant {self.name} is {v0:g} in this preset: the sweep scales a "
                "nonzero value (choose another constant, e.g. R)"
            )
        plant = PagePlant.read(view)
        lo, hi = (0.5, 1.0) if self.name == "r" else (0.7, 1.4)  # r must stay <= 1
        texts = _geometric(v0, lo, hi, 200)
        cands = [str(box.value), *texts]
        table = _table([plant.open_loop_poles(**{self.name: float(t)}) for t in cands])
        decode = _pole_decoder("open-loop poles", table)
        n = len(texts)
        return Plan(box, tuple(cands), _sawtooth(n, student * n // max(students, 1)), decode)


def _page_robot(view: View) -> Any:
    """The robot the page shows (its Robot dropdown), loaded with robolab.arm."""
    from ..arm import load_robot

    w = view.find("Robot", ("GuiDropdownMessage",))
    if w is None or not w.value:
        raise LoadTestError("the page has no Robot dropdown: which robot does it show?")
    robot = load_robot(str(w.value))
    if robot.nv < 2:
        raise LoadTestError(
            f"the page shows {robot.name!r} ({robot.nv} joint): arm inputs need a multi-joint "
            "robot (robolab serve --robot planar_2r)"
        )
    return robot


def _target_slider(view: View, robot: Any, j: int) -> Widget:
    unit = "m" if robot.joint_kinds[j] == "prismatic" else "°"
    return _widget(view, f"{robot.joint_names[j]} [{unit}]", "slider", ("GuiSliderMessage",))


class ArmTargetProbe(Probe):
    """Drag the first joint-target slider of the arm (read back from the goal marker)."""

    name = "arm_target"

    def describe(self) -> str:
        return "the arm's first joint-target slider (goal marker /arm/goal)"

    async def prepare(self, page: StudentPage, timeout: float) -> None:
        await page.wait_for(
            f"the goal marker {GOAL_NODE}",
            lambda v, _ch: "position" in v.nodes.get(GOAL_NODE, {}),
            timeout,
        )

    def plan(self, view: View, student: int, students: int) -> Plan:
        from ..arm import ee_pose

        robot = _page_robot(view)
        sliders = [_target_slider(view, robot, j) for j in range(robot.nv)]
        w = sliders[0]
        prismatic = robot.joint_kinds[0] == "prismatic"
        factor = 1.0 if prismatic else math.pi / 180.0
        v0 = _number(w, "the joint target")
        lo, hi = float(w.props["min"]), float(w.props["max"])
        step = float(w.props.get("step") or 0.5)
        span = hi - lo
        gap = max(step, step * math.ceil(0.8 * span / SWEEP / step))
        values: list[float] = []
        v = lo + 0.1 * span
        while v <= hi - 0.1 * span and len(values) < SWEEP:
            r = round(round(v / step) * step, 6)
            if abs(r - v0) > 0.5 * step and r not in values:
                values.append(r)
            v += gap
        others = np.array([_number(s, "a joint target") for s in sliders], dtype=float)
        kinds = np.array([k == "prismatic" for k in robot.joint_kinds])
        theta0 = np.where(kinds, others, others * math.pi / 180.0)
        rows = []
        for c in (v0, *values):
            th = theta0.copy()
            th[0] = c * factor
            rows.append(np.asarray(ee_pose(robot, th).translation, dtype=float))
        table = np.array(rows)
        dists = np.linalg.norm(table[:, None, :] - table[None, :, :], axis=2)
        np.fill_diagonal(dists, np.inf)
        tol = ACCEPT * float(dists.min())

        def decode(view: View, ch: Changes) -> int | None:
            if "position" not in ch.nodes.get(GOAL_NODE, set()):
                return None
            p = np.asarray(view.nodes[GOAL_NODE]["position"], dtype=float)
            return nearest(np.linalg.norm(table - p, axis=1), tol)

        n = len(values)
        return Plan(w, (v0, *values), _sawtooth(n, student * n // max(students, 1)), decode)

    def is_push(self, ch: Changes) -> bool:
        return bool(ch.plot_uuids) or "position" in ch.nodes.get(GOAL_NODE, set())


class ArmPlayProbe(Probe):
    """Press the arm's Play (longest move time) and count animation frames."""

    name = "arm_play"
    edits = False

    def __init__(self) -> None:
        self._buttons: dict[int, tuple[Widget, Widget, float, float]] = {}

    def describe(self) -> str:
        return "the arm's Play button (animation frames = poses of /robot/... nodes)"

    async def prepare(self, page: StudentPage, timeout: float) -> None:
        _page_robot(page.view)
        move = page.view.find("Move time [s]", ("GuiSliderMessage",))
        seconds = 10.0
        if move is not None:  # the longest move keeps the arm moving
            seconds = float(move.props.get("max", seconds))
            await page.set(move, seconds)
        play = _widget(page.view, "Play", "button", ("GuiButtonMessage",))
        reset = _widget(page.view, "Reset", "button", ("GuiButtonMessage",))
        await self._play(page, play, timeout)
        self._buttons[id(page)] = (play, reset, seconds, time.perf_counter())

    async def _play(self, page: StudentPage, play: Widget, timeout: float) -> None:
        await page.set(play, True)
        await page.wait_for(
            "the arm to move after Play",
            lambda _v, ch: ch is not None and ch.poses(ROBOT_PREFIX) > 0,
            timeout,
        )

    async def during(self, page: StudentPage, until: float, timeout: float) -> None:
        """Play the move again (Reset, then Play) just before it ends, until ``until``: a
        finished move holds still and sends no more frames."""
        play, reset, seconds, started = self._buttons[id(page)]
        while True:
            again = started + seconds - 1.0
            if again >= until:
                return
            await asyncio.sleep(max(0.0, again - time.perf_counter()))
            # viser runs button callbacks on a thread pool, in any order: Play only once the
            # studio shows the Reset took (its Play button says "Play" again), or it would
            # toggle the reset arm into pause.
            await page.set(reset, True)
            await page.wait_for(
                "the Play button after Reset",
                lambda v, _ch: v.widgets[play.uuid].label == "Play",
                timeout,
            )
            await self._play(page, play, timeout)
            started = time.perf_counter()

    def is_push(self, ch: Changes) -> bool:
        return ch.poses(ROBOT_PREFIX) > 0


def make_probe(name: str) -> Probe:
    """The probe of ``--input name``; LoadTestError for a name not in :data:`INPUTS`."""
    if name == "overshoot":
        return OvershootProbe()
    if name == "Kp":
        return GainProbe()
    if name in MOTOR_CONSTANTS:
        return MotorProbe(name)
    if name == "arm_target":
        return ArmTargetProbe()
    if name == "arm_play":
        return ArmPlayProbe()
    raise LoadTestError(f"--input must be one of {', '.join(INPUTS)} (got {name!r})")
