"""Several studio processes on one port: how ``robolab serve`` uses every core.

One Python process runs its threads on one core at a time (the interpreter lock), so a
class of 30 students on a 2-core laptop left a core idle. ``robolab serve --workers N``
(default: one per core) starts N worker processes, each a complete :class:`Studio` (viser
server, sessions, workers, arm runners), all listening on the same port with
``SO_REUSEPORT``: the kernel hands each new connection to one of them, so every student's
session lives, whole and private, in one process, and the processes share nothing but the
port. What must be seen across them (the instructor's dashboard, shared designs, progress)
goes through the class directory's SQLite database (:mod:`robolab.classroom.store`).

Why processes sharing the port rather than compute workers behind one server: in the
measured frame, ~70 % of the CPU is the session's compute and ~30 % the push, the event
loop and the GUI callbacks, which must stay with viser; moving only the compute out would
add ~0.2 ms of pickling per frame (a Frame pickles to ~120 KB) and still leave one process
doing all the pushing. Separate servers scale every part of a frame with the cores and add
no copying at all (the issue note has the figures).

The parent process reserves the port first (a bound, non-listening socket with
``SO_REUSEPORT``: another program cannot take it, and an unrelated server already on it
makes the next port be tried, as viser does), starts the workers, waits for each to listen,
restarts one that dies, and on Ctrl-C or SIGTERM stops them all. Linux only (where
``SO_REUSEPORT`` balances connections); elsewhere ``--workers`` is 1.

Why each worker runs on a core of its own (:func:`cpus_for`, ``robolab serve --no-pin`` to
leave it to the scheduler): a worker's threads (viser's event loop, the compute threads, the
arm ticker) take turns on one interpreter lock, and numpy hands the lock back around most of
its small operations. When the kernel spreads those threads over two cores, every hand-over
is a wake-up on the other core with the frame's data in the first core's cache: the same
frames cost more CPU and wait longer. Measured with ``robolab loadtest --clients 30`` on
this 2-core machine, alternating runs (issue 11 note): p95 latency 39-78 ms pinned (5 of 6
runs; 109 ms in one) against 85-130 ms unpinned, slowest student 18.3-19.9 against
11.6-17.7 plot updates/s. A process on one core loses nothing it had: its Python code never
ran on two cores at once.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import multiprocessing as mp
import os
import signal
import socket
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .handoff import NOT_READY, Handoff, install, make_handoffs

__all__ = ["WorkerOptions", "Workers", "cpus_for", "default_workers", "reuse_port_supported"]

_log = logging.getLogger("robolab.app")


def reuse_port_supported() -> bool:
    """Whether this system balances connections between sockets sharing a port (Linux)."""
    return sys.platform.startswith("linux") and hasattr(socket, "SO_REUSEPORT")


def _usable_cpus() -> list[int]:
    """The cores this process may run on ([] where the system does not say)."""
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return []


def default_workers() -> int:
    """One worker per core this process may use (1 where the port cannot be shared)."""
    if not reuse_port_supported():
        return 1
    return max(1, len(_usable_cpus()) or os.cpu_count() or 1)


def cpus_for(count: int, cpus: list[int] | None = None) -> list[int | None]:
    """The core each of ``count`` workers runs on: a core of its own from ``cpus`` (default:
    the cores this process may use) when there are at least ``count`` of them, else None for
    every worker (more workers than cores: the scheduler shares the cores out)."""
    cpus = _usable_cpus() if cpus is None else list(cpus)
    if count < 1 or len(cpus) < count:
        return [None] * max(count, 0)
    return list(cpus[:count])


def _pin(cpu: int) -> None:
    # Before the studio starts any thread: every thread of the process inherits the core.
    try:
        os.sched_setaffinity(0, {cpu})
    except (AttributeError, OSError) as exc:  # a container that forbids it: serve unpinned
        _log.warning("robolab: could not keep this worker on core %d (%s)", cpu, exc)


@dataclasses.dataclass(frozen=True)
class WorkerOptions:
    """What every worker's :class:`Studio` is made with (picklable: sent to the process)."""

    host: str
    """Bind address."""
    port: int
    """The shared port (already chosen and reserved by the parent)."""
    robot: str | None = None
    """``--robot`` (catalogue name or URDF path)."""
    lesson: str | None = None
    """``--lesson`` id."""
    lessons_dir: str | None = None
    """Folder of the lessons (None: the default)."""
    extra: tuple[tuple[str, Any], ...] = ()
    """More keyword arguments of :class:`Studio`."""


