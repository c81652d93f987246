"""An even class over the worker processes: a busier worker hands a new connection over.

``SO_REUSEPORT`` gives each new connection to a worker by a hash of its addresses, so a class
of 30 splits like a coin tossed 30 times: 18/12 or worse in about one run in three
(binomial odds; 16/14, 18/12, 18/12 and 17/13 seen in load tests). Each worker is bound to
one core (:mod:`robolab.app.workers`), so the busier one runs out of CPU while the other
idles, and its students' plots lag.

So every worker counts its open connections in a table the workers share
(:class:`Handoff.counts`, shared memory made by the parent). A worker that accepts a
connection while it holds at least :data:`MARGIN` more than the least busy worker passes the
connection's socket to that worker (``SCM_RIGHTS`` over a datagram socket pair the parent
made) before reading a byte of it, and forgets it; the other worker serves it as one of its
own (asyncio's ``connect_accepted_socket`` with the websockets server's own protocol
factory), and never passes it on again. The browser sees one TCP connection, answered by
the other process. Anything that fails (the other worker restarting, a full socket buffer)
keeps the connection where it arrived, as before.

Why not a balancer process in front: it would copy every byte of every frame once more;
here the kernel keeps the connection and only the socket changes hands, once.
"""

from __future__ import annotations

import array
import asyncio
import contextlib
import logging
import socket
import threading
from typing import Any

__all__ = ["MARGIN", "NOT_READY", "Handoff", "install", "make_handoffs"]

_log = logging.getLogger("robolab.app")

MARGIN = 1
"""A worker keeps a new connection unless it holds this many more than the least busy one
(a connection handed over is never passed on again, so nothing goes to and fro)."""
NOT_READY = 1 << 30
"""A worker's count while it starts (or restarts): never the least busy."""


class Handoff:
    """One worker's end of the class's connection table and socket pairs (picklable until
    :meth:`start`: the parent makes one per worker and sends it to the process)."""

    def __init__(self, index: int, counts: Any, inbox: socket.socket, outboxes: list[Any]) -> None:
        self.index = index
        """This worker's place in :attr:`counts`."""
        self.counts = counts
        """Open connections per worker (shared memory with a lock:
        ``multiprocessing.Array('i', n)``)."""
        self.inbox = inbox
        """Datagram socket this worker receives handed-over connections on."""
        self.outboxes = outboxes
        """Per worker, the datagram socket that reaches its inbox (None for this worker)."""
        self._adopting: set[int] = set()  # fds received, waiting for their connection_made
        self._lock = threading.Lock()
        self._ws_server: Any = None  # the websockets Server of this worker's studio

    def __getstate__(self) -> dict[str, Any]:
        # What the worker process needs (the sockets and the table go by multiprocessing's
        # own reduction); the lock and the bookkeeping are made anew there.
        return {k: getattr(self, k) for k in ("index", "counts", "inbox", "outboxes")}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state)  # type: ignore[misc]

    # -- the decision (connection_made) ------------------------------------------------------

    def target(self) -> int | None:
        """The worker a new connection should go to, or None to keep it here."""
        counts = list(self.counts)
        mine = counts[self.index]
        best = min(range(len(counts)), key=lambda i: (counts[i], i != self.index))
        if best == self.index or mine - counts[best] < MARGIN:
            return None
        return best

    def adopt_or_keep(self, fd: int) -> bool:
        """For the socket ``fd`` of a connection just accepted: True when it was passed to
        another worker (the caller drops it without reading), False to serve it here."""
        with self._lock:
            if fd in self._adopting:  # handed to this worker (and counted by the sender)
                self._adopting.discard(fd)
                return False
        to = self.target()
        if to is not None and self._send(to, fd):
            self._add(to, 1)  # counted at once: the next connection anywhere sees it there
            return True
        self._add(self.index, 1)
        return False

    def closed(self) -> None:
        """A connection served here ended."""
        self._add(self.index, -1)

    def _add(self, i: int, n: int) -> None:
        # Why the table's own lock: the sender counts a connection for the receiver.
        with self.counts.get_lock():
            self.counts[i] += n

    def _send(self, to: int, fd: int) -> bool:
        box = self.outboxes[to]
        if box is None:
            return False
        try:
            box.sendmsg([b"c"], [(socket.SOL_SOCKET, socket.SCM_RIGHTS, array.array("i", [fd]))])
        except OSError as exc:  # the other worker gone or its inbox full: keep it here
            _log.debug("robolab: could not hand a connection to worker %d: %s", to, exc)
            return False
        return True

    # -- the receiving side -----------------------------------------------------------------

    def bind(self, ws_server: Any) -> None:
        """The studio's websockets ``Server`` (its ``serve()`` object's ``server``), which
        handed-over connections join."""
        self._ws_server = ws_server

    def start(self) -> None:
        """Take handed-over connections from now on (the studio listens): this worker's
        count drops its :data:`NOT_READY` mark (keeping the connections it kept while it
        started) and a daemon thread reads the inbox."""
        if self._ws_server is None:
            raise RuntimeError("Handoff.start() before bind(): no server to serve on")
        for box in self.outboxes:
            if box is not None:
                box.setblocking(False)  # a full inbox must not stall the event loop
        self._add(self.index, -NOT_READY)
        threading.Thread(target=self._receive, name="robolab-handoff", daemon=True).start()

    def _receive(self) -> None:
        size = socket.CMSG_SPACE(array.array("i").itemsize)
        while True:
            try:
                _msg, anc, _flags, _addr = self.inbox.recvmsg(1, size)
            except OSError:
                return  # the inbox was closed: the worker is stopping
            for level, kind, data in anc:
                if level == socket.SOL_SOCKET and kind == socket.SCM_RIGHTS:
                    fds = array.array("i")
                    fds.frombytes(data[: len(data) - len(data) % fds.itemsize])
                    for fd in fds:
                        self._adopt(fd)

    def _adopt(self, fd: int) -> None:
        server = self._ws_server.server  # asyncio.Server of the websockets server
        loop = server.get_loop()
        sock = socket.socket(fileno=fd)
        with self._lock:
            self._adopting.add(fd)

        async def serve() -> None:
            try:
                # Why the private factory: it is the one websockets gave create_server (it
                # ties the connection to the server's handler and its shutdown).
                await loop.connect_accepted_socket(server._protocol_factory, sock)
            except Exception as exc:  # a connection closed in between: nothing to serve
                with self._lock:
                    self._adopting.discard(fd)
                self._add(self.index, -1)
                _log.debug("robolab: a handed-over connection could not be served: %s", exc)
                with contextlib.suppress(OSError):
                    sock.close()

        asyncio.run_coroutine_threadsafe(serve(), loop)


