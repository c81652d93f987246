"""A sink for the live arm's ticks, shared by the arm runner's tests (imported as
``arm_sinks``: pytest puts this folder on ``sys.path`` for the test modules in it)."""

from __future__ import annotations

import threading

from robolab.app.arm_runner import Tick


class Recorder:
    """A sink that keeps every tick."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.ticks: list[Tick] = []

    def push_tick(self, tick: Tick) -> None:
        with self.lock:
            self.ticks.append(tick)

    def snapshot(self) -> list[Tick]:
        with self.lock:
            return list(self.ticks)
