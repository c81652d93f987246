"""The kernel's names of the studio's threads, and the per-thread CPU the load test reads."""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from robolab.app.threadname import EVENT_LOOP, name_event_loop, native_name, set_native_name
from robolab.app.widgets import make_server
from robolab.app.worker import ComputePool
from robolab.tools.loadtest import THREAD_GROUPS
from robolab.tools.procstat import thread_cpu

linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl and /proc")


def _comms() -> list[str]:
    task = Path(f"/proc/{os.getpid()}/task")
    return [(t / "comm").read_text().strip() for t in task.iterdir()]


def test_native_names_keep_the_thread_number_within_15_bytes() -> None:
    """robolab- becomes rl- (the number of robolab-compute-1 survives); longer names are cut."""
    assert native_name("robolab-compute-1") == "rl-compute-1"
    assert native_name("robolab-arm-ticker-12") == "rl-arm-ticker-1"
    assert native_name("viser-thing-with-a-long-name") == "viser-thing-wit"
    assert native_name("π-thread") == "?-thread"


def test_the_load_tests_thread_groups_are_the_studios_thread_names() -> None:
    """The load test's report groups are the native names of the pool, ticker and loop."""
    assert set(THREAD_GROUPS) == {
        native_name("robolab-compute"),
        native_name("robolab-arm-ticker"),
        EVENT_LOOP,
    }


@linux
def test_a_thread_names_itself_for_the_kernel() -> None:
    """set_native_name on a thread shows in /proc/PID/task/TID/comm (what top -H shows)."""
    seen: list[str] = []

    def body() -> None:
        assert set_native_name("robolab-probe-7")
        seen.append(Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text())

    t = threading.Thread(target=body)
    t.start()
    t.join()
    assert seen == ["rl-probe-7\n"]


@linux
def test_compute_threads_and_viser_event_loop_carry_their_names(
    wait_until: Callable[..., bool],
) -> None:
    """A compute pool's threads and a studio's viser event loop are named in the kernel."""
    pool = ComputePool(2, name="robolab-namecheck")
    assert wait_until(lambda: {"rl-namecheck-0", "rl-namecheck-1"} <= set(_comms()), 30)
    assert pool.threads == 2
    server = make_server("127.0.0.1", 0, label="t", brand_color=(0, 0, 0))
    try:
        assert name_event_loop(server)
        assert wait_until(lambda: EVENT_LOOP in _comms(), 30)
    finally:
        server.stop()


@linux
def test_thread_cpu_adds_up_numbered_threads_as_one_group(
    wait_until: Callable[..., bool],
) -> None:
    """rl-burn-0 and rl-burn-1 are counted as rl-burn, with the CPU they spent."""
    stop = threading.Event()

    def burn(i: int) -> None:
        set_native_name(f"robolab-burn-{i}")
        while not stop.is_set():
            sum(range(1000))

    threads = [threading.Thread(target=burn, args=(i,), daemon=True) for i in range(2)]
    for t in threads:
        t.start()
    try:
        assert wait_until(lambda: thread_cpu([os.getpid()]).get("rl-burn", 0.0) >= 0.05, 60)
        groups = thread_cpu([os.getpid()])
        assert "rl-burn-0" not in groups and "rl-burn-1" not in groups
        # the main thread keeps its name: only a "-N" suffix is a thread number
        main = Path(f"/proc/self/task/{threading.get_native_id()}/comm").read_text().strip()
        assert main in groups
    finally:
        stop.set()
        for t in threads:
            t.join()
