"""The live arm: one student's 1 kHz simulation, animated at ~30 frames per second.

An :class:`ArmRunner` is a session's arm: it owns a :class:`robolab.arm.Simulator`. While
playing, each tick (every 1/:data:`FPS` s) advances the simulation by the wall-clock time
elapsed times the playback speed -- about 33 steps of 1 ms -- and hands a :class:`Tick` (the
configuration, errors, end-effector position, manipulability) to a *sink*, which pushes it
to the browser inside one ``atomic()`` block. The sink is the arm pane's
(:class:`robolab.app.panes.arm.ArmPane`); tests may pass their own.

The ticks of every runner of a process are run by one shared :class:`_Ticker`: a small pool
of daemon threads (:data:`TICKER_THREADS`, more while ticks are late because a slow tick
holds a thread, up to :data:`TICKER_MAX_THREADS`) taking the runner whose tick is due next
from a queue. Fifteen threads each waking 30 times a second convoy on the interpreter lock
(measured with 15 runners: 0.67 ms CPU per frame against 0.48-0.54 ms for one thread ticking
them all; in a 30-student load test the slowest arm fell to 10 fps in 2 of 3 runs with a
thread per arm, 21-23 fps with the pool); a pool keeps the guarantees of a thread per
runner: a runner is queued at most once and ticked by one thread at a time (so the simulator, which
is not thread-safe, has exactly one user), and one student's slow tick (a re-plan, a long
chunk) occupies one pool thread while the others serve everyone else.

Threads meet here: GUI callbacks and the session's worker call :meth:`submit`, :meth:`play`,
:meth:`pause` and :meth:`reset` from other threads. They only store the newest request under
the runner's condition and queue it; the runner applies them at its next tick, so a burst of
slider events costs one re-plan (nothing is shared between runners but the read-only robot
model).

A new plan re-plans the move from wherever the arm is (position and velocity kept), in a new
simulator (the controller kind, drives or reference may all change). Reset puts the arm at
the plan's start (home) with time 0: Play then runs exactly the preview of
:func:`robolab.app.arm_preview.compute_arm`. Divergence (``Trajectory.failure``) stops the
animation with the simulator's message; only Reset continues.

The simulator runs a little ahead of the frame shown (:class:`_Track`): a tick that needs
steps not simulated yet simulates at least :data:`AHEAD_STEPS` of them in one
``Simulator.step`` call (a chunk costs a fixed ~0.1 ms besides its steps, so fewer, longer
chunks cost less per frame) and the frames show its samples; warnings are released when the
animation reaches the step of their event. A run from the plan's start keeps its samples (up
to :data:`REPLAY_BYTES`): Reset then Play of the same motion replays them instead of
simulating the move again -- the same simulation, sample for sample -- and continues the
simulator where it stopped. A re-plan from mid-motion starts a new simulator at the shown
sample's state.
"""

from __future__ import annotations

import bisect
import heapq
import itertools
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from ..errors import RobolabError
from .arm_plan import ArmPlan, build_reference, ee_pose_of
from .arm_preview import chart_columns, error_labels, manipulability_along
from .threadname import set_native_name

if TYPE_CHECKING:
    from ..arm import Robot

