"""``Studio``: the viser server of ``robolab serve``, one :class:`Session` per browser tab.

Offline by construction: viser serves its prebuilt single-file client and plotly.min.js
from the installed wheels over the same port (no CDN), the share button (an internet
tunnel) is hidden and never requested, and the default bind address is 127.0.0.1.
"""

from __future__ import annotations

import contextlib
import io
import logging
import socket
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import viser

from ..errors import ParameterError, RobolabError
from ..lessons import Lesson, find_lesson, load_lessons_report
from . import guard, heap
from .classlink import ClassLink
from .scene import camera_for, resolve_robot
from .threadname import name_event_loop
from .widgets import make_server

if TYPE_CHECKING:
    from ..arm import Robot
    from ..classroom import Design
from .session import Session

__all__ = ["Studio", "lan_addresses", "warm_up"]

_log = logging.getLogger("robolab.app")


def warm_up(robot: Robot) -> None:
    """Do, once per process, what the first session of a studio would do for all the others:
    import the 3D view's libraries (viser's URDF view pulls in yourdfpy, trimesh, networkx,
    shapely, scipy.sparse: ~530 modules), load ``robot``'s meshes (shared by the sessions),
    read plotly.js (one copy per process) and compute the first frame (the numerics' own
    lazy imports).

    Why before the port opens: a studio process that has served nobody yet is ~50 MiB
    smaller than one that has served one student (``robolab loadtest``: +57 MB for the first
    student of a cold process, +11 MB with this warm-up, then ~1.2 MB per student). Without
    it that cost lands on whichever process the first student of a class happens to reach
    (each ``--workers`` process has its own), is paid during the lesson, slows that
    student's first plot, and reads as memory the class kept after it left.
    """
    from viser.extras import ViserUrdf  # noqa: F401  (its imports are the cost)

    from .arm_plan import arm_defaults, is_arm
    from .frames import FrameMaker
    from .model import DEFAULTS
    from .scene import load_urdf

    try:
        load_urdf(robot)
    except RobolabError as exc:  # a robot that cannot be drawn says so in each session
        _log.warning("robolab: %s", exc)
    with contextlib.suppress(Exception):  # no plotly: the sessions say so themselves
        guard.plotly_js()
    inputs = {**DEFAULTS, "robot": robot.name}
    if is_arm(robot):
        inputs.update(arm_defaults(robot))
    try:
        FrameMaker().compute(inputs, robot)
    except Exception as exc:  # the sessions compute (and report) their own frames
        _log.warning("robolab: warm-up frame not computed: %s: %s", type(exc).__name__, exc)


def lan_addresses() -> list[str]:
    """IPv4 addresses of this machine that other machines on the LAN can reach.

    Uses a UDP socket's route choice (no packet is sent) and the host name's addresses;
    loopback addresses are left out. Empty when the machine has no network.
    """
    found: list[str] = []
    with contextlib.suppress(OSError), socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.connect(("10.255.255.255", 1))
        found.append(s.getsockname()[0])
    with contextlib.suppress(OSError):
        for info in socket.getaddrinfo(socket.gethostname(), None, socket.AF_INET):
            found.append(str(info[4][0]))
    out: list[str] = []
    for a in found:
        if not a.startswith("127.") and a != "0.0.0.0" and a not in out:
            out.append(a)
    return out


