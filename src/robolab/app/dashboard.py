"""The instructor's dashboard: the whole class live, and any student's design on the projector.

``robolab serve`` starts it beside the students' studio, on its own port of the loopback
interface (printed at start): a browser on the instructor's laptop opens it, no student
device can reach it. With ``--instructor-token`` it listens on the studio's address instead
and answers only under a secret path (``http://host:port/i/<token>/``); every other path,
and every websocket that does not come through it, is refused before viser sees it.

Each instructor tab gets a full studio (a :class:`~robolab.app.session.Session`, not linked
to the class: nothing the instructor does reaches a student) and the Class panel
(:mod:`robolab.app.panes.classboard`): the table of students, one s-plane with every
student's closed-loop poles, "Show this design" (loads a student's design into the
instructor's own studio), and the students' address as a QR code. The students' sessions
live in other processes (the studio's workers); what the dashboard shows comes from the
class directory's database, read twice a second by one thread (:class:`Dashboard`), so the
dashboard costs the students nothing but their 2 Hz snapshots.
"""

from __future__ import annotations

import contextlib
import hmac
import http
import io
import logging
import secrets
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import viser

from .widgets import make_server

if TYPE_CHECKING:
    from ..arm import Robot
    from ..classroom import Snapshot
    from ..lessons import Lesson

__all__ = ["POLL_S", "Dashboard", "new_token"]

_log = logging.getLogger("robolab.app")

POLL_S = 0.5
"""Seconds between two reads of the class directory (the table and s-plane refresh rate)."""

TOKEN_PREFIX = "/i/"
"""Path prefix of a token-protected dashboard."""


def new_token() -> str:
    """A fresh instructor token (URL-safe, 128 bits)."""
    return secrets.token_urlsafe(16)


@contextlib.contextmanager
def _token_gate(token: str | None) -> Iterator[None]:
    """While a ViserServer is made: its listening socket answers only under the token path.

    viser 1.1 serves its page and accepts websockets on any path, with
    ``websockets.asyncio.server.serve(..., process_request=viser_http_server)``; the gate
    wraps that ``process_request`` (the only per-request hook) for the server made inside
    this block. The client derives its websocket URL from the page's path, so a page opened
    under the token path connects under it too. Checked against viser 1.1.1 and websockets
    13-16.
    """
    if not token:
        yield
        return
    import websockets.asyncio.server as wss
    from websockets.datastructures import Headers
    from websockets.http11 import Response

    original = wss.serve
    prefix = f"{TOKEN_PREFIX}{token}"
    head = TOKEN_PREFIX.strip("/")

    def refuse() -> Response:
        body = b"Not found.\n"
        return Response(
            http.HTTPStatus.NOT_FOUND,
            "Not Found",
            Headers({"Content-Type": "text/plain", "Content-Length": str(len(body))}),
            body,
        )

    def gated(serve_process: Callable[..., Any] | None) -> Callable[..., Any]:
        def process(connection: Any, request: Any) -> Any:
            path = request.path.partition("?")[0]
            parts = path.split("/")  # ["", "i", "<token>", ...]
            given = parts[2] if len(parts) > 2 and parts[1] == head else ""
            if not hmac.compare_digest(given.encode(), str(token).encode()):
                return refuse()
            if request.headers.get("Upgrade") == "websocket":
                return None
            if serve_process is None:
                return None
            # viser serves files from its client build by path: the page itself lives at /.
            request.path = "/" + path[len(prefix) :].lstrip("/")
            return serve_process(connection, request)

        return process

    def serve(*args: Any, process_request: Any = None, **kw: Any) -> Any:
        return original(*args, process_request=gated(process_request), **kw)

    wss.serve = serve  # type: ignore[assignment, misc]
    try:
        yield
    finally:
        wss.serve = original  # type: ignore[misc]


class Dashboard:
    """The instructor's server (see the module docstring)."""

    def __init__(
        self,
        class_dir: Path | str,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        token: str | None = None,
        student_urls: tuple[str, ...] = (),
        robot: Robot | None = None,
        lessons: tuple[Lesson, ...] = (),
        poll_s: float = POLL_S,
    ) -> None:
        from ..classroom import ClassStore

        self.store = ClassStore(class_dir)
        """The class directory (read by the poll thread)."""
        self.token = token
        """The instructor token (None: loopback only, no token)."""
        self.student_urls = student_urls
        """Addresses the students type (shown with a QR code)."""
        self._robot = robot
        self._lessons = lessons
        self._poll_s = poll_s
        self._lock = threading.Lock()
        self._views: dict[int, Any] = {}
        self._snaps: dict[str, Snapshot] = {}
        self._stop = threading.Event()
        with _token_gate(token):
            self.server = make_server(
                host, port, label="robolab instructor", brand_color=(120, 60, 160)
            )
        self.host = host
        """Bind address."""
        self.port: int = self.server.get_port()
        """Port bound."""
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)
        self._thread = threading.Thread(target=self._poll, name="robolab-dashboard", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """The address the instructor opens."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        path = f"{TOKEN_PREFIX}{self.token}/" if self.token else ""
        return f"http://{host}:{self.port}/{path.lstrip('/')}"

    def _on_connect(self, client: viser.ClientHandle) -> None:
        from .panes.classboard import ClassBoard
        from .session import Session

        try:
            session = Session(
                client,
                robot=self._robot,
                name=f"instructor-{client.client_id}",
                lessons=self._lessons,
            )
            board = ClassBoard(session, self.student_urls)
        except Exception:
            _log.exception("robolab: could not build the dashboard for tab %s", client.client_id)
            return
        with self._lock:
            self._views[client.client_id] = (session, board)
            snaps = list(self._snaps.values())
        board.update(snaps)

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            view = self._views.pop(client.client_id, None)
        if view is not None:
            view[0].close()

    @property
    def views(self) -> int:
        """Instructor tabs open."""
        with self._lock:
            return len(self._views)

    def boards(self) -> list[Any]:
        """The Class panes of the open instructor tabs."""
        with self._lock:
            return [board for _s, board in self._views.values()]

    def snapshots(self) -> list[Snapshot]:
        """The class as last read (every session seen, newest first per name order)."""
        with self._lock:
            return list(self._snaps.values())

    def _poll(self) -> None:
        since: float | None = None
        while not self._stop.wait(self._poll_s):
            try:
                fresh = self.store.snapshots(since)
            except Exception as exc:  # a locked or broken class directory: try again later
                _log.warning("robolab dashboard: cannot read the class directory: %s", exc)
                continue
            if since is not None and not fresh:
                continue
            now = time.time()
            with self._lock:
                for s in fresh:
                    self._snaps[s.session_key] = s
                    since = max(since or 0.0, s.updated)
                # Students who left more than ten minutes ago leave the table.
                for k in [
                    k for k, s in self._snaps.items() if not s.connected and now - s.updated > 600
                ]:
                    del self._snaps[k]
                snaps = list(self._snaps.values())
                boards = [board for _s, board in self._views.values()]
            for board in boards:
                try:
                    board.update(snaps)
                except Exception:
                    _log.exception("robolab dashboard: updating a tab failed")

    def stop(self) -> None:
        """Stop polling, close the instructor tabs' sessions and the server."""
        self._stop.set()
        self._thread.join(5)
        with self._lock:
            views = list(self._views.values())
            self._views.clear()
        for session, _board in views:
            session.close()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
        self.store.close()

    def __enter__(self) -> Dashboard:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()