__all__ = [
    "FPS",
    "TICKER_MAX_THREADS",
    "TICKER_SLOW_TICK",
    "TICKER_THREADS",
    "ArmRunner",
    "Sink",
    "Tick",
]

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
AHEAD_STEPS = 150
"""Simulation steps per ``Simulator.step`` call at least (the simulator runs up to this far
ahead of the frame shown: 0.15 s at 1 kHz)."""
TICKER_THREADS = 2
"""Threads ticking the arms of a process (one may be held by a slow tick)."""
TICKER_MAX_THREADS = 4
"""Threads at most: one more starts when a due tick waits longer than a frame while a slow
tick (:data:`TICKER_SLOW_TICK`) holds a thread."""
TICKER_SLOW_TICK = 2.0 / FPS
"""A tick running this long [s] holds its thread (a re-plan, a long chunk, a blocked push)."""
TICKER_STANDBY = 0.015
"""Seconds a due tick waits for the first ticker thread before the next one takes it."""
TICKER_IDLE_EXIT = 30.0
"""Seconds an extra ticker thread (above :data:`TICKER_THREADS`) goes without a tick before it
ends, whether or not arms are playing (the threads below it take the ticks first)."""
REPLAY_BYTES = 1_000_000
"""Samples of a run from the plan's start kept for a replay after Reset, at most [bytes]
(48 bytes per step for a 2-joint arm: its longest move; a run that outgrows it is simulated
again after Reset)."""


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
        """Show one frame (called on a ticker thread, one frame of a runner at a time)."""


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
        self._track: _Track | None = None
        self._b = 0  # the simulator's step shown (t = t_base + b dt)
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
        """Unexpected exceptions in a tick (a bug; the session shows them)."""
        self.on_state: Callable[[bool, str], None] | None = None
        """Called with (playing, failure) when either changes (for button labels)."""
        self.name = name
        """The runner's name (logs)."""
        # The animation clock (ticker threads only, one at a time).
        self._ticking = False  # the last tick ended playing: the clock runs on
        self._last = self._deadline = 0.0
        self._carry = 0.0
        # Queue state: guarded by the ticker's lock (see _Ticker).
        self._sched = "parked"  # "queued", "running", "done"
        self._due = 0.0
        self._token = 0
        self._rewake = False
        self._tick_thread = 0  # ident of the thread running this runner's tick, else 0
        self._finished = threading.Event()
        self._thread = _Finished(self._finished)
        """Joinable like a thread of its own: ``join`` returns once the runner is closed and
        its last tick is over."""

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
        """Whether the runner still ticks (False once closed and its last tick is over)."""
        return not self._finished.is_set()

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
        _TICKER.wake(self)

    def play(self) -> bool:
        """Start the animation; False when it cannot run (no plan, failed: Reset first)."""
        with self._cond:
            if self._closed or self._failure or (self._plan is None and not self._pending_plan):
                return False
            changed = not self._playing
            self._playing = True
            self._cond.notify_all()
        _TICKER.wake(self)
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
        _TICKER.wake(self)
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
        _TICKER.wake(self)
        if was:
            self._state_changed()

    def close(self) -> None:
        """Stop the runner (the tab closed): returns once its last tick is over (at most
        2 s). Idempotent."""
        with self._cond:
            self._closed = True
            self._playing = False
            self._cond.notify_all()
        if not _TICKER.cancel(self) and self._tick_thread != threading.get_ident():
            self._finished.wait(2.0)

    def _state_changed(self) -> None:
        cb = self.on_state
        if cb is not None:
            try:
                cb(self.playing, self.failure)
            except Exception as exc:  # the page may be gone
                _log.debug("robolab arm: state callback failed: %s", exc)

    # -- thread ---------------------------------------------------------------------------

    def _tick(self) -> tuple[float | None, bool]:
        """One iteration of the runner (a ticker thread, one at a time): apply the requests,
        advance and push a frame when there is something to do. Returns (when the next tick
        is due [monotonic s] or None to wait for a request, whether the runner is closed)."""
        with self._cond:
            if self._closed:
                self._cond.notify_all()
                return None, True
            if not self._ticking:
                if not (
                    self._playing
                    or self._refresh
                    or self._pending_plan is not None
                    or self._pending_reset
                ):
                    return None, False  # nothing to do: wait for a request
                # Paused until now: the animation clock starts again.
                self._refresh = False
                self._last = self._deadline = time.monotonic()
                self._carry = 0.0
            plan = self._pending_plan
            reset = self._pending_reset
            self._pending_plan = None
            self._pending_reset = False
            playing = self._playing
            if not playing:
                # A Pause since the last tick: this frame is the refresh it asked for.
                self._refresh = False
            self._busy = True
        now = time.monotonic()
        elapsed = 0.0
        if playing:
            # Simulated time follows the wall clock; ticks keep a fixed 1/FPS cadence on a
            # grid all runners share (so the ticker serves the due ones back to back after
            # one wake-up): a late tick does not delay the next ones, a very late one skips
            # ahead.
            elapsed, self._last = now - self._last, now
            if now >= self._deadline:
                self._deadline = _next_frame(now)
        try:
            tick = self._step(plan, reset, playing, elapsed, self._carry)
            if playing:
                self._carry = tick[1]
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
            if self._track is not None:
                self._t_shown = self._t_base + self._b * self._track.dt
            self._cond.notify_all()
            self._ticking = self._playing
            if self._closed:
                return None, True
            if self._playing:
                return self._deadline, False
            if self._refresh or self._pending_plan is not None or self._pending_reset:
                return time.monotonic(), False
            return None, False

    def _stop(self, failure: str) -> None:
        """Stop the animation and show ``failure`` (called in a tick)."""
        with self._cond:
            self._failure = failure
            self._playing = False
        self._state_changed()

    def _new_track(
        self, plan: ArmPlan, theta: np.ndarray, v: np.ndarray | None, replayable: bool
    ) -> None:
        from ..arm import Simulator, ee_path

        ref = build_reference(plan, theta, 0.0)
        sim = Simulator(
            plan.robot,
            plan.controller,
            ref,
            drives=plan.drives,
            theta0=theta,
            v0=v,
        )
        desired = ee_path(plan.robot, ref, np.linspace(0.0, plan.move_time, 60))
        self._track = _Track(sim, plan, desired, replayable)
        self._b = 0
        self._use_track()

    def _use_track(self) -> None:
        tr = self._track
        assert tr is not None
        self._labels = error_labels(tr.plan.kind, tr.sim.law.labels)
        # Design notes of the law are shown with the preview; ticks carry run events only.
        self._law_warnings = set(tr.sim.law.warnings)
        self._desired = tr.desired

    def _replay(self, plan: ArmPlan) -> bool:
        """Rewind the track to its start when it holds this motion from home (Reset)."""
        tr = self._track
        if tr is None or not tr.replayable or not _same_motion(tr.plan, plan):
            return False
        if not np.array_equal(tr.plan.start, plan.start):
            return False
        tr.rewind()
        self._b = 0
        self._use_track()
        return True

    def _step(
        self,
        plan: ArmPlan | None,
        reset: bool,
        playing: bool,
        elapsed: float,
        carry: float,
    ) -> tuple[Tick | None, float]:
        chart_changed = False
        if plan is not None:
            old = self._plan
            self._plan = plan
            if self._track is None or old is None or old.robot is not plan.robot or reset:
                reset = True
            elif not self._failure:
                if _same_motion(old, plan):
                    pass  # only the playback speed changed
                else:
                    shown, b = self._track, self._b
                    q, qd = shown.state(b)
                    try:
                        self._new_track(plan, q, qd, replayable=False)
                    except RobolabError as exc:
                        # the law is designed again at the current configuration (independent
                        # joint gains from D_ii(theta)); if that fails, say so and stop
                        self._stop(f"cannot continue from this configuration: {exc}")
                    else:
                        self._t_base += b * shown.dt
        if reset and self._plan is not None:
            self._t_base = 0.0
            if not self._replay(self._plan):
                self._new_track(self._plan, self._plan.start.copy(), None, replayable=True)
            with self._cond:
                had_failure = bool(self._failure)
                self._failure = ""
                self._fresh = True
            self._chart_t, self._chart_e, self._trail = [], [], []
            chart_changed = True
            if had_failure:
                self._state_changed()
        tr = self._track
        if tr is None or self._plan is None:
            return None, 0.0
        plan_now = self._plan
        new_carry = carry
        failure = ""
        if playing and not self._failure:
            want = elapsed * plan_now.speed / tr.dt + carry
            n = int(min(max(want, 0.0), MAX_STEPS_PER_TICK))
            new_carry = min(want - n, 1.0) if n < MAX_STEPS_PER_TICK else 0.0
            if n > 0:
                a = self._b
                b = tr.reach(a + n)
                if b > a:
                    with self._cond:
                        self._fresh = False
                    self._b = b
                    self._pending_warnings += [
                        w for w in tr.release(b) if w not in self._law_warnings
                    ]
                    self._record(tr, a, b, plan_now.robot)
                    chart_changed = True
                if tr.failed_at(b):
                    failure = str(tr.sim.failure)
                    self._stop(failure)
        b = self._b
        theta, _qd = tr.state(b)
        error, manip = tr.readout(b)
        tr.forget_before(b)
        thr = plan_now.robot.info.singularity_warning
        self._ticks_since_inertia += 1
        readout_due = self._ticks_since_inertia >= READOUT_EVERY or reset or plan is not None
        if manip is not None:
            w = manip  # the Cartesian law computes it every step anyway
        elif readout_due or not playing or not math.isfinite(self._w):
            w = float(manipulability_along(plan_now.robot, theta[None])[0])
        else:
            w = self._w  # joint-space control: refreshed with the readouts (an SVD each)
        self._w = w
        inertia = None
        if readout_due:
            from ..arm import effective_inertia

            self._ticks_since_inertia = 0
            if np.all(np.isfinite(theta)):
                inertia = effective_inertia(plan_now.robot, theta, plan_now.drives)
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
            t=self._t_base + b * tr.dt,
            theta=theta,
            error=error,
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

    def _record(self, tr: _Track, a: int, b: int, robot: Robot) -> None:
        """Chart and trail samples of the steps a..b-1 just shown."""
        dt, t0 = tr.dt, self._t_base
        # Keep samples on a fixed grid (every PLOT_EVERY-th simulation step).
        for k in range(a + (-a) % PLOT_EVERY, b, PLOT_EVERY):
            self._chart_t.append(t0 + k * dt)
            self._chart_e.append(tr.errors(k))
        cut = self._chart_t[-1] - PLOT_WINDOW if self._chart_t else 0.0
        drop = 0
        while drop < len(self._chart_t) and self._chart_t[drop] < cut:
            drop += 1
        if drop:
            del self._chart_t[:drop]
            del self._chart_e[:drop]
        first = a + (-a) % TRAIL_EVERY
        if first < b:
            for k in range(first, b, TRAIL_EVERY):
                q = tr.q(k)
                if np.all(np.isfinite(q)):
                    self._trail.append(ee_pose_of(robot, q)[0])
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


