"""One background thread per student session that recomputes from the newest inputs.

viser runs plain ``def`` GUI callbacks on a shared 32-thread pool, where they can overlap
and finish out of order, and the browser sends a slider value every 50 ms while it is
dragged. If every callback recomputed, a drag would queue stale work and the last value
to finish (not the last value sent) would be shown. Instead callbacks only record the
newest values and call :meth:`CoalescingWorker.wake`; this worker runs ``job`` once per
wake-up *burst*: any number of wakes while a job runs collapse into exactly one more run,
which reads the newest values. So the work queue never holds more than one item, and the
final value of a drag is always computed last.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable

__all__ = ["CoalescingWorker"]

_log = logging.getLogger(__name__)


class CoalescingWorker:
    """Run ``job()`` on a private daemon thread after :meth:`wake`, coalescing wakes."""

    def __init__(self, job: Callable[[], None], *, name: str = "robolab-worker") -> None:
        self._job = job
        self._cond = threading.Condition()
        self._pending = False  # a wake arrived that no run has consumed yet
        self._running = False
        self._closed = False
        self._runs = 0
        self._thread = threading.Thread(target=self._loop, name=name, daemon=True)
        self._thread.start()

    @property
    def runs(self) -> int:
        """Number of completed runs of ``job`` (including runs that raised)."""
        with self._cond:
            return self._runs

    @property
    def alive(self) -> bool:
        """Whether the worker thread is still running."""
        return self._thread.is_alive()

    def wake(self) -> None:
        """Ask for one more run; cheap and safe from any thread, never blocks on the job."""
        with self._cond:
            if self._closed:
                return
            self._pending = True
            self._cond.notify_all()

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
        """Stop the thread after the current run (if any); pending wakes are dropped."""
        with self._cond:
            self._closed = True
            self._pending = False
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout)

    def _loop(self) -> None:
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._pending or self._closed)
                if self._closed:
                    self._cond.notify_all()
                    return
                # Consume every wake so far: the job reads the newest inputs itself.
                self._pending = False
                self._running = True
            try:
                self._job()
            except Exception:  # the job reports its own errors; this is a last resort
                _log.exception("robolab worker job failed")
            finally:
                with self._cond:
                    self._running = False
                    self._runs += 1
                    self._cond.notify_all()
