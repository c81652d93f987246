"""Running a tab's cheap widget callbacks where viser receives them (no thread hand-off).

viser runs a plain ``def`` callback of a browser event on its 32-thread pool: each slider
event costs a ``submit`` (a future, a queue put, a worker thread woken and the interpreter
lock handed to it) for a callback that only records the value and wakes the session's
worker (:meth:`robolab.app.session.Session.record`, a few microseconds). With 30 students
dragging at 20 edits/s that hand-off was ~4 % of a studio process's CPU (issue 11, py-spy
``--gil``), and pool threads finishing out of order could record an older value after a
newer one (the coalescing worker then recomputed, but the extra run was wasted).

viser's ``async def`` callbacks run on its event loop, but they cannot serve here: viser
also calls a widget's callbacks when the *studio* assigns ``handle.value``, synchronously on
the assigning thread, and :class:`robolab.app.widgets.Echo` relies on that to skip the
studio's own assignments; an ``async`` callback would run later on another thread.

So a tab's GUI gets :class:`InlineCallbacks` as its executor: callbacks marked with
:func:`inline` run at once on the calling thread (viser's event loop, in arrival order), all
others go to viser's pool as before. Only callbacks that never block may be marked: they
must not wait for the browser (a local-storage read), for a lock held across slow work, or
for the event loop itself.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any, TypeVar

__all__ = ["InlineCallbacks", "inline", "install", "local_only"]

F = TypeVar("F", bound=Callable[..., Any])

_MARK = "_robolab_inline"


def inline(fn: F) -> F:
    """Mark ``fn`` as a callback that may run on viser's event loop (it never blocks)."""
    setattr(fn, _MARK, True)
    return fn


class InlineCallbacks(Executor):
    """An executor that runs :func:`inline` callbacks at once and hands the rest to ``pool``."""

    def __init__(self, pool: Any) -> None:
        self.pool = pool
        """The executor the other callbacks go to (viser's thread pool)."""

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> Future[Any]:
        if not getattr(fn, _MARK, False):
            return self.pool.submit(fn, *args, **kwargs)
        done: Future[Any] = Future()
        try:
            done.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # reported by viser's done-callback, as from its pool
            done.set_exception(exc)
        return done

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        # The pool is viser's (shared by every tab): the server shuts it down.
        return None


def install(gui: Any) -> bool:
    """Give ``gui`` (a tab's ``client.gui``) an :class:`InlineCallbacks` executor over the one
    it has; whether it was installed (False when ``gui`` has no executor to wrap)."""
    pool = getattr(gui, "_thread_executor", None)
    if pool is None:
        return False
    if not isinstance(pool, InlineCallbacks):
        gui._thread_executor = InlineCallbacks(pool)
    return True


def local_only(handle: Any) -> bool:
    """Stop viser from echoing ``handle``'s browser edits to "the other clients" when the
    handle belongs to one tab (it was made on ``client.gui``); whether it was stopped.

    viser queues every edit of an input again, as an update for every client but the sender
    (``sync_cb``, for GUIs shared by all tabs). On a tab's own GUI that message goes into
    the sender's own queue, where its sender-exclusion drops it, after a buffer push and an
    event-loop wake-up: ~10 us per slider event for nothing (issue 11, measured with one
    slider on viser 1.1.1). A handle of the shared ``server.gui`` keeps its echo."""
    from viser import ClientHandle

    impl = getattr(handle, "_impl", None)
    owner = getattr(getattr(impl, "gui_api", None), "_owner", None)
    if impl is None or not isinstance(owner, ClientHandle):
        return False
    impl.sync_cb = None
    return True
