"""How ``robolab serve`` stays calm under hostile clients and tab reloads (issue 10).

What viser leaves to the log (a Traceback per hostile message or malformed frame) or to
the allocator (memory kept after every tab), and what robolab does about it.

Checked against viser 1.1.1 (:data:`CHECKED_VISER`) and websockets 16.1; every wrap below
checks that viser's internals are as described and, when they are not, logs one line and
leaves viser's own behaviour (fail safe: the studio then works as without this module).

Why each wrap is needed (viser 1.1.1, ``viser/infra/_infra.py`` and ``viser/_gui_api.py``):

- **GUI updates.** Every incoming message runs as an asyncio task that nobody awaits
  (``handle_incoming`` -> ``event_loop.create_task(..._handle_incoming_message(...))``), so
  any exception in a handler is logged by asyncio as "Task exception was never retrieved"
  with a Traceback, one per message: a tab sending a string to a slider floods the log.
  ``GuiApi._handle_gui_updates`` raises for a value it cannot cast (``float('abc')``), an
  unhashable uuid (``dict.get([...])``), ``updates`` that is not a dict, and a property the
  widget lacks (``assert hasattr``); and it *accepts* any other property the browser never
  sends (``disabled``, ``min``, ``options``) and stores it on the widget. Each GuiApi
  registers that handler with ``register_handler(GuiUpdateMessage, ...)`` on its
  connection (``client.gui``) or on the server (``server.gui``); :func:`guard_client` and
  :func:`install` replace the registration by a gate (``_update_gate``) that lets through
  only ``{"value": v}`` with ``v`` of the widget's kind (see :func:`update_problem`; NaN
  and infinities count as not a number: the browser's sliders and number boxes never send
  them) and drops the rest. Ranges are not checked here (that is the inputs' table).
- **Gizmo and camera poses.** viser stores a pose of the wrong length as sent, and the
  studio's next own assignment to that gizmo fails (:func:`message_problem`): such messages
  (and gizmo poses with NaN or infinities) are dropped before any handler sees them.
- **Any other handler.** Other client messages (button holds with an unhashable uuid,
  file transfers, ...) can raise the same way; the connection's and the server's
  ``_handle_incoming_message`` are wrapped so an exception there is a dropped message too,
  never a Traceback.
- **Dropped messages are counted per client** and logged as ONE line at most every
  :data:`LOG_EVERY` seconds ("robolab guard: client-3: dropped 12 input messages ..."), the
  rest when the tab closes.
- **Malformed frames.** viser's receive loop (``_message_consumer``) raises on a frame it
  cannot decode; websockets then logs "connection handler failed" with a Traceback and
  closes the connection with 1011 (which is right). :class:`_FrameFailureCondenser`, a
  filter on the ``websockets.server`` logger, turns those records into one short line
  (rate-limited like the above) when the exception came from the receive loop; a failure
  anywhere else (a bug, e.g. in sending) keeps its Traceback.
- **Wrong-length tuples.** viser's deserializer warns with the whole value in the text when
  a camera or gizmo pose has the wrong length, one warning per distinct value; that one
  warning line is ignored on the receive side (``_quiet_deserialization_warnings``).
- **plotly.js for every tab.** ``GuiApi.add_plotly`` reads the 4.8 MB plotly.min.js from
  disk for every new tab (``_setup_plotly_js`` is per GuiApi) and decodes it into a 9.6 MB
  string (it holds a character beyond Latin-1), on a thread-pool thread. Those buffers were
  the main feeder of the RSS growth over tab reloads: :func:`share_plotly_js` sends one
  cached copy instead (same message, same place in the stream).
- **The allocator.** What stays per tab is viser encoding that 4.8 MB script for each
  connection (msgpack, then zstd). glibc raises its mmap threshold to the size of the
  largest freed block (up to 32 MB), after which such buffers come from the heap arenas
  and their holes are kept: :func:`tune_allocator` pins the threshold at 128 KiB (glibc's
  default start value), so blocks that large are mmapped and returned when freed.
- **Closed tabs.** viser warns once per connection "Queued a ... on a closed connection"
  when something is pushed after the tab closed. :meth:`ClientGuard.alive` lets the studio
  skip building a studio for a tab that is gone; the pushes that are still in flight when a
  tab closes (a studio being built, a worker's frame) are made inside viser's own
  ``sanctioned_dead_writes()`` scope from the moment the connection closes until the studio
  says its session is closed (:func:`session_closed`). A push after that still warns.

Per-connection wraps are made by an infra-level connect callback (registered by
:func:`install`), which viser runs before it reads the connection's first message, so no
message of a tab ever reaches the unwrapped handlers. :func:`guard_client` gives the
connection the session's name and returns its :class:`ClientGuard`.
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import math
import threading
import time
import weakref
from collections.abc import Callable
from typing import Any

__all__ = [
    "CHECKED_VISER",
    "LOG_EVERY",
    "MAX_TEXT",
    "ClientGuard",
    "ascii_js",
    "guard_client",
    "install",
    "message_problem",
    "plotly_js",
    "session_closed",
    "share_plotly_js",
    "tune_allocator",
    "update_problem",
]

CHECKED_VISER = "1.1.1"
"""The viser version whose internals this module was checked against."""

LOG_EVERY = 10.0
"""Seconds between two log lines about one client's dropped messages (and between two lines
about malformed frames)."""

MAX_TEXT = 2_000
"""Longest text [characters] a text box accepts from the browser (robolab's text boxes hold
numbers; a lesson answer fits easily)."""

_log = logging.getLogger("robolab.app")
_WS_LOGGER = "websockets.server"

_warned: set[str] = set()
_warned_lock = threading.Lock()


def _warn_once(key: str, text: str) -> None:
    """Log ``text`` once per process (viser's internals are not as expected)."""
    with _warned_lock:
        if key in _warned:
            return
        _warned.add(key)
    import viser

    _log.warning(
        "robolab guard: %s (viser %s; checked against %s): left to viser's own handling",
        text,
        getattr(viser, "__version__", "?"),
        CHECKED_VISER,
    )


def _short(value: Any, limit: int = 40) -> str:
    """``repr(value)`` cut to ``limit`` characters (hostile values can be 100k long)."""
    try:
        text = repr(value)
    except Exception:  # a repr that raises is hostile too
        text = f"<{type(value).__name__}>"
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- counting and logging what was dropped --------------------------------------------------


class _DropLog:
    """Counts one client's dropped messages; logs one line at most every LOG_EVERY s.

    Called on viser's event loop (the handlers) and from the disconnect callback; the lock
    makes the count exact whichever thread calls.
    """

    def __init__(self, name: str, every: float = LOG_EVERY) -> None:
        self.name = name
        self.every = every
        self.total = 0
        self._pending = 0
        self._last_reason = ""
        self._last_log = -math.inf
        self._since = time.monotonic()
        self._lock = threading.Lock()

    def drop(self, reason: str) -> None:
        """Count one dropped message (``reason`` says why, for the log line)."""
        with self._lock:
            self.total += 1
            self._pending += 1
            self._last_reason = reason
            now = time.monotonic()
            due = now - self._last_log >= self.every
            if due:
                line = self._line_locked(now)
        if due:
            _log.warning("%s", line)

    def flush(self) -> None:
        """Log what was dropped since the last line (the tab closed)."""
        with self._lock:
            if not self._pending:
                return
            line = self._line_locked(time.monotonic())
        _log.warning("%s", line)

    def _line_locked(self, now: float) -> str:
        n, span = self._pending, now - self._since
        line = (
            f"robolab guard: {self.name}: dropped {n} input message(s) that do not fit their "
            f"widget in the last {span:.0f} s ({self.total} in all; last: {self._last_reason})"
        )
        self._pending = 0
        self._last_log = now
        self._since = now
        return line


# -- what a GUI update may carry ------------------------------------------------------------


def _number_problem(value: Any) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return f"value {_short(value)} is not a number"
    if not math.isfinite(value):
        return f"value {_short(value)} is not a finite number"
    return None


def update_problem(handle: Any, updates: Any) -> str | None:
    """Why the GUI update ``updates`` does not fit widget ``handle``; None when it fits.

    The browser only ever sends ``{"value": v}`` (viser client: ``Generated.tsx``,
    ``Button.tsx``, ``ButtonGroup.tsx``). ``v`` must be of the widget's kind, judged by the
    widget's current value as viser does: a bool for checkboxes and buttons, a finite
    number (not a bool) for sliders and number boxes, one of the options for dropdowns and
    button groups, a string of at most :data:`MAX_TEXT` characters for text boxes, a list
    of the same length of such items for vectors, colours and multi-sliders. Widgets whose
    value is of another type (an upload button) accept no update from here.
    """
    if not isinstance(updates, dict):
        return f"updates {_short(updates)} is not a mapping"
    if set(updates) != {"value"}:
        keys = ", ".join(sorted(_short(k, 20) for k in updates)) or "nothing"
        return f"updates {keys} instead of the value"
    value = updates["value"]
    impl = getattr(handle, "_impl", None)
    current = getattr(impl, "value", None)
    label = _short(getattr(getattr(impl, "props", None), "label", "?"), 30)
    what = f"{type(handle).__name__.removeprefix('Gui').removesuffix('Handle').lower()} {label}"
    problem = _value_problem(current, value, getattr(getattr(impl, "props", None), "options", None))
    return None if problem is None else f"{what}: {problem}"


def _value_problem(current: Any, value: Any, options: Any) -> str | None:
    if isinstance(current, bool):
        return None if isinstance(value, bool) else f"value {_short(value)} is not true/false"
    if isinstance(current, (int, float)):
        return _number_problem(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            return f"value {_short(value)} is not text"
        if isinstance(options, tuple):
            return None if value in options else f"value {_short(value)} is not an option"
        if len(value) > MAX_TEXT:
            return f"text of {len(value)} characters (at most {MAX_TEXT})"
        return None
    if isinstance(current, tuple):
        if not isinstance(value, (list, tuple)) or len(value) != len(current):
            return f"value {_short(value)} is not {len(current)} numbers"
        for v in value:
            p = _number_problem(v)
            if p is not None:
                return p
        return None
    return f"the widget takes no value from the browser (got {_short(value)})"


def _no_echo_to_others(handle: Any) -> None:
    """Drop viser's "sync the other clients" step of a tab's own widget.

    viser gives every input a ``sync_cb`` that queues the new value for all *other*
    clients of the widget's scope. A widget built on ``client.gui`` has no other client:
    the message goes into the tab's own buffer marked "not for this tab" and is skipped on
    the way out, after costing a buffer push and an event-loop wake-up for every slider
    event (5 % of a worker's CPU with 30 students dragging, issue 11). Checked against
    viser 1.1.1: ``sync_cb`` is only read by ``_handle_gui_updates``.
    """
    impl = getattr(handle, "_impl", None)
    if impl is not None and getattr(impl, "sync_cb", None) is not None:
        impl.sync_cb = None


def _update_gate(
    gui_api: Any,
    original: Callable[..., Any],
    drops: Callable[[int], Any],
    count_bad_uuid: bool,
    tab_scope: bool = False,
) -> Callable[..., Any]:
    """What stands in for a GuiApi's ``_handle_gui_updates`` registration: checks the
    update, then awaits viser's handler. A coroutine function, as viser's dispatcher tests
    with ``inspect.iscoroutinefunction`` (an object with an async ``__call__`` fails it)."""

    async def gate(client_id: int, message: Any) -> None:
        uuid = getattr(message, "uuid", None)
        if not isinstance(uuid, str):
            # Both the server's and the tab's gate see it: the tab's counts it.
            if count_bad_uuid:
                drops(client_id).drop(f"GUI update for uuid {_short(uuid)}")
            return
        handle = gui_api._gui_input_handle_from_uuid.get(uuid)
        if handle is None:
            return  # not a widget of this scope (viser ignores it too)
        problem = update_problem(handle, getattr(message, "updates", None))
        if problem is not None:
            drops(client_id).drop(problem)
            return
        if tab_scope:
            _no_echo_to_others(handle)
        await original(client_id, message)

    gate._robolab_gate = True  # type: ignore[attr-defined]
    return gate


def _gate_gui_updates(
    handler_owner: Any,
    drops: Callable[[int], Any],
    *,
    count_bad_uuid: bool = True,
    tab_scope: bool = False,
) -> bool:
    """Replace the GuiUpdateMessage registrations of ``handler_owner`` (a viser websocket
    connection or server) by gates; False when viser's internals differ. ``tab_scope``:
    the owner is one tab's connection, whose handlers are that tab's ``client.gui``."""
    from viser import _messages

    handlers = getattr(handler_owner, "_incoming_handlers", None)
    if not isinstance(handlers, dict):
        _warn_once("handlers", "viser's message handlers are not where expected")
        return False
    found = False
    callbacks = handlers.get(_messages.GuiUpdateMessage, [])
    for i, cb in enumerate(list(callbacks)):
        if getattr(cb, "_robolab_gate", False):
            found = True
            continue
        api = getattr(cb, "__self__", None)
        if getattr(cb, "__name__", "") != "_handle_gui_updates" or not isinstance(
            getattr(api, "_gui_input_handle_from_uuid", None), dict
        ):
            continue
        if not inspect.iscoroutinefunction(cb):
            _warn_once("gui-updates", "viser's GUI update handler is not a coroutine")
            return False
        # In place: viser's dispatcher reads this list on every message. viser never
        # unregisters a GuiApi's update handler (checked in 1.1.1), so the swap is safe.
        callbacks[i] = _update_gate(api, cb, drops, count_bad_uuid, tab_scope)
        found = True
    if not found:
        _warn_once("gui-updates", "no GUI update handler of viser's to guard")
    return found


def _vector_problem(name: str, value: Any, length: int, finite: bool) -> str | None:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        return f"{name} {_short(value)} is not {length} numbers"
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return f"{name} {_short(value)} is not {length} numbers"
        if finite and not math.isfinite(v):
            return f"{name} {_short(value)} is not {length} finite numbers"
    return None


_POSES: dict[str, tuple[bool, tuple[tuple[str, int], ...]]] = {
    # message type: (finite numbers only, ((field, length), ...))
    "TransformControlsUpdateMessage": (True, (("wxyz", 4), ("position", 3))),
    "ViewerCameraMessage": (
        False,
        (("wxyz", 4), ("position", 3), ("look_at", 3), ("up_direction", 3)),
    ),
}


def message_problem(message: Any) -> str | None:
    """Why a gizmo or camera message does not fit; None when it fits (or is another type).

    viser stores a gizmo's pose as sent (``handle._impl.wxyz = np.array(message.wxyz)``),
    also when it has the wrong length (its deserializer only warns), after which the
    studio's own ``gizmo.wxyz = ...`` fails (``np.allclose`` of a 4- and a 50-vector); the
    camera's pose likewise. So a pose must have the right length of numbers, and a gizmo's
    must be finite (a drag in the browser gives finite numbers). The camera's numbers may
    be anything a browser might send while its canvas is being laid out (its first camera
    message opens the session: refusing it would leave the tab without a studio).
    """
    kind = type(message).__name__
    spec = _POSES.get(kind)
    if spec is None:
        return None
    finite, fields = spec
    for name, length in fields:
        problem = _vector_problem(name, getattr(message, name, None), length, finite)
        if problem is not None:
            return f"{kind}: {problem}"
    return None


def _catch_all(handler_owner: Any, drops: Callable[[int], Any], *, count: bool = True) -> bool:
    """Wrap ``handler_owner._handle_incoming_message``: a gizmo or camera message that does
    not fit (:func:`message_problem`) is dropped before any handler sees it, and a handler's
    exception is a dropped message, not an unretrieved task exception. ``count``: whether
    this wrapper counts the dropped misfits (the server's and the tab's wrappers both see
    every message of a tab; the tab's counts). False when viser's internals differ."""
    original = getattr(handler_owner, "_handle_incoming_message", None)
    if original is None or not inspect.iscoroutinefunction(original):
        _warn_once("incoming", "viser's _handle_incoming_message is not a coroutine")
        return False
    if getattr(original, "_robolab_guard", False):
        return True

    async def guarded(client_id: int, message: Any) -> None:
        problem = message_problem(message)
        if problem is not None:
            if count:
                drops(client_id).drop(problem)
            return
        try:
            await original(client_id, message)
        except Exception as exc:
            drops(client_id).drop(
                f"{type(message).__name__} raised {type(exc).__name__}: {_short(str(exc), 60)}"
            )

    guarded._robolab_guard = True  # type: ignore[attr-defined]
    # An instance attribute shadows the method: viser's handle_incoming looks it up on
    # every message (client_connection._handle_incoming_message(...)).
    handler_owner._handle_incoming_message = guarded
    return True


# -- malformed frames ----------------------------------------------------------------------


def _from_receive_loop(exc_info: Any) -> BaseException | None:
    """The exception of ``exc_info`` when it was raised in viser's receive loop, else None."""
    if not isinstance(exc_info, tuple) or len(exc_info) != 3 or exc_info[1] is None:
        return None
    exc = exc_info[1]
    tb = exc.__traceback__
    while tb is not None:
        if tb.tb_frame.f_code.co_name == "_message_consumer":
            return exc
        tb = tb.tb_next
    return None


class _FrameFailureCondenser(logging.Filter):
    """On the websockets server logger: "connection handler failed" + Traceback, when viser's
    receive loop could not decode a frame, becomes one line (at most every LOG_EVERY s,
    with a count); every other record passes unchanged."""

    def __init__(self, every: float = LOG_EVERY) -> None:
        super().__init__("robolab-guard")
        self.every = every
        self.total = 0
        self._pending = 0
        self._last = -math.inf
        self._last_reason = ""
        self._lock = threading.Lock()

    def filter(self, record: logging.LogRecord) -> bool:
        if record.msg != "connection handler failed":
            return True
        exc = _from_receive_loop(record.exc_info)
        if exc is None:
            return True  # not a malformed frame: keep the Traceback (a bug to see)
        with self._lock:
            self.total += 1
            self._pending += 1
            self._last_reason = f"{type(exc).__name__}: {_short(str(exc), 80)}"
            now = time.monotonic()
            if now - self._last < self.every:
                return False
            n, self._pending, self._last = self._pending, 0, now
            args = (n, self.total, self._last_reason)
        record.msg = self.LINE
        record.args = args
        record.levelno, record.levelname = logging.WARNING, "WARNING"
        record.exc_info, record.exc_text, record.stack_info = None, None, None
        return True

    LINE = (
        "robolab guard: closed %d connection(s) that sent a frame viser cannot decode "
        "(%d in all; last: %s)"
    )

    def flush(self) -> None:
        """Log the connections closed since the last line (at exit)."""
        with self._lock:
            n, self._pending = self._pending, 0
            args = (n, self.total, self._last_reason)
        if n:
            logging.getLogger(_WS_LOGGER).warning(self.LINE, *args)


_condenser: _FrameFailureCondenser | None = None
_condenser_lock = threading.Lock()


def _install_condenser() -> None:
    global _condenser
    with _condenser_lock:
        if _condenser is None:
            import atexit

            _condenser = _FrameFailureCondenser()
            logging.getLogger(_WS_LOGGER).addFilter(_condenser)
            atexit.register(_condenser.flush)


# -- per client ----------------------------------------------------------------------------


class ClientGuard:
    """The guard of one connection: its drop count and whether the tab is still there."""

    def __init__(self, connection: Any, name: str) -> None:
        self._connection = weakref.ref(connection)
        self.drops = _DropLog(name)
        """Dropped messages of this client."""
        self._hold = contextlib.ExitStack()
        self._hold_lock = threading.Lock()
        self._released = False

    @property
    def name(self) -> str:
        """The name used in log lines (the session's name)."""
        return self.drops.name

    @name.setter
    def name(self, name: str) -> None:
        self.drops.name = name

    def _buffer(self) -> Any:
        conn = self._connection()
        return None if conn is None else conn.get_message_buffer()

    def alive(self) -> bool:
        """Whether the tab is still connected (False once viser closed its message buffer).

        Cheap (a few attribute reads): meant to be called before and between the steps of
        a studio build.
        """
        try:
            buf = self._buffer()
        except Exception:
            return True  # viser's internals differ: assume connected, as viser would
        return buf is not None and not buf.done

    def _on_buffer_done(self) -> None:
        # Called by viser's set_done (event loop): from now until closed(), pushes of the
        # session (worker, runner, a build in progress) to the dead buffer are expected.
        with self._hold_lock:
            if self._released:
                return
            with contextlib.suppress(Exception):
                self._hold.enter_context(self._buffer().sanctioned_dead_writes())

    def closed(self) -> None:
        """The studio closed this tab's session: a push from now on warns again (a bug)."""
        with self._hold_lock:
            self._released = True
            self._hold.close()


def session_closed(client: Any) -> None:
    """The studio closed the session of ``client`` (or built none): see ClientGuard.closed."""
    g = _guards.get(getattr(client, "_websock_connection", None))
    if g is not None:
        g.closed()


def _hold_when_done(connection: Any, guard: ClientGuard) -> None:
    """Make viser's ``set_done()`` of the connection's buffer open the guard's quiet scope."""
    try:
        buf = connection.get_message_buffer()
        original = buf.set_done
        buf.sanctioned_dead_writes  # noqa: B018 (checks that viser has the scope)
    except Exception:
        _warn_once("set-done", "viser's per-client message buffer is not as expected")
        return

    def set_done() -> None:
        guard._on_buffer_done()
        original()

    # An instance attribute shadows the method: viser calls buffer.set_done() when the
    # connection ends (and when the server stops).
    buf.set_done = set_done


_guards: weakref.WeakKeyDictionary[Any, ClientGuard] = weakref.WeakKeyDictionary()
_guards_lock = threading.Lock()


def _guard_connection(connection: Any, name: str) -> ClientGuard:
    """Wrap the handlers of one viser websocket connection (idempotent)."""
    with _guards_lock:
        g = _guards.get(connection)
        if g is not None:
            return g
        g = _guards[connection] = ClientGuard(connection, name)
    # drops(client_id): a connection only dispatches its own client's messages.
    _gate_gui_updates(connection, lambda _cid: g.drops, tab_scope=True)
    _catch_all(connection, lambda _cid: g.drops)
    _hold_when_done(connection, g)
    return g


def guard_client(client: Any, name: str) -> ClientGuard:
    """Guard ``client`` (a ``viser.ClientHandle``) and name it ``name`` in log lines.

    After :func:`install` the connection is already guarded (from its first message on);
    this names it and returns its :class:`ClientGuard`. Without :func:`install` it wraps
    the handlers now. Also makes the client's GUI send the cached plotly.js
    (:func:`share_plotly_js`). Fail safe: with unexpected viser internals it logs once and
    returns a guard that wraps nothing.
    """
    conn = getattr(client, "_websock_connection", None)
    if conn is None:
        _warn_once("client", "a client without a websocket connection")
        conn = client
    g = _guard_connection(conn, name)
    g.name = name
    gui = getattr(client, "gui", None)
    if gui is not None:
        share_plotly_js(gui)
    return g


def install(server: Any) -> None:
    """Guard a ``viser.ViserServer``: malformed frames, its own GUI's updates, every client.

    Also pins the allocator's mmap threshold (:func:`tune_allocator`). Call once, right
    after creating the server and before clients connect. Idempotent.
    """
    _install_condenser()
    _quiet_deserialization_warnings()
    tune_allocator()
    infra = getattr(server, "_websock_server", None)
    if infra is None or not callable(getattr(infra, "on_client_connect", None)):
        _warn_once("server", "viser's websocket server is not where expected")
        return
    if getattr(infra, "_robolab_guarded", False):
        return
    infra._robolab_guarded = True
    by_client: dict[int, ClientGuard] = {}
    strays: dict[int, _DropLog] = {}

    def drops_for(client_id: int) -> _DropLog:
        # Server-scoped handlers see every client's messages: count them for that client.
        g = by_client.get(client_id)
        if g is not None:
            return g.drops
        return strays.setdefault(client_id, _DropLog(f"client-{client_id}"))

    _gate_gui_updates(infra, drops_for, count_bad_uuid=False)
    _catch_all(infra, drops_for, count=False)

    async def on_connect(conn: Any) -> None:
        # viser's infra runs connect callbacks before it starts reading the connection, and
        # after its own (which made the ClientHandle and its GuiApi): nothing gets past.
        cid = getattr(conn, "client_id", -1)
        by_client[cid] = _guard_connection(conn, f"client-{cid}")

    async def on_disconnect(conn: Any) -> None:
        cid = getattr(conn, "client_id", -1)
        g = by_client.pop(cid, None)
        if g is not None:
            g.drops.flush()
        d = strays.pop(cid, None)
        if d is not None:
            d.flush()

    infra.on_client_connect(on_connect)
    infra.on_client_disconnect(on_disconnect)


_quieted = False


def _quiet_deserialization_warnings() -> None:
    """Ignore viser's "[viser] ... does not match annotation" warning on the RECEIVE side.

    ``_prepare_for_deserialization`` (viser/infra/_messages.py) warns, with the value in the
    text, when a client sends a tuple field (camera pose, gizmo pose) of the wrong length,
    and passes the value on. Each distinct value prints a new warning (a 100,000-element
    list prints in full): a flood. The filter is pinned to that one ``warnings.warn`` line,
    found in viser's source, so the same warning about what robolab SENDS (serialization)
    still shows.
    """
    global _quieted
    if _quieted:
        return
    import warnings

    try:
        from viser.infra import _messages as infra_messages

        lines, first = inspect.getsourcelines(infra_messages._prepare_for_deserialization)
        hits = [first + i for i, line in enumerate(lines) if "warnings.warn(" in line]
    except Exception:
        hits = []
    if len(hits) != 1:
        _warn_once("deserialize", "viser's deserialization warning is not where expected")
        return
    warnings.filterwarnings(
        "ignore",
        message=r"\[viser\] .* does not match annotation",
        category=UserWarning,
        module=r"viser\.infra\._messages",
        lineno=hits[0],
    )
    _quieted = True


# -- memory per tab ------------------------------------------------------------------------

_plotly_js: str | None = None
_plotly_lock = threading.Lock()


def ascii_js(source: str) -> str:
    """``source`` with each non-ASCII character written as a ``\\uXXXX`` escape; unchanged
    when it has a character beyond U+FFFF (no four-digit escape) or none at all.

    Why: plotly.min.js has 25 non-ASCII characters (CJK calendar names, "µ", U+FFFD), all in
    regular-expression literals, where the escape means the same character. With them
    CPython stores the 4.8-million-character text at two bytes per character (9.6 MB) and,
    the first time msgspec encodes it for a tab, keeps a UTF-8 copy beside it (4.8 MB more,
    for the life of the process); pure ASCII is one byte per character and is its own UTF-8.
    """
    if source.isascii() or any(ord(c) > 0xFFFF for c in source):
        return source
    return "".join(c if c.isascii() else f"\\u{ord(c):04x}" for c in source)


def plotly_js() -> str:
    """plotly.min.js of the installed plotly, read once per process (as viser reads it)."""
    global _plotly_js
    with _plotly_lock:
        if _plotly_js is None:
            from pathlib import Path

            import plotly

            path = Path(plotly.__file__).parent / "package_data" / "plotly.min.js"
            _plotly_js = ascii_js(path.read_text(encoding="utf-8"))
        return _plotly_js


def share_plotly_js(gui: Any) -> bool:
    """Make ``gui`` (a client's ``GuiApi``) send the cached plotly.js on its first plot.

    Wraps ``gui.add_plotly``: on the first call it queues the same
    ``RunJavascriptMessage(source=plotly.min.js)`` viser would, from one copy per process,
    and sets viser's ``_setup_plotly_js`` flag so viser does not read the file again; then
    it calls viser's ``add_plotly``. False (and viser's behaviour) when viser's internals
    differ or plotly is not installed.
    """
    from viser import _messages

    original = getattr(gui, "add_plotly", None)
    iface = getattr(gui, "_websock_interface", None)
    if (
        original is None
        or iface is None
        or getattr(original, "_robolab_guard", False)
        or not isinstance(getattr(gui, "_setup_plotly_js", None), bool)
        or not callable(getattr(iface, "queue_message", None))
        or not hasattr(_messages, "RunJavascriptMessage")
    ):
        if not getattr(original, "_robolab_guard", False):
            _warn_once("plotly", "viser's plotly.js set-up is not as expected")
        return bool(getattr(original, "_robolab_guard", False))
    try:
        plotly_js()
    except Exception as exc:  # no plotly: viser raises its own ImportError on add_plotly
        _warn_once("plotly-js", f"plotly.min.js not readable ({exc})")
        return False

    queue = iface.queue_message

    def add_plotly(*args: Any, **kwargs: Any) -> Any:
        if not gui._setup_plotly_js:
            queue(_messages.RunJavascriptMessage(source=plotly_js()))
            gui._setup_plotly_js = True
        return original(*args, **kwargs)

    add_plotly._robolab_guard = True  # type: ignore[attr-defined]
    gui.add_plotly = add_plotly
    return True


M_MMAP_THRESHOLD = -3
"""glibc's ``mallopt`` parameter number of the mmap threshold (malloc.h)."""

MMAP_THRESHOLD = 128 * 1024
"""Blocks of this size [bytes] and larger are mmapped (glibc's default start value)."""

_tuned: bool | None = None


def tune_allocator() -> bool:
    """Pin glibc's mmap threshold at :data:`MMAP_THRESHOLD` for this process (once).

    Without it glibc raises the threshold to the largest block freed so far (viser's
    per-tab encoding of plotly.js: several MB), and later blocks of that size come from the
    heap arenas, whose freed holes stay resident. A threshold set by ``mallopt`` is fixed.
    Not on other C libraries (False), nor when ``MALLOC_MMAP_THRESHOLD_`` is set in the
    environment (the operator's value is kept; True).
    """
    global _tuned
    if _tuned is not None:
        return _tuned
    import os
    import sys

    if os.environ.get("MALLOC_MMAP_THRESHOLD_"):
        _tuned = True
        return True
    _tuned = False
    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
        mallopt.argtypes = (ctypes.c_int, ctypes.c_int)
        mallopt.restype = ctypes.c_int
        _tuned = bool(mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD))
    except (OSError, AttributeError):  # not glibc (musl has no mallopt of this kind)
        _tuned = False
    return _tuned