class _Finished:
    """A runner's end, joinable like a thread."""

    def __init__(self, event: threading.Event) -> None:
        self._event = event

    def join(self, timeout: float | None = None) -> None:
        """Wait until the runner is closed and its last tick is over (or ``timeout`` s)."""
        self._event.wait(timeout)

    def is_alive(self) -> bool:
        """Whether the runner still ticks."""
        return not self._event.is_set()


class _Ticker:
    """The threads that tick every arm of the process (see the module docstring).

    A queue of (due time, runner) ordered by time; each runner is in it at most once
    (``runner._sched``: "parked" waiting for a request, "queued", "running" in one thread,
    "done" once closed). A request while a runner is queued moves it earlier; while it runs,
    it is queued again at once after its tick (``_rewake``). All of that state is guarded by
    this object's lock, which is never held while a tick runs (ticks take their runner's
    own lock, request methods release theirs before waking the ticker).
    """

    def __init__(self) -> None:
        self._empty()

    def _empty(self) -> None:
        self._cond = threading.Condition()
        self._queue: list[tuple[float, int, int, ArmRunner]] = []
        self._seq = itertools.count()
        self._threads = 0
        self._idle = 0
        self._names = itertools.count(1)
        self._started: dict[int, float] = {}  # rank -> when its running tick started

    @property
    def threads(self) -> int:
        """Ticker threads running now."""
        with self._cond:
            return self._threads

    def wake(self, runner: ArmRunner) -> None:
        """Tick ``runner`` as soon as possible (a request arrived)."""
        with self._cond:
            if runner._sched == "running":
                runner._rewake = True
            elif runner._sched != "done":
                self._push(runner, time.monotonic())

    def cancel(self, runner: ArmRunner) -> bool:
        """Take a closed runner off the queue; False while a thread still ticks it (that
        tick ends it), and when called from that very tick."""
        with self._cond:
            if runner._sched == "running":
                return False
            runner._sched = "done"
            runner._token += 1  # its queue entry, if any, is stale now
            runner._finished.set()
            return True

    def _push(self, runner: ArmRunner, when: float) -> None:
        # Called with self._cond held.
        if runner._sched == "queued" and runner._due <= when:
            return
        runner._token += 1
        runner._sched = "queued"
        runner._due = when
        q = self._queue
        head = q[0][0] if q else math.inf
        heapq.heappush(q, (when, next(self._seq), runner._token, runner))
        if self._threads < TICKER_THREADS:
            self._start_thread()
        if when < head:
            self._cond.notify_all()  # the idle threads wait for a later head

    def _start_thread(self) -> None:
        # Called with self._cond held. Thread k (0, 1, ...) takes a due tick only once it is
        # k * TICKER_STANDBY late: normally thread 0 runs every tick (one thread, no convoy);
        # the others stand by for when it is held by a slow tick.
        rank = self._threads
        self._threads += 1
        th = threading.Thread(
            target=self._work,
            args=(rank,),
            name=f"robolab-arm-ticker-{next(self._names)}",
            daemon=True,
        )
        th.start()

    def _next(self, rank: int, idle_since: float) -> ArmRunner | None:
        """Wait for the next due runner (None: this extra thread took no tick for
        :data:`TICKER_IDLE_EXIT` seconds since ``idle_since``, its start or its last tick)."""
        q = self._queue
        delay = rank * TICKER_STANDBY
        extra = rank >= TICKER_THREADS
        with self._cond:
            self._idle += 1
            try:
                while True:
                    while q and q[0][2] != q[0][3]._token:
                        heapq.heappop(q)  # stale: moved earlier, or cancelled
                    now = time.monotonic()
                    if q and q[0][0] + delay <= now:
                        break
                    # An extra thread ends once it has taken no tick for TICKER_IDLE_EXIT,
                    # queue or no queue: while arms play the queue is never empty, and the
                    # threads below it (a shorter standby) take every tick they can.
                    newest = extra and rank == self._threads - 1
                    left = idle_since + TICKER_IDLE_EXIT - now
                    if newest and left <= 0:
                        self._threads -= 1  # the newest extra thread ends first
                        self._cond.notify_all()  # the next newest may be due to end too
                        return None
                    timeout = q[0][0] + delay - now if q else math.inf
                    if newest:
                        timeout = min(timeout, left)
                    self._cond.wait(None if timeout == math.inf else timeout)
                when, _seq, _token, runner = heapq.heappop(q)
            finally:
                self._idle -= 1
            runner._sched = "running"
            runner._rewake = False
            # Every thread busy, this tick a frame late beyond this thread's standby and a
            # slow tick holding a thread: one more thread stands by. Lateness alone means an
            # overloaded CPU, where more threads only convoy on the interpreter lock (in
            # 30-arm load tests the pool grew to 3-4 threads that never idled again).
            late = now - when - delay
            if (
                late > 1.0 / FPS
                and self._idle == 0
                and self._threads < TICKER_MAX_THREADS
                and any(now - t0 > TICKER_SLOW_TICK for t0 in self._started.values())
            ):
                self._start_thread()
            self._started[rank] = now
            return runner

    def _work(self, rank: int) -> None:
        set_native_name(threading.current_thread().name)  # top -H, robolab loadtest
        idle_since = time.monotonic()
        while True:
            runner = self._next(rank, idle_since)
            if runner is None:
                return
            due: float | None
            runner._tick_thread = threading.get_ident()
            try:
                due, closed = runner._tick()
            except Exception as exc:  # a bug in _tick itself: keep the thread alive
                _log.error("robolab arm ticker: %s: %s", runner.name, exc)
                due, closed = None, False
            runner._tick_thread = 0
            idle_since = time.monotonic()
            with self._cond:
                self._started.pop(rank, None)
                if closed:
                    runner._sched = "done"
                    runner._finished.set()
                    continue
                if runner._rewake:
                    due = time.monotonic() if due is None else min(due, time.monotonic())
                runner._sched = "parked"
                if due is not None:
                    self._push(runner, due)

    def _after_fork(self) -> None:
        # A forked child has none of the parent's threads: start from an empty ticker.
        self._empty()


