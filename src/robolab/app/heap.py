"""Giving a departed class's memory back to the machine (glibc's allocator; no-ops elsewhere).

A studio process keeps its peak heap after students leave: CPython and numpy free the
sessions' objects, but glibc's malloc keeps the freed pages in its arenas for reuse, one
arena per thread that ever contended (up to eight per core). On the instructor's laptop that
looked like a leak (+17 % resident memory after 30 students left, issue 11; it never grew
over 1000 reloads, so it was retention, not a leak). Two calls fix it:

- :func:`limit_arenas` caps the arenas at two (``mallopt(M_ARENA_MAX)``) before the studio's
  threads start, so freed memory is not scattered over thirty thread arenas;
- :func:`trim_soon` asks glibc to return free pages (``malloc_trim(0)``) a moment after a
  session closes (once per burst of closes: a class leaving at the bell trims once).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import threading
from typing import Any

__all__ = ["limit_arenas", "trim_now", "trim_soon", "trims"]

_log = logging.getLogger(__name__)

_M_ARENA_MAX = -8  # glibc's malloc.h
_TRIM_DELAY_S = 0.5

_libc: Any = None
_lock = threading.Lock()
_timer: threading.Timer | None = None
_trims = 0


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


def trim_soon(delay_s: float = _TRIM_DELAY_S) -> None:
    """:func:`trim_now` ``delay_s`` after the last call (a burst of calls trims once)."""
    global _timer
    if not _glibc():
        return
    with _lock:
        if _timer is not None:
            _timer.cancel()
        # Why a timer thread: a trim walks the whole heap (milliseconds); it must not run on
        # viser's event loop, where disconnect callbacks run, nor once per closing tab.
        _timer = threading.Timer(delay_s, _trim_logged)
        _timer.daemon = True
        _timer.start()


def trims() -> int:
    """Trims :func:`trim_soon` has run in this process."""
    with _lock:
        return _trims


def _trim_logged() -> None:
    global _trims
    with _lock:
        _trims += 1
    try:
        trim_now()
    except Exception:  # never let housekeeping take a studio down
        _log.exception("robolab: malloc_trim failed")
