"""The class directory: shared designs, lesson progress and live presence in one SQLite file.

``robolab serve`` may run several server processes on one port, and each holds some of the
students' sessions; what must be seen across them goes through this store, never through
module globals. It is one SQLite database (``class.sqlite3`` in the class directory) in WAL
mode, so readers (the instructor's dashboard) never wait for writers (the sessions), and
writers wait for each other at most ``busy_timeout``.

Threads and processes: every thread gets its own connection (SQLite connections are not
shared between threads here), every write is one short ``BEGIN IMMEDIATE`` transaction (it
takes the write lock before reading, so a read-modify-write such as :meth:`claim_seat`
cannot interleave with another process's), and reads that need several statements run in
one read transaction. A store object must not be used across ``fork()``: a child process
opens its own connections (the store notices the new pid).

Presence and liveness: each store object is one *owner* (a process, or a test's stand-in for
one) with a heartbeat row that a daemon thread refreshes every ``stale_after / 4`` seconds
once the owner has published or claimed a seat. A session row counts as connected only
while its owner's heartbeat is younger than ``stale_after`` and the owner's pid is alive, so
the sessions of a process that died (``kill -9``, a crash) stop holding seats at once (pid)
or after ``stale_after`` (a hung process, a reused pid).

Durability: ``synchronous=NORMAL`` (WAL): a crash of any process loses nothing committed; a
power cut may lose the last second of presence and progress.
"""

from __future__ import annotations

import contextlib
import csv
import json
import logging
import math
import os
import secrets
import sqlite3
import threading
import time
import weakref
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import TextIO

from ..errors import ParameterError, RobolabError
from .names import name_key, sanitise_name
from .share import Design, check_lesson_id, check_step, new_code, normalise_code

__all__ = [
    "BUSY_TIMEOUT",
    "DB_NAME",
    "SCHEMA_VERSION",
    "ClassStore",
    "LessonProgress",
    "Progress",
    "Snapshot",
    "StoreError",
]

DB_NAME = "class.sqlite3"
"""File name of the database inside the class directory."""
SCHEMA_VERSION = 1
"""``PRAGMA user_version`` of the database this robolab writes (newer ones are refused)."""
BUSY_TIMEOUT = 10.0
"""Longest wait for another writer's lock [s] before a write fails with :class:`StoreError`."""
STALE_AFTER = 10.0
"""Default age [s] after which an owner's heartbeat no longer keeps its sessions connected."""
MAX_KEY = 64
"""Longest session key [characters]."""

