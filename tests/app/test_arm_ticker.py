"""The live arms' shared ticker and the samples they show: replay, look-ahead, stalls, close.

Runners here push to recording sinks (no viser). Every wait is on a condition (frames
pushed, simulated time reached), never on a sleep that assumes an idle machine.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import pytest
from arm_sinks import Recorder

from robolab.app import arm_runner
from robolab.app.arm_plan import ArmPlan, arm_defaults, build_reference, robot_by_name
from robolab.app.arm_preview import compute_arm
from robolab.app.arm_runner import MAX_STEPS_PER_TICK, ArmRunner, Tick
from robolab.arm import Simulator, Trajectory, simulate


def make_plan(**extra: Any) -> ArmPlan:
    """A planar 2R plan from the studio's defaults with ``extra`` inputs."""
    robot = robot_by_name("planar_2r")
    plan = compute_arm({**arm_defaults(robot), **extra}, robot, preview=False).plan
    assert plan is not None
    return plan


def reference_run(plan: ArmPlan, duration: float) -> Trajectory:
    """simulate() of the plan's move from its start (the preview's run)."""
    return simulate(
        plan.robot,
        plan.controller,
        build_reference(plan, plan.start, 0.0),
        duration,
        drives=plan.drives,
        theta0=plan.start,
    )


def assert_ticks_follow(ticks: list[Tick], traj: Trajectory) -> None:
    """Every playing tick's pose is the simulation's sample at the tick's step."""
    checked = 0
    for tick in ticks:
        k = round(tick.t / traj.dt)
        if 0 < k < len(traj):
            assert tick.theta == pytest.approx(traj.q[k], rel=1e-9, abs=1e-12)
            checked += 1
    assert checked > 5


@pytest.fixture
def runners() -> Iterator[list[ArmRunner]]:
    """Runners made by a test, closed after it."""
    made: list[ArmRunner] = []
    try:
        yield made
    finally:
        for r in made:
            r.close()


def test_reset_then_play_replays_the_first_run_without_simulating_again(
    runners: list[ArmRunner], monkeypatch: pytest.MonkeyPatch
) -> None:
    """After Reset, Play shows the same samples and calls Simulator.step no more until it
    nears the point the first run simulated to (a tick advances MAX_STEPS_PER_TICK at most)."""
    plan = make_plan(move_time=4.0, speed=2.0)
    sink = Recorder()
    r = ArmRunner(sink, name="test-replay")
    runners.append(r)
    r.submit(plan)
    assert r.idle(60) and r.play() and r.wait_time(1.0, 120)
    r.pause()
    assert r.wait_paused(60)
    first = [t for t in sink.snapshot() if t.t > 0]
    t_first = first[-1].t
    calls: list[float] = []  # time shown when the simulator was stepped
    real_step = Simulator.step

    def counting_step(self: Any, n: int = 1) -> Trajectory:
        calls.append(r.t)
        return real_step(self, n)

    monkeypatch.setattr(Simulator, "step", counting_step)
    r.reset()
    assert r.idle(60) and r.t == 0.0
    n0 = len(sink.snapshot())
    assert r.play() and r.wait_time(t_first + 0.5, 120)
    r.pause()
    assert r.wait_paused(60)
    replay = [t for t in sink.snapshot()[n0:] if t.t > 0]
    assert calls and min(calls) >= t_first - MAX_STEPS_PER_TICK * 1e-3 - 1e-9
    traj = reference_run(plan, 2.5)
    assert_ticks_follow(first, traj)
    assert_ticks_follow(replay, traj)
    assert r.internal_errors == []


def test_a_warning_arrives_with_the_first_frame_past_its_event(runners: list[ArmRunner]) -> None:
    """The simulator runs ahead of the frames, yet each run warning comes with the first tick
    whose time is past the event's step (and each warning once)."""
    plan = make_plan(move_time=0.2)
    traj = reference_run(plan, 0.5)
    steps = zip(traj.warnings, traj.warning_steps, strict=True)
    events = {w: k * traj.dt for w, k in steps if k > 0}  # step 0: the law's design notes
    assert len(events) == 2 and max(events.values()) > 0.1
    sink = Recorder()
    r = ArmRunner(sink, name="test-warnings")
    runners.append(r)
    r.submit(plan)
    assert r.idle(60) and r.play() and r.wait_time(0.4, 120)
    r.pause()
    assert r.wait_paused(60)
    ticks = sink.snapshot()
    seen: dict[str, float] = {}
    for before, tick in itertools.pairwise(ticks):
        for w in tick.warnings:
            assert w not in seen, f"warned twice: {w}"
            seen[w] = tick.t
            if w in events:
                assert tick.t > events[w] - 1e-12 and before.t <= events[w] + 1e-12
    assert set(events) <= set(seen)
    assert r.internal_errors == []


