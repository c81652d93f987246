"""The live arm: one student's 1 kHz simulation, animated at ~30 frames per second.

An :class:`ArmRunner` is a daemon thread per session that owns a
:class:`robolab.arm.Simulator` (so the simulator, which is not thread-safe, has exactly one
user). While playing, each tick (every 1/:data:`FPS` s) advances the simulation by the
wall-clock time elapsed times the playback speed -- about 33 steps of 1 ms -- and hands a
:class:`Tick` (the configuration, errors, end-effector position, manipulability) to a
*sink*, which pushes it to the browser inside one ``atomic()`` block. The sink is the
arm pane's (:class:`robolab.app.panes.arm.ArmPane`); tests may pass their own.

Threads meet here: GUI callbacks and the session's worker call :meth:`submit`, :meth:`play`,
:meth:`pause` and :meth:`reset` from other threads. They only store the newest request under
the runner's condition and wake it; the runner applies them at its next tick, so a burst of
slider events costs one re-plan, and a slow student cannot stall another one's animation
(each runner has its own thread; nothing is shared but the read-only robot model).

A new plan re-plans the move from wherever the arm is (position and velocity kept), in a new
simulator (the controller kind, drives or reference may all change). Reset puts the arm at
the plan's start (home) with time 0: Play then runs exactly the preview of
:func:`robolab.app.arm_preview.compute_arm`. Divergence (``Trajectory.failure``) stops the
animation with the simulator's message; only Reset continues.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..errors import RobolabError
from .arm_plan import ArmPlan, build_reference, ee_pose_of
from .arm_preview import chart_columns, error_labels, manipulability_along

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = ["FPS", "ArmRunner", "Sink", "Tick"]

_log = logging.getLogger("robolab.app")

FPS = 30.0
"""Animation frames per second pushed while playing."""
MAX_STEPS_PER_TICK = 200
"""Simulation steps per tick at most: an overloaded machine slows the arm down instead of
falling ever further behind."""
PLOT_EVERY = 20
"""Simulation steps per sample of the tracking-error chart (20 ms)."""
CHART_EVERY = 6
"""Animation frames per chart update while playing (5 per second)."""
TRAIL_EVERY_TICKS = 3
"""Animation frames per end-effector trail update while playing (10 per second)."""
PLOT_WINDOW = 8.0
"""Seconds of tracking error kept in the chart."""
READOUT_EVERY = 6
"""Animation frames per refresh of the readouts computed from the pose (manipulability of a
joint-space controller, effective inertia): 5 per second."""
TRAIL_EVERY = 30
"""Simulation steps per point of the end-effector trail."""


@dataclass(frozen=True)
class Tick:
    """What one animation frame shows."""

    t: float
    """Simulated time since Reset [s]."""
    theta: np.ndarray
    """Joint coordinates [rad or m]."""
    error: np.ndarray
    """Latest tracking error (joint [rad] or Cartesian [m, rad])."""
    manipulability: float
    """Manipulability of the task Jacobian at theta."""
    near_singular: bool
    """True below the robot's singularity warning level."""
    playing: bool
    """Whether the animation runs."""
    chart: tuple[np.ndarray, ...] | None = None
    """New tracking-error chart data (t [s], e_1, ... [mrad or mm]) when it is due this tick,
    else None."""
    trail: np.ndarray | None = None
    """New end-effector trail points when it changed this tick, else None."""
    warnings: tuple[str, ...] = ()
    """New warnings of the simulation since the last tick."""
    failure: str = ""
    """The divergence message once the run failed (the animation has stopped)."""
    labels: tuple[str, ...] = ()
    """Labels of the error columns of :attr:`chart`."""
    desired: np.ndarray | None = None
    """New planned end-effector path when a plan was applied this tick, else None."""
    effective_inertia: np.ndarray | None = field(default=None, repr=False)
    """D_ii(theta) + N^2 J_m per joint [kg m^2] (every few ticks), else None."""


class Sink(Protocol):
    """Where ticks go (the session implements it)."""

    def push_tick(self, tick: Tick) -> None:
        """Show one frame (called on the runner's thread)."""