_log = logging.getLogger("robolab.classroom")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS designs (
    code TEXT PRIMARY KEY,           -- canonical share code, e.g. K7F-29Q
    json TEXT NOT NULL,              -- Design.to_json()
    created REAL NOT NULL            -- Unix time [s]
);
CREATE TABLE IF NOT EXISTS students (
    key TEXT PRIMARY KEY,            -- names.name_key(name)
    name TEXT NOT NULL,              -- display name as last given (plain text)
    lesson TEXT,                     -- last lesson id, NULL: none
    step INTEGER NOT NULL,           -- last step index (from 0)
    design TEXT,                     -- last design (Design.to_json()), NULL: none
    updated REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS progress (
    key TEXT NOT NULL,
    lesson TEXT NOT NULL,
    step INTEGER NOT NULL,
    passed INTEGER NOT NULL,         -- 1 once the step's check passed (never reset)
    updated REAL NOT NULL,
    PRIMARY KEY (key, lesson, step)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS owners (
    owner TEXT PRIMARY KEY,          -- "<pid>-<random>", one per ClassStore object
    pid INTEGER NOT NULL,
    heartbeat REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS presence (
    session_key TEXT PRIMARY KEY,
    owner TEXT NOT NULL,
    name TEXT NOT NULL,
    name_key TEXT NOT NULL,
    connected INTEGER NOT NULL,
    gone INTEGER NOT NULL,           -- 1 after disconnect(): a late publish cannot revive it
    updated REAL NOT NULL,
    data TEXT NOT NULL               -- the rest of the Snapshot as JSON
);
CREATE INDEX IF NOT EXISTS presence_updated ON presence (updated);
"""


class StoreError(RobolabError):
    """The class directory cannot be read or written (locked too long, disk full, newer)."""


# -- data ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Snapshot:
    """What the instructor's dashboard shows of one live session (published a few times a
    second by the session, in whichever process holds it)."""

    session_key: str
    """Unique session id, ``"<pid>:<session number>"`` (:meth:`ClassStore.session_key`)."""
    name: str = ""
    """Student's display name (plain text; "" until the student gives one)."""
    connected: bool = True
    """Whether the session is live (read back False once it disconnected or its process
    died)."""
    lesson_id: str | None = None
    """Open lesson's id, or None."""
    lesson_title: str = ""
    """Open lesson's title (plain text)."""
    step: int = 0
    """Open step's index, from 0."""
    checks_passed: int = 0
    """Steps of the open lesson whose check has passed."""
    robot: str | None = None
    """Robot's catalogue name, or None."""
    controller: str = ""
    """Controller structure ("P", "PD", "PID", or the arm controller's key)."""
    gains: tuple[float, float, float] | None = None
    """(K_p [V/rad], K_D [V s/rad], K_I [V/(rad s)]) analysed, or None when invalid."""
    overshoot_met: bool | None = None
    """Whether the step response meets the overshoot spec (None: not analysed)."""
    settling_met: bool | None = None
    """Whether it meets the settling-time spec (None: not analysed)."""
    poles: tuple[tuple[float, float], ...] = ()
    """Closed-loop poles as (re, im) pairs [rad/s]."""
    spec_region: tuple[float, float] | None = None
    """The spec's region of the s-plane as (zeta [-], sigma [1/s]): damping at least zeta,
    real part at most -sigma; None when the spec is invalid."""
    updated: float = 0.0
    """When the row was last written [Unix time, s] (set by :meth:`ClassStore.publish`)."""
    design: str = ""
    """The session's whole design (:meth:`Design.to_json`), for "Show this design"; "" when
    it has none yet."""


@dataclass(frozen=True)
class LessonProgress:
    """One student's progress in one lesson (a row of the grade book)."""

    name: str
    """Student's display name."""
    lesson_id: str
    """The lesson."""
    furthest_step: int
    """Highest step index reached (from 0)."""
    passed_steps: tuple[int, ...]
    """Indices of the steps whose check passed, ascending."""
    updated: float
    """Last progress in this lesson [Unix time, s]."""


@dataclass(frozen=True)
class Progress:
    """Where a student left off: what a reconnecting student continues from."""

    name: str
    """Display name as last given."""
    lesson_id: str | None
    """Last open lesson, or None."""
    step: int
    """Last open step index (from 0)."""
    design: Design | None
    """Last recorded design, or None (none recorded, or it no longer passes the checks)."""
    updated: float
    """Last record [Unix time, s]."""
    lessons: tuple[LessonProgress, ...] = ()
    """Progress in every lesson the student worked on, by lesson id."""
    design_error: str = ""
    """Why a recorded design was dropped (a newer table refuses it), else ""."""


# -- helpers ---------------------------------------------------------------------------------


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: it exists
        return True
    except OSError:
        return False
    return True


def _snapshot_data(s: Snapshot) -> str:
    # Coerced to plain floats/ints/bools so numpy scalars and complex-free tuples serialise;
    # NaN is kept (allow_nan) as a dashboard may show an undefined pole.
    return json.dumps(
        {
            "lesson_id": s.lesson_id,
            "lesson_title": str(s.lesson_title),
            "step": int(s.step),
            "checks_passed": int(s.checks_passed),
            "robot": s.robot,
            "controller": str(s.controller),
            "gains": None if s.gains is None else [float(g) for g in s.gains],
            "overshoot_met": None if s.overshoot_met is None else bool(s.overshoot_met),
            "settling_met": None if s.settling_met is None else bool(s.settling_met),
            "poles": [[float(re), float(im)] for re, im in s.poles],
            "spec_region": None if s.spec_region is None else [float(v) for v in s.spec_region],
            "design": str(s.design),
        },
        separators=(",", ":"),
    )


def _snapshot_from_row(key: str, name: str, connected: bool, updated: float, data: str) -> Snapshot:
    d = json.loads(data)
    gains = d.get("gains")
    region = d.get("spec_region")
    return Snapshot(
        session_key=key,
        name=name,
        connected=connected,
        lesson_id=d.get("lesson_id"),
        lesson_title=d.get("lesson_title", ""),
        step=d.get("step", 0),
        checks_passed=d.get("checks_passed", 0),
        robot=d.get("robot"),
        controller=d.get("controller", ""),
        gains=None if gains is None else (float(gains[0]), float(gains[1]), float(gains[2])),
        overshoot_met=d.get("overshoot_met"),
        settling_met=d.get("settling_met"),
        poles=tuple((float(re), float(im)) for re, im in d.get("poles", ())),
        spec_region=None if region is None else (float(region[0]), float(region[1])),
        updated=updated,
        design=str(d.get("design", "")),
    )


def _check_key(key: object) -> str:
    if isinstance(key, str) and 0 < len(key) <= MAX_KEY and key.isprintable():
        return key
    raise ParameterError(
        f"session_key must be 1 to {MAX_KEY} printable characters (got {key!r:.80})",
        "session_key",
    )


def _display(name: object) -> str:
    """A presence row's name: "" for none yet, else the sanitised name."""
    return "" if isinstance(name, str) and not name.strip() else sanitise_name(name)


def _iso(t: float) -> str:
    return datetime.fromtimestamp(t, UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


def _cell(text: str) -> str:
    """A CSV cell a spreadsheet shows as text: a leading = + - @ would start a formula."""
    return "'" + text if text[:1] in ("=", "+", "-", "@", "\t", "\r") else text


# -- the store -------------------------------------------------------------------------------


@dataclass
class _Conn:
    conn: sqlite3.Connection
    thread: weakref.ref[threading.Thread]
    pid: int = field(default_factory=os.getpid)


class ClassStore:
    """The class directory ``directory`` (created if missing): see the module docstring.

    ``stale_after`` [s] is how long an owner's sessions stay connected without a heartbeat;
    ``clock`` gives the Unix time (tests pass a fake one).
    """

    def __init__(
        self,
        directory: Path | str,
        *,
        stale_after: float = STALE_AFTER,
        clock: Callable[[], float] = time.time,
    ) -> None:
        if not (
            isinstance(stale_after, (int, float)) and math.isfinite(stale_after) and stale_after > 0
        ):
            raise ParameterError(
                f"stale_after must be a finite number > 0 s (got {stale_after!r:.40})",
                "stale_after",
            )
        self.directory = Path(directory)
        """The class directory."""
        self.path = self.directory / DB_NAME
        """The database file."""
        self.stale_after = float(stale_after)
        """Heartbeat age [s] after which an owner's sessions are not connected."""
        self._clock = clock
        self._local = threading.local()
        self._conns: list[_Conn] = []
        self._conns_lock = threading.Lock()  # guards _conns (threads open connections)
        self._closed = False
        self._owner_lock = threading.Lock()  # threads of a forked child make one owner
        self._owner_pid = os.getpid()
        self._owner = f"{os.getpid()}-{secrets.token_hex(4)}"
        self._last_beat = -math.inf
        self._beat_thread: threading.Thread | None = None
        self._beat_stop = threading.Event()
        self._beat_lock = threading.Lock()  # one heartbeat thread per owner
        try:
            self.directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        except OSError as exc:
            raise StoreError(f"cannot create the class directory {self.directory}: {exc}") from None
        self._init_schema()

    # -- connections ---------------------------------------------------------------------

    def _connect(self) -> sqlite3.Connection:
        try:
            conn = sqlite3.connect(
                self.path,
                timeout=BUSY_TIMEOUT,
                isolation_level=None,  # explicit BEGIN/COMMIT only
                check_same_thread=False,  # only so close() may close it from another thread
            )
        except sqlite3.Error as exc:
            raise StoreError(f"cannot open the class directory {self.path}: {exc}") from None
        try:
            conn.execute(f"PRAGMA busy_timeout = {int(BUSY_TIMEOUT * 1000)}")
            # Switching to WAL needs a moment alone with the file; a second process that
            # opens the new file at the same moment retries until the first one is done.
            deadline = time.monotonic() + BUSY_TIMEOUT
            while True:
                try:
                    mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                    break
                except sqlite3.OperationalError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.01)
            if str(mode).lower() != "wal":
                raise StoreError(f"{self.path}: SQLite refused WAL mode (got {mode!r})")
            conn.execute("PRAGMA synchronous = NORMAL")
        except (sqlite3.Error, StoreError) as exc:
            conn.close()
            if isinstance(exc, StoreError):
                raise
            raise StoreError(f"cannot open the class directory {self.path}: {exc}") from None
        return conn

    def _conn(self) -> sqlite3.Connection:
        if self._closed:
            raise StoreError(f"the class store {self.path} is closed")
        c: _Conn | None = getattr(self._local, "c", None)
        if c is not None and c.pid == os.getpid():
            return c.conn
        conn = self._connect()
        me = threading.current_thread()
        with self._conns_lock:
            keep = []
            for other in self._conns:
                t = other.thread()
                if other.pid != os.getpid():
                    continue  # inherited over fork: never touch the parent's connection
                if t is None or not t.is_alive():
                    other.conn.close()  # its thread ended
                else:
                    keep.append(other)
            keep.append(_Conn(conn, weakref.ref(me)))
            self._conns = keep
        self._local.c = keep[-1]
        return conn

    @contextlib.contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One short write transaction (``BEGIN IMMEDIATE``: the lock first, then reads)."""
        conn = self._conn()
        try:
            conn.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as exc:
            raise StoreError(f"cannot write the class directory {self.path}: {exc}") from None
        try:
            yield conn
            conn.execute("COMMIT")
        except BaseException as exc:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("ROLLBACK")
            if isinstance(exc, sqlite3.Error):
                raise StoreError(f"cannot write the class directory {self.path}: {exc}") from None
            raise

    @contextlib.contextmanager
    def _read(self) -> Iterator[sqlite3.Connection]:
        """One read transaction: its statements see one consistent state of the file."""
        conn = self._conn()
        try:
            conn.execute("BEGIN")
            yield conn
        except sqlite3.Error as exc:
            raise StoreError(f"cannot read the class directory {self.path}: {exc}") from None
        finally:
            with contextlib.suppress(sqlite3.Error):
                conn.execute("COMMIT")

    def _init_schema(self) -> None:
        with self._write() as c:
            version = c.execute("PRAGMA user_version").fetchone()[0]
            if version > SCHEMA_VERSION:
                raise StoreError(
                    f"the class directory {self.directory} was written by a newer robolab "
                    f"(schema {version}, this robolab reads {SCHEMA_VERSION})"
                )
            for statement in _SCHEMA.split(";"):
                if statement.strip():
                    c.execute(statement)
            c.execute(f"PRAGMA user_version = {SCHEMA_VERSION}")

    def close(self) -> None:
        """Stop the heartbeat, mark this owner's sessions disconnected, close connections."""
        if self._closed:
            return
        self._beat_stop.set()
        t = self._beat_thread
        if t is not None and t is not threading.current_thread():
            t.join()
        if self._owner_pid == os.getpid() and self._last_beat > -math.inf:
            with contextlib.suppress(StoreError), self._write() as c:
                now = self._clock()
                c.execute(
                    "UPDATE presence SET connected = 0, gone = 1, updated = ? "
                    "WHERE owner = ? AND connected = 1",
                    (now, self._owner),
                )
                c.execute("DELETE FROM owners WHERE owner = ?", (self._owner,))
        self._closed = True
        with self._conns_lock:
            for held in self._conns:
                if held.pid == os.getpid():
                    held.conn.close()
            self._conns = []

    def __enter__(self) -> ClassStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- shared designs ------------------------------------------------------------------

    def save_design(self, design: Design) -> str:
        """Store ``design`` under a fresh share code and return the code (``K7F-29Q``)."""
        if not isinstance(design, Design):
            raise ParameterError(f"design must be a Design (got a {type(design).__name__})")
        text = design.to_json()
        now = self._clock()
        for _ in range(20):  # 2**30 codes: a collision is rare, twenty in a row impossible
            code = new_code()
            with self._write() as c:
                cur = c.execute(
                    "INSERT OR IGNORE INTO designs (code, json, created) VALUES (?, ?, ?)",
                    (code, text, now),
                )
            if cur.rowcount == 1:
                return code
        raise StoreError("could not find a free share code (the class has too many designs)")

    def load_design(self, code: str) -> Design:
        """The design saved under ``code`` (typed any way :func:`normalise_code` accepts)."""
        code = normalise_code(code)
        with self._read() as c:
            row = c.execute("SELECT json FROM designs WHERE code = ?", (code,)).fetchone()
        if row is None:
            raise ParameterError(f"no design with code {code} in this class", "code")
        return Design.from_json(row[0])

    # -- students and progress -----------------------------------------------------------

    def record_progress(
        self,
        name: str,
        lesson_id: str | None,
        step: int,
        passed: bool,
        design: Design | None = None,
    ) -> None:
        """Record that student ``name`` is at ``step`` of ``lesson_id`` (None: no lesson),
        whether its check passed (a pass is never undone), and their design (None keeps
        the one recorded before)."""
        name = sanitise_name(name)
        lesson_id = check_lesson_id(lesson_id)
        step = check_step(step)
        if not isinstance(passed, bool):
            raise ParameterError(f"passed must be true or false (got {passed!r:.40})", "passed")
        if design is not None and not isinstance(design, Design):
            raise ParameterError(f"design must be a Design (got a {type(design).__name__})")
        text = None if design is None else design.to_json()
        key = name_key(name)
        now = self._clock()
        with self._write() as c:
            c.execute(
                "INSERT INTO students (key, name, lesson, step, design, updated) "
                "VALUES (?, ?, ?, ?, ?, ?) ON CONFLICT (key) DO UPDATE SET "
                "name = excluded.name, lesson = excluded.lesson, step = excluded.step, "
                "design = coalesce(excluded.design, students.design), updated = excluded.updated",
                (key, name, lesson_id, step, text, now),
            )
            if lesson_id is not None:
                c.execute(
                    "INSERT INTO progress (key, lesson, step, passed, updated) "
                    "VALUES (?, ?, ?, ?, ?) ON CONFLICT (key, lesson, step) DO UPDATE SET "
                    "passed = max(progress.passed, excluded.passed), updated = excluded.updated",
                    (key, lesson_id, step, int(passed), now),
                )

    def progress(self, name: str) -> Progress | None:
        """Where student ``name`` (matched case-insensitively) left off, or None if unknown."""
        key = name_key(sanitise_name(name))
        with self._read() as c:
            row = c.execute(
                "SELECT name, lesson, step, design, updated FROM students WHERE key = ?", (key,)
            ).fetchone()
            rows = c.execute(
                "SELECT lesson, step, passed, updated FROM progress WHERE key = ?", (key,)
            ).fetchall()
        if row is None:
            return None
        shown, lesson, step, text, updated = row
        design, problem = None, ""
        if text is not None:
            try:
                design = Design.from_json(text)
            except ParameterError as exc:
                problem = str(exc)
        return Progress(
            name=shown,
            lesson_id=lesson,
            step=step,
            design=design,
            updated=updated,
            lessons=tuple(_lessons([(shown, *r) for r in rows])),
            design_error=problem,
        )

    def all_progress(self) -> list[LessonProgress]:
        """Every student's progress in every lesson, by name (case-insensitive), then lesson."""
        with self._read() as c:
            rows = c.execute(
                "SELECT s.name, p.lesson, p.step, p.passed, p.updated "
                "FROM progress AS p JOIN students AS s ON s.key = p.key"
            ).fetchall()
        return _lessons(rows)

    def export_csv(self, out: TextIO) -> int:
        """Write the grade book to ``out``; return the number of rows (without the header).

        Columns: ``name, lesson, furthest_step, steps_passed, last_update``: one row per
        student and lesson; steps numbered from 1 as the lesson pane shows them; the count of
        steps whose check passed; the last update in UTC (ISO 8601). A name starting with
        ``= + - @`` is written with a leading ``'`` so a spreadsheet shows it as text.
        """
        rows = self.all_progress()
        w = csv.writer(out)
        w.writerow(["name", "lesson", "furthest_step", "steps_passed", "last_update"])
        for r in rows:
            w.writerow(
                [
                    _cell(r.name),
                    r.lesson_id,
                    r.furthest_step + 1,
                    len(r.passed_steps),
                    _iso(r.updated),
                ]
            )
        return len(rows)

    # -- presence ------------------------------------------------------------------------

    @property
    def owner(self) -> str:
        """This store's owner id in this process (``"<pid>-<random>"``)."""
        pid = os.getpid()
        if self._owner_pid != pid:  # a forked child: a new owner with its own heartbeat
            with self._owner_lock:
                if self._owner_pid != pid:
                    self._owner = f"{pid}-{secrets.token_hex(4)}"
                    self._last_beat = -math.inf
                    self._beat_thread = None
                    self._owner_pid = pid  # last: other threads then see the new owner
        return self._owner

    @staticmethod
    def session_key(number: int) -> str:
        """The key of this process's session ``number``: ``"<pid>:<number>"``."""
        return f"{os.getpid()}:{int(number)}"

    def beat(self) -> None:
        """Refresh this owner's heartbeat (the heartbeat thread calls it; so may callers)."""
        with self._write() as c:
            self._beat(c, self._clock())

    def _beat(self, c: sqlite3.Connection, now: float) -> None:
        c.execute(
            "INSERT INTO owners (owner, pid, heartbeat) VALUES (?, ?, ?) "
            "ON CONFLICT (owner) DO UPDATE SET heartbeat = excluded.heartbeat",
            (self.owner, os.getpid(), now),
        )
        self._last_beat = now

    def _ensure_heartbeat(self) -> None:
        owner = self.owner
        with self._beat_lock:
            t = self._beat_thread
            if (t is not None and t.is_alive()) or self._closed:
                return
            self._beat_stop.clear()
            t = threading.Thread(
                target=self._heartbeat, name=f"robolab-class-heartbeat-{owner}", daemon=True
            )
            self._beat_thread = t
            t.start()

    def _heartbeat(self) -> None:
        # Why a thread: an idle session publishes nothing, yet it must keep its seat; the
        # process's heartbeat says "my sessions are still here" for all of them at once.
        interval = self.stale_after / 4
        while not self._beat_stop.wait(interval):
            try:
                self.beat()
            except Exception:  # a locked or full disk must not kill the heartbeat
                _log.warning("robolab class store: heartbeat failed", exc_info=True)

    def _live_owners(self, c: sqlite3.Connection, now: float) -> set[str]:
        rows = c.execute(
            "SELECT owner, pid FROM owners WHERE heartbeat >= ?", (now - self.stale_after,)
        ).fetchall()
        return {owner for owner, pid in rows if _pid_alive(pid)}

    def publish(self, snapshot: Snapshot) -> None:
        """Create or update the row of ``snapshot.session_key`` (stamping ``updated``).

        Publishing never checks a seat limit: with ``--max-students``, claim the seat first.
        A session that :meth:`disconnect` marked gone stays disconnected (a late publish of
        its worker cannot bring it back).
        """
        self.publish_many([snapshot])

    def publish_many(self, snapshots: Sequence[Snapshot]) -> None:
        """:meth:`publish` of several snapshots in one write transaction (a studio process
        publishes its students together: one commit instead of one per student)."""
        rows = []
        for snapshot in snapshots:
            if not isinstance(snapshot, Snapshot):
                raise ParameterError(
                    f"snapshot must be a Snapshot (got a {type(snapshot).__name__})"
                )
            name = _display(snapshot.name)
            rows.append(
                (
                    _check_key(snapshot.session_key),
                    self.owner,
                    name,
                    name_key(name),
                    int(bool(snapshot.connected)),
                    _snapshot_data(snapshot),
                )
            )
        if not rows:
            return
        self._ensure_heartbeat()
        now = self._clock()
        with self._write() as c:
            if now - self._last_beat > self.stale_after / 8:
                self._beat(c, now)
            c.executemany(
                "INSERT INTO presence "
                "(session_key, owner, name, name_key, connected, gone, updated, data) "
                "VALUES (?, ?, ?, ?, ?, 0, ?, ?) ON CONFLICT (session_key) DO UPDATE SET "
                "connected = CASE WHEN presence.gone AND presence.owner = excluded.owner "
                "THEN 0 ELSE excluded.connected END, "
                "gone = CASE WHEN presence.owner = excluded.owner THEN presence.gone ELSE 0 END, "
                "owner = excluded.owner, name = excluded.name, name_key = excluded.name_key, "
                "updated = excluded.updated, data = excluded.data",
                [(k, o, n, nk, conn, now, d) for k, o, n, nk, conn, d in rows],
            )

    def disconnect(self, session_key: str) -> None:
        """Mark a session disconnected (its browser tab closed); its seat is free at once."""
        key = _check_key(session_key)
        now = self._clock()
        with self._write() as c:
            c.execute(
                "UPDATE presence SET connected = 0, gone = 1, updated = ? WHERE session_key = ?",
                (now, key),
            )

    def claim_seat(self, session_key: str, limit: int, *, name: str = "") -> bool:
        """Register session ``session_key`` as connected if fewer than ``limit`` sessions are
        connected across all processes; True if it holds a seat now.

        Atomic across threads and processes (one ``BEGIN IMMEDIATE`` transaction). A session
        that already holds a seat keeps it (True). Sessions of dead or silent owners hold
        none.
        """
        key = _check_key(session_key)
        if isinstance(limit, bool) or not isinstance(limit, int) or limit < 1:
            raise ParameterError(f"limit must be a whole number >= 1 (got {limit!r:.40})", "limit")
        shown = _display(name)
        self._ensure_heartbeat()
        now = self._clock()
        with self._write() as c:
            self._beat(c, now)
            live = self._live_owners(c, now)
            rows = c.execute(
                "SELECT session_key, owner FROM presence WHERE connected = 1"
            ).fetchall()
            holders = {k for k, owner in rows if owner in live}
            if key in holders:
                return True
            if len(holders) >= limit:
                return False
            c.execute(
                "INSERT INTO presence "
                "(session_key, owner, name, name_key, connected, gone, updated, data) "
                "VALUES (?, ?, ?, ?, 1, 0, ?, ?) ON CONFLICT (session_key) DO UPDATE SET "
                "owner = excluded.owner, connected = 1, gone = 0, updated = excluded.updated",
                (
                    key,
                    self.owner,
                    shown,
                    name_key(shown),
                    now,
                    _snapshot_data(Snapshot(key, shown)),
                ),
            )
            return True

    def count_connected(self) -> int:
        """Sessions connected now, across all processes (live owners only)."""
        now = self._clock()
        with self._read() as c:
            live = self._live_owners(c, now)
            rows = c.execute("SELECT owner FROM presence WHERE connected = 1").fetchall()
        return sum(1 for (owner,) in rows if owner in live)

    def snapshots(self, since: float | None = None) -> list[Snapshot]:
        """Sessions' snapshots, ordered by display name (case-insensitive), then session key,
        so a dashboard's tiles keep their places; with ``since``, only rows updated after it.

        Disconnected sessions are included (``connected`` False) until :meth:`prune` removes
        them; a reconnecting student therefore has a new connected row beside the old one.
        Rows of an owner found dead are marked disconnected (and so updated) on the way.
        """
        now = self._clock()
        query = "SELECT session_key, owner, name, connected, updated, data FROM presence"
        with self._read() as c:
            live = self._live_owners(c, now)
            if since is None:
                rows = c.execute(query + " ORDER BY name_key, session_key").fetchall()
            else:
                rows = c.execute(
                    query + " WHERE updated > ? ORDER BY name_key, session_key", (float(since),)
                ).fetchall()
            orphans = c.execute(
                "SELECT session_key, owner FROM presence WHERE connected = 1"
            ).fetchall()
        dead = [k for k, owner in orphans if owner not in live]
        if dead:
            self._mark_dead(now)
        return [
            _snapshot_from_row(k, name, bool(conn) and owner in live, upd, data)
            for k, owner, name, conn, upd, data in rows
        ]

    def _mark_dead(self, now: float) -> None:
        # Once per dead owner: later incremental reads (since=...) learn of the disconnect.
        with self._write() as c:
            live = self._live_owners(c, now)
            rows = c.execute("SELECT session_key, owner FROM presence WHERE connected = 1")
            dead = [(now, k) for k, owner in rows.fetchall() if owner not in live]
            c.executemany(
                "UPDATE presence SET connected = 0, updated = ? WHERE session_key = ?", dead
            )
            c.execute("DELETE FROM owners WHERE heartbeat < ?", (now - 100 * self.stale_after,))

    def prune(self, before: float) -> int:
        """Forget disconnected sessions last updated before ``before`` [Unix time, s]; return
        how many rows went."""
        with self._write() as c:
            cur = c.execute(
                "DELETE FROM presence WHERE connected = 0 AND updated < ?", (float(before),)
            )
            return cur.rowcount


def _lessons(rows: Sequence[tuple[str, str, int, int, float]]) -> list[LessonProgress]:
    """(name, lesson, step, passed, updated) rows grouped per (student, lesson)."""
    groups: dict[tuple[str, str], list[tuple[int, int, float]]] = {}
    names: dict[tuple[str, str], str] = {}
    for name, lesson, step, passed, updated in rows:
        k = (name_key(name), lesson)
        groups.setdefault(k, []).append((step, passed, updated))
        names[k] = name
    out = []
    for k in sorted(groups):
        g = groups[k]
        out.append(
            LessonProgress(
                name=names[k],
                lesson_id=k[1],
                furthest_step=max(s for s, _, _ in g),
                passed_steps=tuple(sorted(s for s, p, _ in g if p)),
                updated=max(u for _, _, u in g),
            )
        )
    return out
