"""One simulated student: a websocket tab that reads every frame and drags one input.

All students of a load test share one asyncio event loop (one thread): a frame is stamped
with the clock the moment ``recv`` hands it over, decoded (:mod:`.wsclient`), applied to the
student's :class:`~robolab.tools.wsclient.View`, and read back by the probe's decoder
(:mod:`.probes`) into the student's :class:`~robolab.tools.editlog.EditLog`. Edits go out on
a fixed schedule (``t0 + k / rate``), like a hand dragging a slider through viser's 50 ms
throttle; how late the loop sent them is kept, so an overloaded client shows up in the
report instead of silently lowering the load.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import Callable
from typing import Any

from .editlog import EditLog
from .probes import LoadTestError, Plan, Probe
from .wsclient import Changes, View, Widget, camera_message, decode_frame, gui_update, ws_url
from .wsclient import subprotocol as _subprotocol

__all__ = ["BACKEND_HEADER", "Student"]

BACKEND_HEADER = "X-Robolab-Backend"
"""Response header a load balancer may add to the websocket handshake to name the backend
(deploy/nginx.conf and deploy/haproxy.cfg do)."""

Pred = Callable[[View, Changes | None], bool]


class Student:
    """A browser tab without a browser (see the module docstring)."""

    def __init__(self, index: int, url: str, probe: Probe, students: int) -> None:
        self.index = index
        """Position in the class (0-based)."""
        self.url = ws_url(url)
        """Websocket address."""
        self.probe = probe
        """What this student drags."""
        self.students = students
        """Class size (sets this student's phase in the sweep)."""
        self.view = View()
        """The page as last received."""
        self.log = EditLog()
        """Edits and answers."""
        self.plan: Plan | None = None
        """Candidates and decoder, once :meth:`make_plan` ran."""
        self.backend = ""
        """The balancer's backend header of the handshake ("" without a balancer)."""
        self.t_connect = 0.0
        """Clock when the connection was started [s]."""
        self.t_first_plot: float | None = None
        """Clock of the first frame showing a root locus [s]."""
        self.error = ""
        """Why the student dropped out ("" while fine)."""
        self.frames = 0
        """Websocket messages received."""
        self.bytes = 0
        """Bytes received."""
        self.window: tuple[float, float] | None = None
        """Measuring window (clock) for the per-window counters below."""
        self.window_bytes = 0
        """Bytes received inside the window."""
        self.push_sizes: list[int] = []
        """Sizes of the frames inside the window that carried what the probe reads [bytes]."""
        self.send_lag: list[float] = []
        """How late each edit went out against its schedule [s]."""
        self.decode_errors = 0
        """Frames that could not be decoded."""
        self.decode_error = ""
        """The first decoding failure ("" when none)."""
        self._ws: Any = None
        self._reader: asyncio.Task[None] | None = None
        self._changed = asyncio.Condition()
        self._last_changes: Changes | None = None
        self._closing = False

    # -- connection ------------------------------------------------------------------------

    async def connect(self, timeout: float) -> None:
        """Open the websocket and send the first camera (viser then builds the session)."""
        from websockets.asyncio.client import connect

        self.t_connect = time.perf_counter()
        try:
            # Like a browser: no keepalive pings (a busy server must not be cut off for a
            # late pong), no compression (viser does not offer it), no message size limit
            # (plotly.min.js arrives as one 1.7 MB frame).
            self._ws = await asyncio.wait_for(
                connect(
                    self.url,
                    subprotocols=[_subprotocol()],
                    max_size=None,
                    compression=None,
                    ping_interval=None,
                    open_timeout=timeout,
                ),
                timeout,
            )
        except (OSError, TimeoutError) as exc:
            self.error = f"could not connect to {self.url}: {type(exc).__name__}: {exc}"
            raise LoadTestError(self.error) from exc
        except Exception as exc:  # websockets' InvalidHandshake, InvalidStatus, ...
            self.error = f"websocket handshake with {self.url} failed: {exc}"
            raise LoadTestError(self.error) from exc
        response = getattr(self._ws, "response", None)
        if response is not None:
            self.backend = str(response.headers.get(BACKEND_HEADER, ""))
        await self._ws.send(camera_message())
        self._reader = asyncio.create_task(self._read())

    async def close(self) -> None:
        """Close the tab."""
        self._closing = True
        if self._ws is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._ws.close(), 10.0)
        if self._reader is not None:
            self._reader.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await self._reader

    async def _read(self) -> None:
        ws = self._ws
        try:
            while True:
                data = await ws.recv()
                t = time.perf_counter()
                if not isinstance(data, bytes):
                    continue
                self._on_frame(t, data)
                async with self._changed:
                    self._changed.notify_all()
        except asyncio.CancelledError:
            raise
        except Exception as exc:
            if not self.error and not self._closing:
                self.error = f"connection lost: {type(exc).__name__}: {exc}"
            async with self._changed:
                self._changed.notify_all()

    def _on_frame(self, t: float, data: bytes) -> None:
        self.frames += 1
        self.bytes += len(data)
        try:
            messages = decode_frame(data)
        except ValueError:
            self.decode_errors += 1
            return
        ch = self.view.apply(messages)
        self._last_changes = ch
        w = self.window
        inside = w is not None and w[0] <= t <= w[1]
        if inside:
            self.window_bytes += len(data)
            if self.probe.is_push(ch):
                self.push_sizes.append(len(data))
        if self.t_first_plot is None and ch.plot_uuids and self.probe.first_plot(self.view):
            self.t_first_plot = t
        plan = self.plan
        if plan is not None:
            try:
                shown = plan.decode(self.view, ch)
            except Exception as exc:  # a page the decoder does not understand: count it
                self.decode_errors += 1
                self.decode_error = self.decode_error or f"{type(exc).__name__}: {exc}"
                return
            if shown is not None:
                if shown < 0:
                    self.log.unmatched += 1
                else:
                    self.log.observe(t, shown)

    # -- what probes use -------------------------------------------------------------------

    async def set(self, widget: Widget, value: Any) -> None:
        """Send an edit of ``widget`` (the page shows it at once, as the browser does)."""
        if self._ws is None:
            raise LoadTestError("not connected")
        widget.value = value
        await self._ws.send(gui_update(widget.uuid, value))

    async def wait_for(self, what: str, pred: Pred, timeout: float) -> None:
        """Block until ``pred(view, changes)`` holds; LoadTestError naming ``what``."""
        if pred(self.view, None):
            return
        deadline = time.perf_counter() + timeout
        async with self._changed:
            while True:
                if self.error:
                    raise LoadTestError(f"student {self.index}: {self.error}")
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise LoadTestError(f"student {self.index}: no {what} within {timeout:g} s")
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._changed.wait(), left)
                if pred(self.view, self._last_changes):
                    return

    # -- the student's part ----------------------------------------------------------------

    async def wait_first_plot(self, timeout: float) -> None:
        """Block until the page shows its first root locus."""
        await self.wait_for("first plot", lambda _v, _c: self.t_first_plot is not None, timeout)

    def make_plan(self) -> None:
        """Build the probe's plan from the page as it is now."""
        self.plan = self.probe.plan(self.view, self.index, self.students)
        # The page already shows the starting value: it is what a frame before any edit shows.
        self.log.last_shown = -1

    async def drag(self, t0: float, count: int, period: float) -> None:
        """Send ``count`` edits, the k-th at clock ``t0 + k * period``."""
        plan = self.plan
        assert plan is not None and self._ws is not None
        order = plan.order
        for k in range(count):
            due = t0 + k * period
            delay = due - time.perf_counter()
            if delay > 0:
                await asyncio.sleep(delay)
            if self.error:
                return
            cand = order[k % len(order)]
            now = time.perf_counter()
            self.send_lag.append(max(0.0, now - due))
            self.log.send(now, cand)
            plan.widget.value = plan.candidates[cand]
            try:
                await self._ws.send(gui_update(plan.widget.uuid, plan.candidates[cand]))
            except Exception as exc:
                self.error = f"send failed: {type(exc).__name__}: {exc}"
                return

    async def wait_answered(self, timeout: float) -> bool:
        """Block until the last edit is shown (or timeout); whether it was."""
        try:
            await self.wait_for(
                "answer to the last edit",
                lambda _v, _c: self.log.never_answered == 0,
                timeout,
            )
        except LoadTestError:
            return False
        return True
