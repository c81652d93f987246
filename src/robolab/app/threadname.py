"""The operating system's name of a thread: what ``top -H``, ``/proc/PID/task/TID/comm`` and
py-spy show.

Python 3.11 names a thread for Python only (``threading.Thread.name``): the kernel sees every
thread of a studio process as ``python3``. ``robolab loadtest`` reads the kernel's per-thread
CPU counters to say where a pushed frame's CPU goes (the compute threads, viser's event loop,
the arm ticker; issue 11), so the threads that matter give the kernel their names too:
:func:`set_native_name` on the thread itself, :func:`name_event_loop` for viser's event-loop
thread (started inside viser). Linux only (``prctl(PR_SET_NAME)``, 15 bytes); elsewhere both
do nothing and say so.
"""

from __future__ import annotations

import ctypes
import sys
from typing import Any

__all__ = ["EVENT_LOOP", "name_event_loop", "native_name", "set_native_name"]

EVENT_LOOP = "rl-viser-loop"
"""Native name of a studio process's viser event-loop thread."""

_PR_SET_NAME = 15  # linux/prctl.h
_NAME_MAX = 15  # the kernel's TASK_COMM_LEN (16) less the terminating NUL
_libc: Any = None


def native_name(name: str) -> str:
    """The kernel's form of a robolab thread name: ``robolab-`` shortened to ``rl-`` (so the
    number of ``robolab-compute-1`` survives the 15-byte limit), ASCII, cut to 15 bytes."""
    if name.startswith("robolab-"):
        name = "rl-" + name[len("robolab-") :]
    return name.encode("ascii", "replace")[:_NAME_MAX].decode("ascii")


def set_native_name(name: str) -> bool:
    """Give the calling thread ``native_name(name)`` in the kernel; whether it applied."""
    global _libc
    if not sys.platform.startswith("linux"):
        return False
    try:
        if _libc is None:
            _libc = ctypes.CDLL(None, use_errno=True)
        return _libc.prctl(_PR_SET_NAME, native_name(name).encode("ascii"), 0, 0, 0) == 0
    except (OSError, AttributeError):  # no prctl in this libc
        return False


def name_event_loop(server: Any) -> bool:
    """Name the event-loop thread of ``server`` (a ``viser.ViserServer``) :data:`EVENT_LOOP`,
    from that thread (it runs the call soon); whether the call was scheduled."""
    ws = getattr(server, "_websock_server", None)
    loop = getattr(ws, "_background_event_loop", None)
    call = getattr(loop, "call_soon_threadsafe", None)
    if not callable(call):
        return False
    try:
        call(set_native_name, EVENT_LOOP)
    except RuntimeError:  # the loop is closed
        return False
    return True