def make_handoffs(ctx: Any, n: int) -> list[Handoff]:
    """One :class:`Handoff` per worker of ``n`` (``ctx``: the multiprocessing context the
    workers are started with), every worker marked not ready."""
    counts = ctx.Array("i", [NOT_READY] * n)
    pairs = [socket.socketpair(socket.AF_UNIX, socket.SOCK_DGRAM) for _ in range(n)]
    return [
        Handoff(i, counts, pairs[i][0], [None if j == i else pairs[j][1] for j in range(n)])
        for i in range(n)
    ]


_HANDOFF: Handoff | None = None


def install(handoff: Handoff) -> type:
    """Make ``handoff`` this process's and return the websockets connection class that
    consults it (for ``serve(create_connection=...)``)."""
    global _HANDOFF
    _HANDOFF = handoff
    from websockets.asyncio.server import ServerConnection

    class HandoffConnection(ServerConnection):
        """A websockets server connection that may pass its socket to a less busy worker
        before reading from it (see the module docstring)."""

        _handed = False
        _counted = False

        def connection_made(self, transport: asyncio.BaseTransport) -> None:
            h = _HANDOFF
            sock = transport.get_extra_info("socket")
            if h is not None and sock is not None:
                # SCM_RIGHTS gives the other worker its own descriptor of the connection
                self._handed = h.adopt_or_keep(sock.fileno())
                self._counted = not self._handed
            if self._handed:
                # No byte was read: closing this end sends nothing (the other worker holds
                # the same connection open), and no handler was started for it.
                transport.abort()  # type: ignore[attr-defined]
                return
            super().connection_made(transport)

        def connection_lost(self, exc: Exception | None) -> None:
            if self._handed:
                return
            if self._counted and _HANDOFF is not None:
                _HANDOFF.closed()
            super().connection_lost(exc)

    return HandoffConnection