_TICKER = _Ticker()
os.register_at_fork(after_in_child=_TICKER._after_fork)


class _Track:
    """The samples of one simulator, from a little behind to a little ahead of the frame shown.

    Step k of the simulator is the state at t = k dt (sample k of its chunks); the simulator
    itself stands at step :attr:`end` (the first step not recorded yet). Each row keeps
    ``[theta, theta', error, manipulability]`` of a sample: what a frame showing that step
    needs (the pose, the error and manipulability of the step before it, as
    ``Simulator.state`` gives them). Used in the runner's ticks only.
    """

    def __init__(self, sim: Any, plan: ArmPlan, desired: np.ndarray, replayable: bool) -> None:
        self.sim = sim
        """The simulator (one user: the runner's ticks)."""
        self.plan = plan
        """The plan simulated."""
        self.desired = desired
        """The planned end-effector path [m] (60 points)."""
        self.replayable = replayable
        """Every sample from step 0 is kept (a run from the plan's start): Reset replays."""
        self.dt: float = sim.dt
        self.end = 0
        self._nv = plan.robot.nv
        self._m = len(sim.law.labels)
        self._blocks: list[np.ndarray] = []
        self._starts: list[int] = []  # step of each block's first row
        self._bytes = 0
        self._warnings: list[tuple[int, str]] = []  # (step of the event, text), run order
        self._released = 0  # warnings[:released] have been shown (they are in step order)

    # -- simulation ---------------------------------------------------------------------

    def reach(self, b: int) -> int:
        """Simulate until step ``b`` is recorded (its row exists) and return ``b``; less when
        the run diverged before it (then the simulator's last step, :attr:`end`)."""
        sim = self.sim
        while self.end <= b and sim.failure is None:
            chunk = sim.step(max(b + 1 - self.end, AHEAD_STEPS))
            self._append(chunk)
            if len(chunk) == 0:
                break
        return min(b, self.end)

    def _append(self, chunk: Any) -> None:
        n, nv, m = len(chunk), self._nv, self._m
        k0 = self.end
        # The warnings of a chunk come in step order within each kind; keep the run's order
        # but release by step (a stable sort keeps the simulator's order per step).
        self._warnings += sorted(
            zip(chunk.warning_steps, chunk.warnings, strict=True), key=lambda sw: sw[0]
        )
        if n == 0:
            return
        rows = np.empty((n, 2 * nv + m + 1))
        rows[:, :nv] = chunk.q
        rows[:, nv : 2 * nv] = chunk.qd
        rows[:, 2 * nv : 2 * nv + m] = chunk.errors
        rows[:, -1] = chunk.manipulability if chunk.manipulability is not None else np.nan
        self._blocks.append(rows)
        self._starts.append(k0)
        self.end = k0 + n
        self._bytes += rows.nbytes
        if self.replayable and self._bytes > REPLAY_BYTES:
            self.replayable = False  # too long to keep: Reset simulates it again

    def failed_at(self, b: int) -> bool:
        """Whether the run diverged and step ``b`` is its last one."""
        return self.sim.failure is not None and b >= self.end

    # -- samples ------------------------------------------------------------------------

    def _row(self, k: int) -> np.ndarray:
        starts = self._starts
        i = bisect.bisect_right(starts, k) - 1
        return self._blocks[i][k - starts[i]]

    def q(self, k: int) -> np.ndarray:
        """theta at step k (recorded) [rad or m]."""
        return self._row(k)[: self._nv]

    def errors(self, k: int) -> np.ndarray:
        """The tracking error at step k (recorded), a copy."""
        nv = self._nv
        return self._row(k)[2 * nv : 2 * nv + self._m].copy()

    def state(self, b: int) -> tuple[np.ndarray, np.ndarray]:
        """(theta, theta') at step ``b``, copies: a recorded row, or the simulator's state
        when it stands there (before its first step, or where it diverged)."""
        if b < self.end:
            row = self._row(b)
            nv = self._nv
            return row[:nv].copy(), row[nv : 2 * nv].copy()
        st = self.sim.state
        return st.q, st.qd

    def readout(self, b: int) -> tuple[np.ndarray, float | None]:
        """(error, manipulability) a frame at step ``b`` shows: those of the step before,
        as ``Simulator.state`` gives them (zeros and None before the first step)."""
        if b == 0:
            return np.zeros(self._m), None
        row = self._row(b - 1)
        nv = self._nv
        w = float(row[-1])
        return row[2 * nv : 2 * nv + self._m].copy(), (None if math.isnan(w) else w)

    def release(self, b: int) -> list[str]:
        """Warnings whose event lies before step ``b`` and were not released yet."""
        ws, i = self._warnings, self._released
        out = []
        while i < len(ws) and ws[i][0] < b:
            out.append(ws[i][1])
            i += 1
        self._released = i
        return out

    def forget_before(self, b: int) -> None:
        """Drop blocks that end before step b - 1 (unless kept for a replay)."""
        if self.replayable:
            return
        starts, blocks = self._starts, self._blocks
        drop = 0
        while drop + 1 < len(starts) and starts[drop + 1] <= b - 1:
            drop += 1
        if drop:
            self._bytes -= sum(x.nbytes for x in blocks[:drop])
            del starts[:drop], blocks[:drop]
        if self._released:
            del self._warnings[: self._released]
            self._released = 0

    def rewind(self) -> None:
        """Back to step 0 (Reset of a replayable run): warnings are released again."""
        self._released = 0


def _next_frame(now: float) -> float:
    """The first frame time after ``now`` on the grid k / FPS [monotonic s] (a tick that
    runs a hair after its grid time, as a ticker thread wakes, does not count as early)."""
    return (math.floor(now * FPS + 1e-6) + 1) / FPS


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
