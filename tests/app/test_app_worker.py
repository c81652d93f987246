"""CoalescingWorker: wakes during a run collapse into one more run with the newest values."""

from __future__ import annotations

import threading
import time

from robolab.app.worker import CoalescingWorker


def test_wakes_during_a_run_collapse_into_exactly_one_more_run() -> None:
    """Fifty wakes while a run is busy give one more run, and it sees the newest value."""
    started = threading.Event()
    release = threading.Event()
    value = [0]
    seen: list[int] = []

    def job() -> None:
        seen.append(value[0])
        if len(seen) == 1:
            started.set()
            release.wait(30)

    w = CoalescingWorker(job)
    try:
        w.wake()
        assert started.wait(30)
        for i in range(1, 51):
            value[0] = i
            w.wake()
        release.set()
        assert w.wait_idle(30)
        assert seen == [0, 50]
        assert w.runs == 2
    finally:
        w.close()


def test_wakes_from_many_threads_end_with_a_run_after_the_last_write() -> None:
    """However wakes from 8 threads interleave, the last run reads the final value."""
    lock = threading.Lock()
    state = {"value": -1}
    seen: list[int] = []

    def job() -> None:
        with lock:
            seen.append(state["value"])

    w = CoalescingWorker(job)
    barrier = threading.Barrier(8)

    def writer(k: int) -> None:
        barrier.wait()
        for i in range(200):
            with lock:
                state["value"] = max(state["value"], k * 1000 + i)
            w.wake()

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    try:
        assert w.wait_idle(30)
        assert seen[-1] == 7 * 1000 + 199
        assert len(seen) <= 8 * 200
    finally:
        w.close()


def test_a_failing_job_does_not_stop_the_worker() -> None:
    """An exception in one run is logged and the next wake still runs the job."""
    calls: list[int] = []

    def job() -> None:
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("boom")

    w = CoalescingWorker(job)
    try:
        w.wake()
        assert w.wait_idle(30)
        w.wake()
        assert w.wait_idle(30)
        assert len(calls) == 2
        assert w.alive
    finally:
        w.close()


def test_close_stops_the_thread_and_ignores_later_wakes() -> None:
    """After close() the thread has ended and wake() runs nothing."""
    calls: list[int] = []
    w = CoalescingWorker(lambda: calls.append(1))
    w.wake()
    assert w.wait_idle(30)
    w.close()
    assert not w.alive
    w.wake()
    assert calls == [1]
    assert not w.wait_idle(0.01)  # closed: reports False instead of pretending idle


def _tracked(pool_overlap: float, n: int, block: threading.Event | None = None):
    """n workers on a two-thread pool whose jobs record how many jobs run at once."""
    from robolab.app.worker import ComputePool

    pool = ComputePool(2, name="test-turns", overlap=pool_overlap)
    lock = threading.Lock()
    state = {"now": 0, "most": 0}
    started = [threading.Event() for _ in range(n)]

    def make(i: int):
        def job() -> None:
            with lock:
                state["now"] += 1
                state["most"] = max(state["most"], state["now"])
            started[i].set()
            if block is not None and i == 0:
                block.wait(60)
            else:
                time.sleep(0.002)  # lets another thread run meanwhile, were it allowed to
            with lock:
                state["now"] -= 1

        return job

    workers = [CoalescingWorker(make(i), pool=pool) for i in range(n)]
    return workers, state, started


def test_a_pool_runs_young_jobs_one_at_a_time() -> None:
    """With jobs younger than the overlap time, two threads never run two jobs at once."""
    workers, state, _started = _tracked(60.0, 40)
    try:
        for _round in range(5):
            for w in workers:
                w.wake()
            for w in workers:
                assert w.wait_idle(60)
        assert sum(w.runs for w in workers) >= 40
        assert state["most"] == 1
    finally:
        for w in workers:
            w.close()


def test_a_long_job_lets_the_second_thread_start_after_the_overlap_time() -> None:
    """A job still running after the overlap time does not hold up the other sessions."""
    block = threading.Event()
    workers, state, started = _tracked(0.05, 2, block)
    try:
        workers[0].wake()
        assert started[0].wait(60)
        workers[1].wake()
        assert started[1].wait(60), "the second job waited for the long one to end"
        assert state["most"] == 2
    finally:
        block.set()
        for w in workers:
            w.close()


def test_a_wake_does_not_rouse_a_thread_waiting_for_its_turn() -> None:
    """Wakes while a young job runs leave the thread waiting for its turn asleep."""
    from robolab.app.worker import ComputePool

    checks: list[float] = []

    class Counting(ComputePool):
        def _turn_in(self) -> float:
            checks.append(time.monotonic())
            return super()._turn_in()

    pool = Counting(2, name="test-asleep", overlap=600.0)
    block, started = threading.Event(), threading.Event()

    def long_job() -> None:
        started.set()
        block.wait(60)

    first = CoalescingWorker(long_job, pool=pool)
    calls: list[int] = []
    others = [CoalescingWorker(lambda i=i: calls.append(i), pool=pool) for i in range(30)]
    try:
        first.wake()
        assert started.wait(60)
        for w in others:
            w.wake()
            time.sleep(0.001)  # room for a roused thread to look again (it must not)
        # The second thread looked once (the first wake found it idle), then slept on.
        assert len(checks) <= 2, f"{len(checks)} turn checks for 30 wakes"
        assert calls == []  # and nothing ran beside the young job
        block.set()
        for w in others:
            assert w.wait_idle(60)
        assert sorted(calls) == list(range(30))
    finally:
        block.set()
        for w in (first, *others):
            w.close()