def _reuse_port_everywhere(handoff: Handoff | None = None) -> None:
    # viser starts its websocket server with websockets.asyncio.server.serve(handler,
    # host, port, ...) and no way to pass socket options; serve() hands unknown keywords to
    # loop.create_server, which takes reuse_port. The worker process exists only to run
    # this one studio, so every serve() call in it shares the port (and, with ``handoff``,
    # its connections go through robolab.app.handoff).
    import websockets.asyncio.server as wss

    if getattr(wss.serve, "_robolab_reuse_port", False):
        return
    real = wss.serve
    connection = install(handoff) if handoff is not None else None

    def shared(*args: Any, **kwargs: Any) -> Any:
        kwargs.setdefault("reuse_port", True)
        if connection is not None:
            kwargs.setdefault("create_connection", connection)
        made = real(*args, **kwargs)
        if handoff is not None:
            handoff.bind(made.server)
        return made

    shared._robolab_reuse_port = True  # type: ignore[attr-defined]
    wss.serve = shared  # type: ignore[assignment, misc]


def _worker_main(
    opts: WorkerOptions,
    ready: Any,
    index: int,
    parent: int,
    cpu: int | None = None,
    handoff: Handoff | None = None,
) -> None:
    """A worker process: one studio on the shared port until SIGTERM (or its parent is
    gone: a killed ``robolab serve`` must not leave studios behind), on core ``cpu`` only
    when given (:func:`cpus_for`)."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    logging.basicConfig(level=logging.WARNING, format=f"robolab worker {index}: %(message)s")
    if cpu is not None:
        _pin(cpu)
    try:
        _reuse_port_everywhere(handoff)
        from .server import Studio

        extra = dict(opts.extra)
        design_json = extra.pop("design_json", None)
        if design_json is not None:
            from ..classroom import Design

            extra["design"] = Design.from_json(design_json)
        studio = Studio(
            host=opts.host,
            port=opts.port,
            robot=opts.robot,
            lesson=opts.lesson,
            lessons_dir=Path(opts.lessons_dir) if opts.lessons_dir else None,
            **extra,
        )
    except Exception as exc:  # reported by the parent, which exits with a message
        ready.put(("error", index, f"{type(exc).__name__}: {exc}"))
        return
    if studio.port != opts.port:
        ready.put(("error", index, f"could not share port {opts.port} (got {studio.port})"))
        studio.stop()
        return
    if handoff is not None:
        handoff.start()
    from .heap import freeze_startup

    freeze_startup()  # this process only serves: releases walk the sessions only (heap.py)
    ready.put(("ready", index, os.getpid()))
    try:
        while not stop.wait(0.5):
            if os.getppid() != parent:
                break
    finally:
        studio.stop()


def _port_is_free(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def _reserve(host: str, port: int) -> socket.socket:
    """A bound, non-listening socket on ``host:port`` with SO_REUSEPORT: it keeps the port
    for our workers (connections only go to listening sockets)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
    s.bind((host, port))
    return s


