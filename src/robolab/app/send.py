"""Putting a pane's part on the wire: the few places robolab goes past viser's setters.

viser 1.1's ``GuiUplotHandle.data`` setter casts every series to float64 numpy (8 bytes per
sample, sent raw and uncompressed); :func:`set_uplot` sends the compact form of
:mod:`robolab.app.wire` (float32 arrays, lists with None for gaps) as it is. It sets the
handle's stored props and queues the same ``GuiUpdateMessage`` the setter would, so the
handle reads back what the browser got; :func:`rebuild_uplot` replaces a chart whose series,
axes or padding change (see its docstring for the client race it avoids); :func:`set_wxyz`
turns a scene node without the setter's closeness test; :func:`send_at_once` lets a tab's
frames leave as soon as they are pushed, without viser's zero-length waits between windows
(:class:`_ZeroWaits`) and without the lost wake-up of its buffer's event
(:class:`_LoopSafeEvent`). Checked against viser 1.1.1 (pinned <1.2).
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

import msgspec
from viser import _messages

from .widgets import empty_plot

_encode = msgspec.msgpack.Encoder().encode

__all__ = [
    "packed",
    "rebuild_uplot",
    "send_at_once",
    "set_if_changed",
    "set_uplot",
    "set_wxyz",
]


def send_at_once(client: Any) -> bool:
    """Let the messages of ``client`` (one tab's ``viser.ClientHandle``) go out as soon as
    they are pushed; whether it applied (False for a shared server or other internals).

    After each send, viser's per-client buffer waits ``window_duration_sec`` (1/60 s) before
    it looks for the next message, so that messages pushed one by one go out together. A
    session pushes each frame inside one ``atomic()`` block, which is one window already;
    the wait only held the next frame back by up to 16.7 ms and cost the event loop one
    more timer wake-up per frame. ``robolab loadtest --clients 30``, 6 alternating pairs on
    a noisy 2-core VM (issue 11 note): median p50 40.5 -> 23.7 ms, p95 95.4 -> 78.6 ms, CPU
    per pushed frame 3.16 -> 3.01 ms, bytes per push unchanged; 30 arms playing unchanged.
    viser's shared broadcast buffer keeps its window. With the window at 0, the buffers'
    waits between windows are cut to one bare loop turn (:class:`_ZeroWaits`, once per
    process), and the tab's buffer gets an event that another thread can set without a lost
    wake-up (:class:`_LoopSafeEvent`)."""
    conn = getattr(client, "_websock_connection", None)
    get = getattr(conn, "get_message_buffer", None)
    buf = get() if callable(get) else None
    if buf is None or not isinstance(getattr(buf, "window_duration_sec", None), float):
        return False
    buf.window_duration_sec = 0.0
    _skip_zero_waits()
    _loop_safe_event(buf)
    return True


class _LoopSafeEvent(asyncio.Event):
    """A message buffer's "new message" event that another thread may set without losing a
    wake-up.

    Why: viser's ``push`` sets the buffer's ``asyncio.Event`` directly from the pushing
    thread (a session's compute thread), then once more on the event loop through
    ``call_soon_threadsafe`` (at once, or when the atomic block ends). ``asyncio.Event``
    is not thread-safe: when the direct ``set`` lands between the sender's ``wait`` finding
    the flag clear and registering itself, the flag is already true, so the loop's ``set``
    that follows wakes no one, and that tab's sender sleeps for good: a frozen studio (a tab
    of 100 reloads in the hostile test got no first plot in 180 s, on a busy CI run). Here a
    ``set`` from another thread only raises the flag (the loop's ``set`` always follows it),
    and a ``set`` on the loop wakes every waiter, whether or not the flag was up already.
    """

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self._home = loop

    def set(self) -> None:
        self._value = True
        if asyncio.events._get_running_loop() is not self._home:
            return  # another thread: viser's call_soon_threadsafe(set) wakes the waiters
        for fut in self._waiters:
            if not fut.done():
                fut.set_result(True)


def _loop_safe_event(buf: Any) -> bool:
    """Give message buffer ``buf`` a :class:`_LoopSafeEvent`; whether it has one now."""
    old = getattr(buf, "message_event", None)
    loop = getattr(buf, "event_loop", None)
    if isinstance(old, _LoopSafeEvent):
        return True
    if not isinstance(old, asyncio.Event) or not isinstance(loop, asyncio.AbstractEventLoop):
        return False
    new = _LoopSafeEvent(loop)
    new._value = old.is_set()
    buf.message_event = new
    # A sender already waiting on the old event wakes, clears the new one and waits on it.
    with contextlib.suppress(RuntimeError):  # a loop already closed has no sender to wake
        loop.call_soon_threadsafe(old.set)
    return True


class _ZeroWaits:
    """viser's message buffers' view of :mod:`asyncio`, whose ``wait`` with a zero timeout
    takes one bare turn of the loop (everything else is asyncio's own).

    Why: after every window it sends, a buffer's generator awaits ``asyncio.wait([flush],
    timeout=window_duration_sec)`` to let more messages gather. With the window at 0
    (:func:`send_at_once`) that wait gathers nothing, but still costs a future, a timer,
    callbacks on the flush task and two turns of the event loop, several times per frame (a
    frame's messages wake the sender more than once): about 6 waits per pushed frame with 15
    students dragging (cProfile of viser's event loop, issue 11). A zero timeout now gives
    the loop one bare turn (``asyncio.sleep(0)``: the other tabs' sends and receives still
    run between two windows of a busy tab, as they did) and returns the flush future's state
    as it is then, which is what the wait returned. Buffers with a window (viser's shared
    broadcast buffer) wait as before."""

    def __getattr__(self, name: str) -> Any:
        return getattr(asyncio, name)

    @staticmethod
    async def wait(fs: Any, *, timeout: float | None = None, **kw: Any) -> Any:
        if timeout is not None and timeout <= 0:
            futures = set(fs)
            await asyncio.sleep(0)
            done = {f for f in futures if f.done()}
            return done, futures - done
        return await asyncio.wait(fs, timeout=timeout, **kw)


def _skip_zero_waits() -> bool:
    """Give viser's message buffers :class:`_ZeroWaits` (once per process); whether it is
    in place (False when viser's internals differ from 1.1's)."""
    from viser.infra import _async_message_buffer as amb

    current = getattr(amb, "asyncio", None)
    if isinstance(current, _ZeroWaits):
        return True
    if current is not asyncio:
        return False
    amb.asyncio = _ZeroWaits()  # type: ignore[assignment]
    return True


def set_uplot(handle: Any, data: tuple[Any, ...]) -> None:
    """Show ``data`` (x, series...) in a uPlot chart without viser's float64 cast.

    The handle keeps ``data`` as given; the message carries the list series (constant lines,
    markers) already packed as msgpack (``msgspec.Raw``): the same bytes on the wire, but
    viser's serializer no longer walks them item by item (~130 us of the step chart's
    ~150 us per frame on this machine; its numpy arrays still go as raw buffers)."""
    impl = handle._impl
    if impl.removed:
        return
    impl.props.data = data
    handle._queue_update("data", packed(data))


def packed(data: tuple[Any, ...]) -> tuple[Any, ...]:
    """``data`` with every list series replaced by its msgpack encoding (``msgspec.Raw``),
    which msgspec copies into the message as it is."""
    return tuple(msgspec.Raw(_encode(s)) if isinstance(s, list) else s for s in data)


def set_if_changed(handle: Any, name: str, value: Any) -> bool:
    """Assign ``handle.<name> = value`` unless it already holds ``value``; True if sent.

    viser skips equal hashable props itself; this also skips the setter's work (and the
    property lookups) for the common case of an unchanged readout.
    """
    if getattr(handle, name) == value:
        return False
    setattr(handle, name, value)
    return True


def rebuild_uplot(handle: Any, data: tuple[Any, ...], **props: Any) -> Any:
    """A new uPlot chart in ``handle``'s place (same container, order and props, with
    ``props`` such as ``series``, ``axes`` or ``padding`` changed) showing ``data``; the old
    chart is removed. Returns the new handle.

    Why not assign the props: viser's client (uplot-react) makes the chart again when its
    series, axes or padding change, and when new data comes in the same batch of messages (a
    busy page batches them) it builds the new chart from the data it held before and keeps
    that x range: the new curve showed cut off at the old end (measured in Chromium with the
    second core busy: the step response's x scale stayed at the placeholder's [0, 1] while
    its data ran to 1.112 s, and viser keeps such a range as a user's zoom from then on).
    A chart of its own starts from its own data: it is made with a two-sample placeholder
    and gets ``data`` as an ordinary update (compact, as :func:`set_uplot` sends it), which
    the client either folds into the new chart before drawing it or applies as it applies
    every update while a slider moves.
    """
    impl = handle._impl
    gui = impl.gui_api
    kw = {
        k: getattr(handle, k)
        for k in (
            "mode", "title", "series", "bands", "scales", "axes", "legend", "cursor", "focus",
            "aspect", "height", "padding", "order", "visible",
        )
    }  # fmt: skip
    kw.update(props)
    # Why the container dance: viser adds to the calling thread's current container, and
    # this runs on a session's worker thread outside any ``with folder:`` block.
    snapshot = gui._snapshot_container_context()
    gui._set_container_uuid(impl.parent_container_id)
    try:
        new = gui.add_uplot(empty_plot(kw["series"]), **kw)
    finally:
        gui._restore_container_context(snapshot)
    handle.remove()
    set_uplot(new, data)
    return new


def set_wxyz(handle: Any, wxyz: Any) -> None:
    """Turn a scene node to the unit quaternion ``wxyz`` (w, x, y, z), as its ``wxyz`` setter
    would, without the setter's ``np.allclose`` against the pose it holds (~15 us, per
    joint and frame of every playing arm): the caller sends only joints that moved."""
    impl = handle._impl
    if impl.removed:
        return
    value = tuple(float(x) for x in wxyz)
    if len(value) != 4:
        raise ValueError(f"Expected vector of length 4, but got {len(value)} instead")
    impl.wxyz[:] = value
    impl.api._queue_scene_message(_messages.SetOrientationMessage(impl.name, value))