class Stalling(Recorder):
    """A sink whose second frame blocks until released (a stuck browser push)."""

    def __init__(self) -> None:
        super().__init__()
        self.release = threading.Event()
        self.stalled = threading.Event()

    def push_tick(self, tick: Tick) -> None:
        super().push_tick(tick)
        if len(self.ticks) == 2:
            self.stalled.set()
            self.release.wait(120)


def test_one_stalled_arm_does_not_stop_the_others(runners: list[ArmRunner]) -> None:
    """While one runner's push blocks a ticker thread, another runner keeps getting frames;
    the stalled one resumes when released."""
    plan = make_plan(move_time=4.0)
    slow, fast = Stalling(), Recorder()
    a = ArmRunner(slow, name="test-stalled")
    b = ArmRunner(fast, name="test-free")
    runners += [a, b]
    a.submit(plan)
    b.submit(plan)
    assert a.idle(60) and b.idle(60)
    assert a.play() and slow.stalled.wait(60)
    assert b.play()
    assert b.wait_frames(b.frames + 30, 120), "the free arm starved behind the stalled one"
    assert a.frames <= 2
    slow.release.set()
    assert a.wait_frames(a.frames + 5, 120)
    assert a.internal_errors == [] and b.internal_errors == []


class Closing(Recorder):
    """A sink that closes its runner from inside the third push."""

    runner: ArmRunner | None = None

    def push_tick(self, tick: Tick) -> None:
        super().push_tick(tick)
        if len(self.ticks) == 3 and self.runner is not None:
            self.runner.close()


def test_close_from_inside_a_tick_ends_the_runner(runners: list[ArmRunner]) -> None:
    """close() called by the runner's own tick returns at once and the runner ends; the
    ticker goes on serving other runners."""
    plan = make_plan(move_time=4.0)
    sink = Closing()
    r = ArmRunner(sink, name="test-self-close")
    sink.runner = r
    runners.append(r)
    r.submit(plan)
    assert r.idle(60) and r.play()
    r._thread.join(60)
    assert not r.alive and len(sink.snapshot()) == 3
    other = ArmRunner(Recorder(), name="test-after-close")
    runners.append(other)
    other.submit(plan)
    assert other.idle(60) and other.play() and other.wait_frames(10, 120)


def test_a_replan_mid_motion_starts_from_the_pose_shown(runners: list[ArmRunner]) -> None:
    """A new target while paused continues from exactly the last pose pushed (time kept)."""
    plan = make_plan(move_time=4.0)
    sink = Recorder()
    r = ArmRunner(sink, name="test-replan")
    runners.append(r)
    r.submit(plan)
    assert r.idle(60) and r.play() and r.wait_time(0.5, 120)
    r.pause()
    assert r.wait_paused(60)
    shown = sink.snapshot()[-1]
    other = make_plan(move_time=3.0)
    r.submit(other)
    assert r.idle(60)
    after = sink.snapshot()[-1]
    assert np.array_equal(after.theta, shown.theta) and after.t == shown.t
    assert r.play() and r.wait_time(shown.t + 0.3, 120)
    r.pause()
    assert r.wait_paused(60)
    moved = sink.snapshot()[-1]
    assert moved.t > shown.t and not np.array_equal(moved.theta, shown.theta)
    assert r.internal_errors == []


def test_an_extra_ticker_thread_leaves_while_the_queue_holds_a_tick(
    runners: list[ArmRunner],
    monkeypatch: pytest.MonkeyPatch,
    wait_until: Callable[..., bool],
) -> None:
    """A thread above TICKER_THREADS that takes no tick for TICKER_IDLE_EXIT ends though the
    queue is never empty (as while arms play); the threads below it stay."""
    ticker = arm_runner._Ticker()
    monkeypatch.setattr(arm_runner, "_TICKER", ticker)
    monkeypatch.setattr(arm_runner, "TICKER_IDLE_EXIT", 0.5)
    r = ArmRunner(Recorder(), name="test-extra-thread")
    runners.append(r)
    with ticker._cond:
        # A tick due in ten minutes keeps the queue non-empty for the whole test.
        ticker._push(r, time.monotonic() + 600.0)
        while ticker._threads < arm_runner.TICKER_THREADS:
            ticker._start_thread()
        ticker._start_thread()  # an extra thread, as a slow tick would have started
        assert ticker._threads == arm_runner.TICKER_THREADS + 1
    assert wait_until(lambda: ticker.threads == arm_runner.TICKER_THREADS, 120), (
        "the extra thread never left"
    )
    with ticker._cond:
        assert len(ticker._queue) == 1 and r._sched == "queued"
