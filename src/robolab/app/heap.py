"""Giving a departed class's memory back to the machine.

A studio process keeps its peak heap after students leave. On the instructor's laptop that
looked like a leak (+17 % resident memory after 30 students left, issue 11; it never grew
over 1000 reloads, so it was retention, not a leak). Measured in one warm studio process
after 30 students of ``robolab loadtest`` left (VmRSS over the start): +34.4 MiB, of which

- 10.8 MiB were the sessions themselves, still there: a session with its panes, widgets and
  callbacks is a web of reference cycles, which only the interpreter's cyclic collector
  frees, and its oldest generation (where a session's objects are after a few seconds) is
  collected only once it has grown by a quarter, which thirty sessions do not make it do;
- 2.9 MiB more were those sessions' freed pages in glibc's heap (returned by a trim once
  the collection has freed them);
- the other ~21 MiB stay: pages that hold a few live objects among freed ones (CPython's
  small-object arenas, 11 MiB; glibc's heap), viser's thread pool (32 threads, ~1 MiB) and
  the SQLite connection each of those threads opened on the class directory (~1.4 MiB). A
  second class reuses them (a two-process studio measured +0.6 % after a second class of 30).

So :func:`trim_soon`, called when a session closes, runs once per burst of closes (a class
leaving at the bell releases once) a moment after the last one: a full ``gc.collect()``,
then ``malloc_trim(0)`` (glibc returns free pages). :func:`limit_arenas` caps glibc's malloc
arenas at two (``mallopt(M_ARENA_MAX)``) before the studio's threads start, so freed memory
is not scattered over thirty thread arenas. The glibc calls are no-ops on other C libraries;
the collection runs everywhere.

A full collection walks every object the collector tracks: ~107,000 in a studio that has
served nobody yet, ~50 ms with the interpreter lock held, which every student of the
process would feel as a late frame each time someone leaves. :func:`freeze_startup`
(``gc.freeze()``, once the studio is built, in the processes that only serve) moves those
objects out of the collector's sight, so a release walks the sessions' objects only (0.0 ms
with no session). It is for a process that exists to serve: what is frozen is never
collected, so a test process that builds many studios does not freeze.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import gc
import logging
import threading
from typing import Any

__all__ = [
    "collected",
    "freeze_startup",
    "limit_arenas",
    "release_now",
    "trim_now",
    "trim_soon",
    "trims",
]

_log = logging.getLogger(__name__)

_M_ARENA_MAX = -8  # glibc's malloc.h
_TRIM_DELAY_S = 0.5

_libc: Any = None
_lock = threading.Lock()
_timer: threading.Timer | None = None
_trims = 0
_collected = 0


def _glibc() -> Any:
    global _libc
    if _libc is None:
        try:
            lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            _libc = lib if hasattr(lib, "malloc_trim") and hasattr(lib, "mallopt") else False
        except OSError:
            _libc = False
    return _libc


def limit_arenas(n: int = 2) -> bool:
    """Cap glibc's malloc arenas at ``n`` for this process; whether it applied."""
    lib = _glibc()
    return bool(lib) and bool(lib.mallopt(_M_ARENA_MAX, int(n)))


def trim_now() -> bool:
    """Return the heap's free pages to the system now; whether glibc released any."""
    lib = _glibc()
    return bool(lib) and bool(lib.malloc_trim(0))


def freeze_startup() -> int:
    """Collect, then freeze every object alive now (imports, the robot, the studio): later
    collections skip them. The number of objects frozen. Only in a process that serves."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def release_now() -> int:
    """Free unreachable reference cycles (a full collection), then :func:`trim_now`; the
    number of unreachable objects the collection found."""
    found = gc.collect()
    trim_now()
    return found


def trim_soon(delay_s: float = _TRIM_DELAY_S) -> None:
    """:func:`release_now` ``delay_s`` after the last call (a burst of calls releases once)."""
    global _timer
    with _lock:
        if _timer is not None:
            _timer.cancel()
        # Why a timer thread: a full collection and a trim walk every object and the whole
        # heap (tens of milliseconds with the GIL held); they must not run on viser's event
        # loop, where disconnect callbacks run, nor once per closing tab.
        _timer = threading.Timer(delay_s, _release_logged)
        _timer.daemon = True
        _timer.start()


def trims() -> int:
    """Releases :func:`trim_soon` has run in this process."""
    with _lock:
        return _trims


def collected() -> int:
    """Unreachable objects those releases found, in all (the departed sessions' cycles)."""
    with _lock:
        return _collected


def _release_logged() -> None:
    global _trims, _collected
    try:
        found = release_now()
    except Exception:  # never let housekeeping take a studio down
        _log.exception("robolab: releasing memory failed")
        found = 0
    with _lock:
        _trims += 1
        _collected += found
