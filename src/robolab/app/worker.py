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

Why the threads take turns (:data:`COMPUTE_OVERLAP`): two threads of one process running
frames at once on two cores fight over the interpreter lock at every numpy call that hands
it back, and each frame then cost up to twice the CPU of a frame run alone (issue 11:
``compute_single`` of the load test's drag, 1 vs 2 threads unpinned: 0.92 vs 1.67-2.26 ms
of CPU per frame in the bad runs; with one lock around each frame 1.04-1.21 ms). So a
thread starts a job only when no other job of this process started less than
``overlap`` seconds ago: short frames run one after the other, and a long run (a robot
switch, an arm preview) still holds the others up for no more than ``overlap``.
"""

from __future__ import annotations

import collections
import logging
import os
import threading
import time
from collections.abc import Callable

from .threadname import set_native_name

__all__ = ["COMPUTE_OVERLAP", "COMPUTE_THREADS", "CoalescingWorker", "ComputePool"]

_log = logging.getLogger(__name__)

COMPUTE_THREADS = max(1, int(os.environ.get("ROBOLAB_COMPUTE_THREADS", "2") or 2))
"""Compute threads per process shared by its sessions (``ROBOLAB_COMPUTE_THREADS``). Two:
one session's long run (a robot switch, an arm simulation) does not hold up the others,
and two CPU-bound threads contend far less than thirty."""

COMPUTE_OVERLAP = max(0.0, float(os.environ.get("ROBOLAB_COMPUTE_OVERLAP_MS", "20") or 20) / 1e3)
"""How long a job runs before a second compute thread of the process may start another [s]
(``ROBOLAB_COMPUTE_OVERLAP_MS``; 0: the threads never wait for each other). See the module
docstring: a frame takes a few milliseconds, an arm preview tens to hundreds."""


class ComputePool:
    """Threads that run the pending jobs of many :class:`CoalescingWorker` in turn."""

    def __init__(
        self,
        threads: int = COMPUTE_THREADS,
        *,
        name: str = "robolab-compute",
        overlap: float = COMPUTE_OVERLAP,
    ) -> None:
        lock = threading.RLock()
        self._cond = threading.Condition(lock)
        """The workers' state (shared with every :class:`CoalescingWorker` of the pool)."""
        # Why a second condition on the same lock: the pool's threads wait on it for a job
        # and for their turn, so the notify_all that ends every run (for wait_idle and
        # close) does not wake an idle thread to take the next job from the thread that
        # just finished one (a hand-over to another core for nothing).
        self._work = threading.Condition(lock)
        # Why a third: a thread waiting for its turn (another thread's job is young) has a
        # timeout that says when it may start, so a new wake has nothing to tell it. Woken
        # by every enqueue, it took the interpreter lock once per student edit just to wait
        # again, cutting into the frame being computed (issue 11, py-spy --gil under load:
        # Condition.notify was 5.6 % of a studio process's held lock).
        self._turn = threading.Condition(lock)
        self._overlap = float(overlap)
        self._started: dict[int, float] = {}  # thread id -> start of its job [monotonic s]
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

    def _enqueue(self, w: CoalescingWorker, *, notify: bool = True) -> None:
        # Called with self._cond held (the workers share the pool's lock).
        if not w._queued and not w._running and not w._closed:
            w._queued = True
            self._queue.append(w)
            if notify:
                self._work.notify()

    def _turn_in(self) -> float:
        """Seconds until this thread may start a job (<= 0: now); with the lock held."""
        if not self._started or self._overlap <= 0:
            return 0.0
        return max(self._started.values()) + self._overlap - time.monotonic()

    def _loop(self) -> None:
        # The kernel's name too (top -H, /proc; robolab loadtest splits the CPU by it).
        set_native_name(threading.current_thread().name)
        while True:
            # Why a method per job: its locals (the worker, hence its whole session) are gone
            # when it returns, so a thread waiting for the next job keeps no closed tab alive.
            self._run_one()

    def _run_one(self) -> None:
        me = threading.get_ident()
        with self._cond:
            while True:
                if not self._queue:
                    self._work.wait()
                    continue
                wait = self._turn_in()
                if wait <= 0:
                    break
                # Another thread's job is young: wait for it to turn long (when it ends, that
                # thread takes the next job itself).
                self._turn.wait(wait)
            w = self._queue.popleft()
            w._queued = False
            if w._closed or not w._pending:
                return
            # Consume every wake so far: the job reads the newest inputs itself.
            w._pending = False
            w._running = True
            w._thread = threading.current_thread()
            self._started[me] = time.monotonic()
        try:
            w._job()
        except Exception:  # the job reports its own errors; this is a last resort
            _log.exception("robolab worker job failed")
        finally:
            with self._cond:
                del self._started[me]
                w._running = False
                w._thread = None
                w._runs += 1
                if w._pending:
                    # Woken during the run: to the back of the queue, taken by this thread
                    # (it is about to look for a job) unless the queue holds older ones.
                    self._enqueue(w, notify=False)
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