class ArmRunner:
    """A session's live arm simulation thread (see the module docstring)."""

    def __init__(self, sink: Sink, *, name: str = "robolab-arm") -> None:
        self._sink = sink
        self._cond = threading.Condition()
        self._plan: ArmPlan | None = None
        self._pending_plan: ArmPlan | None = None
        self._pending_reset = False
        self._refresh = False
        self._busy = False
        self._playing = False
        self._closed = False
        self._failure = ""
        self._sim: Any = None
        self._t_base = 0.0
        self._t_shown = 0.0
        self._fresh = True
        self._frames = 0
        self._ticks_since_inertia = 0
        self._tick_no = 0
        self._w = math.nan
        self._chart_t: list[float] = []
        self._chart_e: list[np.ndarray] = []
        self._labels: tuple[str, ...] = ()
        self._trail: list[np.ndarray] = []
        self._pending_warnings: list[str] = []
        self._desired: np.ndarray | None = None
        self._law_warnings: set[str] = set()
        self.internal_errors: list[str] = []
        """Unexpected exceptions on the runner thread (a bug; the session shows them)."""
        self.on_state: Callable[[bool, str], None] | None = None
        """Called with (playing, failure) when either changes (for button labels)."""
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    # -- state ----------------------------------------------------------------------------

    @property
    def frames(self) -> int:
        """Animation frames pushed so far."""
        with self._cond:
            return self._frames

    @property
    def playing(self) -> bool:
        """Whether the animation runs."""
        with self._cond:
            return self._playing

    @property
    def failure(self) -> str:
        """The divergence message, or empty."""
        with self._cond:
            return self._failure

    @property
    def fresh(self) -> bool:
        """True after Reset until the first simulated step (the chart shows the preview)."""
        with self._cond:
            return self._fresh

    @property
    def plan(self) -> ArmPlan | None:
        """The plan in force (the newest submitted once applied)."""
        with self._cond:
            return self._pending_plan or self._plan

    @property
    def t(self) -> float:
        """Simulated time since Reset [s] (as of the last tick)."""
        with self._cond:
            return self._t_shown

    def wait_time(self, t: float, timeout: float = 30.0) -> bool:
        """Block until the simulated time reached ``t`` [s] or the run stopped; False on
        timeout."""
        with self._cond:
            return self._cond.wait_for(
                lambda: self._closed or self._t_shown >= t or not self._playing, timeout
            )

    @property
    def alive(self) -> bool:
        """Whether the runner thread runs."""
        return self._thread.is_alive()

    def idle(self, timeout: float = 10.0) -> bool:
        """Block until no plan, reset or refresh is pending and no frame is being pushed
        (or closed); False on timeout. While playing, frames keep coming: this only says that
        the requests so far have been applied and shown."""
        with self._cond:
            return self._cond.wait_for(lambda: self._closed or self._settled(), timeout)

    def wait_paused(self, timeout: float = 10.0) -> bool:
        """Block until the animation is paused and its last frame has been pushed: the pose
        the sink got last is where the arm stands until Play (or a new plan, or Reset).

        A Pause that lands while a tick is simulating lets that tick finish and push its pose,
        then one more frame (chart, trail, readout) follows; this waits for both. False on
        timeout. Unlike :meth:`idle`, it does not return while the arm is still playing (a
        Pause click may reach the server later than the caller expects on a busy machine).
        """
        with self._cond:
            return self._cond.wait_for(
                lambda: self._closed or (not self._playing and self._settled()), timeout
            )

    def _settled(self) -> bool:
        # Called with self._cond held.
        return (
            self._pending_plan is None
            and not self._pending_reset
            and not self._refresh
            and not self._busy
        )

    def wait_frames(self, n: int, timeout: float = 30.0) -> bool:
        """Block until at least ``n`` frames were pushed in total; False on timeout."""
        with self._cond:
            return self._cond.wait_for(lambda: self._closed or self._frames >= n, timeout)

    # -- requests (any thread) ------------------------------------------------------------

    def submit(self, plan: ArmPlan) -> None:
        """Follow ``plan`` from the next tick on (re-planned from the current state)."""
        with self._cond:
            if self._closed:
                return
            self._pending_plan = plan
            self._cond.notify_all()

    def play(self) -> bool:
        """Start the animation; False when it cannot run (no plan, failed: Reset first)."""
        with self._cond:
            if self._closed or self._failure or (self._plan is None and not self._pending_plan):
                return False
            changed = not self._playing
            self._playing = True
            self._cond.notify_all()
        if changed:
            self._state_changed()
        return True

    def pause(self) -> None:
        """Stop the animation (the arm stays where it is)."""
        with self._cond:
            changed = self._playing
            self._playing = False
            self._refresh = changed  # one more frame shows the final chart and trail
            self._cond.notify_all()
        if changed:
            self._state_changed()

    def toggle(self) -> bool:
        """Play if paused, pause if playing; returns the new state."""
        if self.playing:
            self.pause()
            return False
        return self.play()

    def reset(self) -> None:
        """Back to the start (home), time 0, paused; clears a divergence."""
        with self._cond:
            self._pending_reset = True
            was = self._playing
            self._playing = False
            self._cond.notify_all()
        if was:
            self._state_changed()

    def close(self) -> None:
        """Stop the thread (the tab closed). Idempotent."""
        with self._cond:
            self._closed = True
            self._playing = False
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    def _state_changed(self) -> None:
        cb = self.on_state
        if cb is not None:
            try:
                cb(self.playing, self.failure)
            except Exception as exc:  # the page may be gone
                _log.debug("robolab arm: state callback failed: %s", exc)

    # -- thread ---------------------------------------------------------------------------

    def _loop(self) -> None:
        period = 1.0 / FPS
        last = time.monotonic()
        deadline = last
        carry = 0.0
        while True:
            with self._cond:
                if not self._playing:
                    self._cond.wait_for(
                        lambda: (
                            self._closed
                            or self._playing
                            or self._refresh
                            or self._pending_plan is not None
                            or self._pending_reset
                        )
                    )
                    self._refresh = False
                    last = deadline = time.monotonic()
                    carry = 0.0
                else:
                    left = deadline - time.monotonic()
                    if left > 0:  # a plan or a reset may wake us earlier: that is fine
                        self._cond.wait(left)
                if self._closed:
                    self._cond.notify_all()
                    return
                plan = self._pending_plan
                reset = self._pending_reset
                self._pending_plan = None
                self._pending_reset = False
                playing = self._playing
                if not playing:
                    # A Pause during the wait above: this frame is the refresh it asked for.
                    self._refresh = False
                self._busy = True
            now = time.monotonic()
            elapsed = 0.0
            if playing:
                # Simulated time follows the wall clock; ticks keep a fixed 1/FPS cadence
                # (a late tick does not delay the next ones, a very late one skips ahead).
                elapsed, last = now - last, now
                if now >= deadline:
                    deadline += period
                    if deadline < now:
                        deadline = now + period
            try:
                tick = self._step(plan, reset, playing, elapsed, carry)
                if playing:
                    carry = tick[1]
                if tick[0] is not None:
                    self._sink.push_tick(tick[0])
            except Exception as exc:
                import traceback

                self.internal_errors.append("".join(traceback.format_exception(exc)))
                _log.error("robolab arm runner: internal error: %s", exc)
                with self._cond:
                    self._playing = False
                    self._failure = f"internal error: {exc} (please report it)"
                self._state_changed()
            with self._cond:
                self._busy = False
                self._frames += 1
                if self._sim is not None:
                    self._t_shown = self._t_base + self._sim.t
                self._cond.notify_all()

    def _stop(self, failure: str) -> None:
        """Stop the animation and show ``failure`` (called on the runner's thread)."""
        with self._cond:
            self._failure = failure
            self._playing = False
        self._state_changed()

    def _new_sim(self, plan: ArmPlan, theta: np.ndarray, v: np.ndarray | None) -> None:
        from ..arm import Simulator

        ref = build_reference(plan, theta, 0.0)
        self._sim = Simulator(
            plan.robot,
            plan.controller,
            ref,
            drives=plan.drives,
            theta0=theta,
            v0=v,
        )
        self._labels = error_labels(plan.kind, self._sim.law.labels)
        # Design notes of the law are shown with the preview; ticks carry run events only.
        self._law_warnings = set(self._sim.law.warnings)
        from ..arm import ee_path

        self._desired = ee_path(plan.robot, ref, np.linspace(0.0, plan.move_time, 60))

    def _step(
        self, plan: ArmPlan | None, reset: bool, playing: bool, elapsed: float, carry: float
    ) -> tuple[Tick | None, float]:
        chart_changed = False
        if plan is not None:
            old = self._plan
            self._plan = plan
            if self._sim is None or old is None or old.robot is not plan.robot or reset:
                reset = True
            elif not self._failure:
                if _same_motion(old, plan):
                    pass  # only the playback speed changed
                else:
                    st, t_old = self._sim.state, self._sim.t
                    try:
                        self._new_sim(plan, st.q, st.qd)
                    except RobolabError as exc:
                        # the law is designed again at the current configuration (independent
                        # joint gains from D_ii(theta)); if that fails, say so and stop
                        self._stop(f"cannot continue from this configuration: {exc}")
                    else:
                        self._t_base += t_old
        if reset and self._plan is not None:
            self._t_base = 0.0
            self._new_sim(self._plan, self._plan.start.copy(), None)
            with self._cond:
                had_failure = bool(self._failure)
                self._failure = ""
                self._fresh = True
            self._chart_t, self._chart_e, self._trail = [], [], []
            chart_changed = True
            if had_failure:
                self._state_changed()
        if self._sim is None or self._plan is None:
            return None, 0.0
        sim = self._sim
        plan_now = self._plan
        new_carry = carry
        failure = ""
        if playing and not self._failure:
            want = elapsed * plan_now.speed / sim.dt + carry
            n = int(min(max(want, 0.0), MAX_STEPS_PER_TICK))
            new_carry = min(want - n, 1.0) if n < MAX_STEPS_PER_TICK else 0.0
            if n > 0:
                chunk = sim.step(n)
                with self._cond:
                    self._fresh = False
                self._pending_warnings += [w for w in chunk.warnings if w not in self._law_warnings]
                self._record(chunk, plan_now.robot)
                chart_changed = True
                if chunk.failure is not None:
                    failure = str(chunk.failure)
                    self._stop(failure)
        st = sim.state
        thr = plan_now.robot.info.singularity_warning
        self._ticks_since_inertia += 1
        readout_due = self._ticks_since_inertia >= READOUT_EVERY or reset or plan is not None
        if st.manipulability is not None:
            w = float(st.manipulability)  # the Cartesian law computes it every step anyway
        elif readout_due or not playing or not math.isfinite(self._w):
            w = float(manipulability_along(plan_now.robot, st.q[None])[0])
        else:
            w = self._w  # joint-space control: refreshed with the readouts (an SVD each)
        self._w = w
        inertia = None
        if readout_due:
            from ..arm import effective_inertia

            self._ticks_since_inertia = 0
            if np.all(np.isfinite(st.q)):
                inertia = effective_inertia(plan_now.robot, st.q, plan_now.drives)
        warnings = tuple(self._pending_warnings)
        self._pending_warnings = []
        desired, self._desired = self._desired, None
        self._tick_no += 1
        # The chart and trail are the heavy parts of a frame (hundreds of samples): they
        # go out at CHART_EVERY and TRAIL_EVERY_TICKS, and whenever the animation stops.
        still = not self.playing
        send_chart = still or (chart_changed and self._tick_no % CHART_EVERY == 0)
        send_trail = still or (chart_changed and self._tick_no % TRAIL_EVERY_TICKS == 0)
        chart = self._chart() if send_chart and not self.fresh else None
        tick = Tick(
            t=self._t_base + sim.t,
            theta=st.q,
            error=st.error,
            manipulability=w,
            near_singular=w < thr,
            playing=self.playing,
            chart=chart,
            trail=np.array(self._trail) if send_trail or reset else None,
            warnings=warnings,
            failure=failure or self.failure,
            labels=self._labels,
            desired=desired,
            effective_inertia=inertia,
        )
        return tick, new_carry

    def _record(self, chunk: Any, robot: Robot) -> None:
        n = len(chunk)
        if n == 0:
            return
        t0 = self._t_base
        k0 = round(float(chunk.t[0]) / chunk.dt)
        # Keep samples on a fixed grid (every PLOT_EVERY-th simulation step).
        first = (-k0) % PLOT_EVERY
        for i in range(first, n, PLOT_EVERY):
            self._chart_t.append(t0 + float(chunk.t[i]))
            self._chart_e.append(np.asarray(chunk.errors[i], dtype=float))
        cut = self._chart_t[-1] - PLOT_WINDOW if self._chart_t else 0.0
        drop = 0
        while drop < len(self._chart_t) and self._chart_t[drop] < cut:
            drop += 1
        if drop:
            del self._chart_t[:drop]
            del self._chart_e[:drop]
        first = (-k0) % TRAIL_EVERY
        if first < n:
            for i in range(first, n, TRAIL_EVERY):
                if np.all(np.isfinite(chunk.q[i])):
                    self._trail.append(ee_pose_of(robot, chunk.q[i])[0])
            from .scene import TRAIL_POINTS

            if len(self._trail) > TRAIL_POINTS:
                del self._trail[: len(self._trail) - TRAIL_POINTS]

    def _chart(self) -> tuple[np.ndarray, ...] | None:
        if len(self._chart_t) < 3:
            return None
        t = np.array(self._chart_t)
        E = np.array(self._chart_e)
        if E.ndim != 2:
            return None
        return chart_columns(t, E)


def _same_motion(a: ArmPlan, b: ArmPlan) -> bool:
    """Whether two plans differ at most in the playback speed."""
    return (
        a.robot is b.robot
        and a.kind == b.kind
        and a.controller == b.controller
        and a.drives == b.drives
        and a.path == b.path
        and a.move_time == b.move_time
        and np.array_equal(a.theta_goal, b.theta_goal)
        and np.array_equal(a.p_goal, b.p_goal)
        and np.array_equal(a.R_goal, b.R_goal)
    )