def port_is_free(host: str, port: int) -> bool:
    """Whether a TCP server could bind ``host:port`` right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


class Studio:
    """A running studio: a ``viser.ViserServer`` plus a session per connected tab.

    ``port=0`` picks a free port (tests). A busy ``port`` moves to the next free one
    (viser's behaviour); :attr:`port_moved` says so.
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 8080,
        robot: str | Path | None = None,
        lesson: str | None = None,
        lessons_dir: Path | None = None,
        class_dir: Path | str | None = None,
        max_students: int | None = None,
        design: Design | None = None,
    ) -> None:
        self.robot: Robot = resolve_robot(robot)
        """Robot shown in every session (loaded once; sessions share its model)."""
        self.lessons: tuple[Lesson, ...] = ()
        """Lessons offered in every session's lesson pane (from the lessons/ folder)."""
        self.lesson: Lesson | None = None
        """The lesson each new session opens (``--lesson ID``), or None."""
        self.lesson_warning = ""
        """Why the lessons could not be loaded (empty when they were)."""
        try:
            self.lessons, problems = load_lessons_report(lessons_dir)
            if problems:
                # The good lessons are served; the instructor reads which file is wrong.
                self.lesson_warning = "lessons not loaded: " + "; ".join(map(str, problems))
        except RobolabError as exc:
            if lesson:
                raise
            self.lesson_warning = f"lessons not loaded: {exc}"
        if lesson:
            self.lesson = find_lesson(lesson, self.lessons)
        self.design = design
        """The shared design every new session starts from (``--open``), or None."""
        self.classroom = ClassLink(class_dir, max_students=max_students) if class_dir else None
        """The class directory link (names, Share codes, the dashboard's snapshots, seats);
        None without a class directory."""
        if max_students is not None and self.classroom is None:
            raise ParameterError("--max-students needs a class directory (--class-dir)")
        self.requested_port = port
        """Port asked for."""
        self.sessions: dict[int, Session] = {}
        """Live sessions by viser client id."""
        self.connects = 0
        """Sessions built so far."""
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._gone: set[int] = set()
        heap.limit_arenas()  # before viser's threads start (see heap.py)
        warm_up(self.robot)
        self.server = make_server(host, port, label="robolab", brand_color=(31, 95, 191))
        name_event_loop(self.server)  # top -H and robolab loadtest tell its CPU apart
        # -- guard (issue 10): hostile input, malformed frames, allocator (see guard.py) --
        guard.install(self.server)
        self._skipped: set[int] = set()  # tabs closed before their studio was built
        # -- end guard --
        self.host = host
        """Bind address."""
        self.port: int = self.server.get_port()
        """Port actually bound."""
        cam = self.server.initial_camera
        if self.robot.nv >= 2:
            # Why the initial camera frames the arm too (not only each tab's camera, which the
            # 3D pane sets when it draws an arm): a page still loading applies the initial
            # camera when its 3D view mounts, after the tab's own camera message when the
            # machine is busy (seen in CI: the planar arm shown from the single link's close
            # view). Agreeing cameras make that order harmless.
            cam.position, cam.look_at = camera_for(self.robot)
        else:
            cam.position = (0.55, -0.75, 0.65)
            cam.look_at = (0.12, 0.0, 0.12)
        self.server.on_client_connect(self._on_connect)
        self.server.on_client_disconnect(self._on_disconnect)

    @property
    def port_moved(self) -> bool:
        """True when the requested port was busy and another one was bound."""
        return self.requested_port not in (0, self.port)

    @property
    def url(self) -> str:
        """The address to open on this machine."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "") else self.host
        return f"http://{host}:{self.port}/"

    def lan_urls(self) -> list[str]:
        """Addresses students on the LAN type (only when bound to 0.0.0.0)."""
        if self.host not in ("0.0.0.0", ""):
            return []
        return [f"http://{a}:{self.port}/" for a in lan_addresses()]

    def _on_connect(self, client: viser.ClientHandle) -> None:
        # -- guard (issue 10): name the tab in guard lines; no studio for a closed tab --
        tab = guard.guard_client(client, f"client-{client.client_id}")
        if not tab.alive():
            with self._lock:
                if client.client_id in self._gone:
                    self._gone.discard(client.client_id)
                else:
                    self._skipped.add(client.client_id)
            tab.closed()
            return
        # -- end guard --
        link = self.classroom
        seat = link.new_session() if link is not None else None
        if link is not None and seat is not None and not link.claim_seat(seat[0]):
            self._class_full(client, int(link.max_students or 0))
            return
        try:
            session = Session(
                client,
                robot=self.robot,
                name=f"client-{client.client_id}",
                lessons=self.lessons,
                lesson=self.lesson,
                classroom=link,
                seat=seat,
                design=self.design,
                alive=tab.alive,
            )
        except Exception:
            _log.exception("robolab: could not build the studio for client %s", client.client_id)
            return
        with self._lock:
            stale = client.client_id in self._gone
            if stale:
                self._gone.discard(client.client_id)
            else:
                self.sessions[client.client_id] = session
                self.connects += 1
            self._changed.notify_all()
        if stale:  # the tab closed while its studio was being built
            session.close()
            tab.closed()  # guard: pushes to this tab warn again from now on

    def _class_full(self, client: viser.ClientHandle, limit: int) -> None:
        """The friendly page of a tab over ``--max-students``: no studio, a word why."""
        with contextlib.suppress(Exception):  # the tab may be gone already
            client.gui.add_markdown(
                f"## The class is full\n\nThis studio takes {limit} students at a time and "
                "all seats are taken. Ask your instructor, or reload this page in a minute: "
                "a seat frees up when someone closes their tab."
            )
        with self._lock:
            self._skipped.add(client.client_id)
            self._changed.notify_all()

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
            if session is None:
                if client.client_id in self._skipped:  # guard: no studio was built for it
                    self._skipped.discard(client.client_id)
                else:
                    self._gone.add(client.client_id)
            self._changed.notify_all()
        if session is not None:
            session.close()
            guard.session_closed(client)  # guard: pushes to this tab warn again from now on
            heap.trim_soon()  # the departed tab's freed heap back to the system

    def wait_sessions(self, count: int, timeout: float = 30.0) -> list[Session]:
        """Block until ``count`` sessions are live; return them (oldest first)."""
        deadline = time.monotonic() + timeout
        with self._lock:
            while len(self.sessions) < count:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._changed.wait(left)
            return [self.sessions[k] for k in sorted(self.sessions)]

    def wait_new_session(self, known: set[int], timeout: float = 30.0) -> Session | None:
        """Block until a session whose id is not in ``known`` is live; the newest such one,
        or None on timeout (sessions that leave meanwhile do not matter, unlike a count)."""
        with self._lock:
            self._changed.wait_for(lambda: any(k not in known for k in self.sessions), timeout)
            fresh = [k for k in sorted(self.sessions) if k not in known]
            return self.sessions[fresh[-1]] if fresh else None

    def wait_no_sessions(self, timeout: float = 10.0) -> bool:
        """Block until every session closed; False on timeout."""
        with self._lock:
            return self._changed.wait_for(lambda: not self.sessions, timeout)

    def stop(self) -> None:
        """Close every session and stop the server."""
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s.close()
        with contextlib.redirect_stdout(io.StringIO()):
            self.server.stop()
        if self.classroom is not None:
            self.classroom.close()

    def __enter__(self) -> Studio:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()