class Workers:
    """N studio processes sharing one port (see the module docstring)."""

    def __init__(
        self,
        opts: WorkerOptions,
        count: int,
        *,
        timeout: float = 120.0,
        pin: bool = True,
        balance: bool = True,
    ) -> None:
        if count < 1:
            raise ValueError("count must be at least 1")
        if not reuse_port_supported():
            raise OSError("sharing a port between processes needs Linux (SO_REUSEPORT)")
        self.requested_port = opts.port
        """Port asked for (0: any free port)."""
        port = opts.port
        if port == 0:
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                s.bind((opts.host, 0))
                port = s.getsockname()[1]
        for _ in range(1000):
            if _port_is_free(opts.host, port):
                break
            port += 1
        self._reservation = _reserve(opts.host, port)
        self.opts = dataclasses.replace(opts, port=port)
        """The options every worker runs with (the port actually used)."""
        self.count = count
        """Number of worker processes."""
        self.cpus: list[int | None] = cpus_for(count) if pin else [None] * count
        """The core each worker runs on (None: wherever the scheduler puts it)."""
        self._ctx = mp.get_context("spawn")  # a fresh interpreter: no threads forked
        self.handoffs: list[Handoff] | None = (
            make_handoffs(self._ctx, count) if balance and count > 1 else None
        )
        """Each worker's end of the even split (None: the kernel's split as it comes)."""
        self._ready = self._ctx.Queue()
        self._procs: list[Any] = [None] * count
        self.pids: list[int] = [0] * count
        """Process id of each worker."""
        self.restarts = 0
        """Workers restarted after they died."""
        self._stopping = False
        self._lock = threading.Lock()
        try:
            for i in range(count):
                self._start(i)
            self._wait_ready(set(range(count)), timeout)
        except BaseException:
            self.stop()
            raise
        self._watch = threading.Thread(target=self._watchdog, name="robolab-workers", daemon=True)
        self._watch.start()

    @property
    def port(self) -> int:
        """The port every worker listens on."""
        return self.opts.port

    @property
    def port_moved(self) -> bool:
        """True when the requested port was busy and another one was taken."""
        return self.requested_port not in (0, self.port)

    def _start(self, i: int) -> None:
        p = self._ctx.Process(
            target=_worker_main,
            args=(
                self.opts,
                self._ready,
                i,
                os.getpid(),
                self.cpus[i],
                self.handoffs[i] if self.handoffs else None,
            ),
            name=f"robolab-worker-{i}",
        )
        p.daemon = True
        p.start()
        self._procs[i] = p

    def _wait_ready(self, waiting: set[int], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while waiting:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(
                    f"{len(waiting)} studio worker(s) did not start in {timeout:g} s"
                )
            try:
                kind, i, info = self._ready.get(timeout=min(left, 1.0))
            except Exception:  # queue.Empty; a worker that died without a word is caught here
                dead = [i for i in waiting if not self._procs[i].is_alive()]
                if dead:
                    raise RuntimeError(f"studio worker {dead[0]} exited while starting") from None
                continue
            if kind == "error":
                raise RuntimeError(f"studio worker {i}: {info}")
            self.pids[i] = int(info)
            waiting.discard(i)

    def _watchdog(self) -> None:
        # A worker that dies (a crash, the OOM killer) loses its students' sessions; the
        # others keep serving, and a fresh one takes its place for the next connections.
        while True:
            time.sleep(1.0)
            with self._lock:
                if self._stopping:
                    return
                dead = [i for i, p in enumerate(self._procs) if p is not None and not p.is_alive()]
                for i in dead:
                    if self.handoffs:  # its connections died with it; none go there now
                        counts = self.handoffs[i].counts
                        with counts.get_lock():
                            counts[i] = NOT_READY
                    _log.error(
                        "robolab: studio worker %d exited (code %s); restarting it",
                        i,
                        self._procs[i].exitcode,
                    )
                    self.restarts += 1
                    self._start(i)
            for i in dead:
                with contextlib.suppress(Exception):
                    self._wait_ready({i}, 120.0)

    def alive(self) -> int:
        """Workers running now."""
        return sum(1 for p in self._procs if p is not None and p.is_alive())

    def stop(self, timeout: float = 20.0) -> None:
        """Stop every worker (SIGTERM, then kill after ``timeout``) and free the port."""
        with self._lock:
            self._stopping = True
            procs = [p for p in self._procs if p is not None]
        for p in procs:
            if p.is_alive():
                with contextlib.suppress(Exception):
                    p.terminate()
        deadline = time.monotonic() + timeout
        for p in procs:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(5)
        with contextlib.suppress(Exception):
            self._reservation.close()
        for h in self.handoffs or ():
            for box in (h.inbox, *h.outboxes):
                if box is not None:
                    with contextlib.suppress(OSError):
                        box.close()
