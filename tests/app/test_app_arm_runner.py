"""The live arm runner on a busy machine: a paused arm stands still.

The runner's sink here records every tick (no viser), and a second thread keeps the
interpreter busy the whole time, as another student's session or the browser does on a
classroom laptop: Pause requests land at arbitrary moments of a tick.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
from arm_sinks import Recorder

from robolab.app.arm_plan import arm_defaults, robot_by_name
from robolab.app.arm_preview import compute_arm
from robolab.app.arm_runner import ArmRunner


@pytest.fixture
def busy() -> Iterator[None]:
    """A thread that spins in Python (holding the interpreter lock often) while the test runs."""
    stop = threading.Event()

    def spin() -> None:
        x = 0
        while not stop.is_set():
            for i in range(20_000):
                x += i * i

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        yield
    finally:
        stop.set()
        th.join(5)


def test_pause_at_any_moment_leaves_the_last_pushed_pose_standing(busy: None) -> None:
    """After wait_paused(), no later tick moves the arm, and the last pose is the simulator's."""
    robot = robot_by_name("planar_2r")
    values = {**arm_defaults(robot), "move_time": 8.0}
    plan = compute_arm(values, robot, preview=False).plan
    assert plan is not None
    sink = Recorder()
    runner = ArmRunner(sink, name="test-arm")
    rng = random.Random(7)
    try:
        runner.submit(plan)
        assert runner.idle(30)
        for _ in range(12):
            n0 = runner.frames
            assert runner.play()
            assert runner.wait_frames(n0 + rng.randint(2, 6), 60)
            time.sleep(rng.uniform(0.0, 0.03))  # land the Pause anywhere within a tick
            runner.pause()
            assert runner.wait_paused(60)
            assert not runner.playing
            ticks = sink.snapshot()
            last = ticks[-1]
            assert not last.playing
            standing = last.theta.copy()
            # More frames while paused (a plan re-submitted wakes the thread) keep the pose.
            n1 = runner.frames
            runner.submit(plan)
            assert runner.idle(30) and runner.wait_frames(n1 + 1, 30)
            after = sink.snapshot()[len(ticks) :]
            assert after, "the re-submitted plan pushed no frame"
            for tick in after:
                assert np.array_equal(tick.theta, standing), "a paused arm moved"
                assert tick.t == last.t
        assert runner.internal_errors == []
    finally:
        runner.close()


def test_wait_paused_does_not_return_while_playing() -> None:
    """wait_paused() times out while the arm plays (idle() alone would not tell)."""
    robot = robot_by_name("planar_2r")
    plan = compute_arm({**arm_defaults(robot), "move_time": 8.0}, robot, preview=False).plan
    runner = ArmRunner(Recorder(), name="test-arm-2")
    try:
        runner.submit(plan)
        assert runner.play() and runner.wait_frames(3, 60)
        assert not runner.wait_paused(0.2)
        runner.pause()
        assert runner.wait_paused(60)
    finally:
        runner.close()
