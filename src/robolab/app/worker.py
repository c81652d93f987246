"""Coalescing recomputation per student session, run by a few compute threads per process.

viser runs plain ``def`` GUI callbacks on a shared 32-thread pool, where they can overlap
and finish out of order, and the browser sends a slider value every 50 ms while it is
dragged. If every callback recomputed, a drag would queue stale work and the last value
to finish (not the last value sent) would be shown. Instead callbacks only record the
newest values and call :meth:`CoalescingWorker.wake`; the worker runs ``job`` once per
wake-up *burst*: any number of wakes while a job runs collapse into exactly one more run,
which reads the newest values. So a session's work queue never holds more than one item,
and the final value of a drag is always computed last.

Why the sessions share threads: one thread per session means 15-30 CPU-bound threads per
process taking turns on the interpreter lock. numpy hands the lock back around most of its
small operations, so every frame was cut into many slices that other sessions' threads
grabbed: more switches, colder caches, and each frame took longer than it would alone
(measured in the issue 11 note). A session's worker is therefore a *place in a queue*:
:class:`ComputePool` keeps ``threads`` threads (default :data:`COMPUTE_THREADS`) and a
first-in first-out queue of the sessions that have a wake pending. A session is in the
queue at most once and never runs on two threads at once; after its run, a session woken
again goes to the back, so 30 students dragging share the threads round-robin and none
waits for more than one run of each other session.
"""

from __future__ import annotations

import collections
import logging
import os
import threading
from collections.abc import Callable

__all__ = ["COMPUTE_THREADS", "CoalescingWorker", "ComputePool"]

_log = logging.getLogger(__name__)

COMPUTE_THREADS = max(1, int(os.environ.get("ROBOLAB_COMPUTE_THREADS", "2") or 2))
"""Compute threads per process shared by its sessions (``ROBOLAB_COMPUTE_THREADS``). Two:
one session's long run (a robot switch, an arm simulation) does not hold up the others,
and two CPU-bound threads contend far less than thirty."""


class ComputePool:
    """Threads that run the pending jobs of many :class:`CoalescingWorker` in turn."""

    def __init__(self, threads: int = COMPUTE_THREADS, *, name: str = "robolab-compute") -> None:
        self._cond = threading.Condition()
        self._queue: collections.deque[CoalescingWorker] = collections.deque()
        self._threads = [
            threading.Thread(target=self._loop, name=f"{name}-{i}", daemon=True)
            for i in range(max(1, int(threads)))
        ]
        for t in self._threads:
            t.start()

    @property
    def threads(self) -> int:
        """Number of compute threads."""
        return len(self._threads)

    def _enqueue(self, w: CoalescingWorker) -> None:
        # Called with self._cond held (the workers share the pool's lock).
        if not w._queued and not w._running and not w._closed:
            w._queued = True
            self._queue.append(w)
            self._cond.notify()

    def _loop(self) -> None:
        while True:
            # Why a method per job: its locals (the worker, hence its whole session) are gone
            # when it returns, so a thread waiting for the next job keeps no closed tab alive.
            self._run_one()

    def _run_one(self) -> None:
        with self._cond:
            self._cond.wait_for(lambda: bool(self._queue))
            w = self._queue.popleft()
            w._queued = False
            if w._closed or not w._pending:
                return
            # Consume every wake so far: the job reads the newest inputs itself.
            w._pending = False
            w._running = True
            w._thread = threading.current_thread()
        try:
            w._job()
        except Exception:  # the job reports its own errors; this is a last resort
            _log.exception("robolab worker job failed")
        finally:
            with self._cond:
                w._running = False
                w._thread = None
                w._runs += 1
                if w._pending:
                    self._enqueue(w)  # woken during the run: to the back of the queue
                self._cond.notify_all()


_pool: ComputePool | None = None
_pool_lock = threading.Lock()


def shared_pool() -> ComputePool:
    """This process's compute pool (started on first use)."""
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ComputePool()
        return _pool


class CoalescingWorker:
    """Run ``job()`` on a compute thread after :meth:`wake`, coalescing wakes."""

    def __init__(
        self,
        job: Callable[[], None],
        *,
        name: str = "robolab-worker",
        pool: ComputePool | None = None,
    ) -> None:
        self._job = job
        self.name = name
        """Name of the session the worker runs for (in logs)."""
        self._pool = pool or shared_pool()
        self._cond = self._pool._cond
        self._pending = False  # a wake arrived that no run has consumed yet
        self._queued = False  # in the pool's queue
        self._running = False
        self._closed = False
        self._runs = 0
        self._thread: threading.Thread | None = None  # the compute thread running the job

    @property
    def runs(self) -> int:
        """Number of completed runs of ``job`` (including runs that raised)."""
        with self._cond:
            return self._runs

    @property
    def alive(self) -> bool:
        """Whether the worker still takes wakes (until :meth:`close` and its last run)."""
        with self._cond:
            return not self._closed or self._running

    def wake(self) -> None:
        """Ask for one more run; cheap and safe from any thread, never blocks on the job."""
        with self._cond:
            if self._closed:
                return
            self._pending = True
            self._pool._enqueue(self)

    def idle(self) -> bool:
        """True when no run is in progress or pending."""
        with self._cond:
            return not self._pending and not self._running

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until no run is in progress or pending; False on timeout or when closed."""
        with self._cond:
            ok = self._cond.wait_for(
                lambda: self._closed or (not self._pending and not self._running), timeout
            )
            return bool(ok) and not self._closed

    def close(self, timeout: float | None = 2.0) -> None:
        """Stop taking wakes; waits up to ``timeout`` for a run in progress (unless called
        from that run). Pending wakes are dropped."""
        with self._cond:
            self._closed = True
            self._pending = False
            self._cond.notify_all()
            if self._thread is not threading.current_thread():
                self._cond.wait_for(lambda: not self._running, timeout)
